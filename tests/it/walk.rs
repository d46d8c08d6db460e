//! The voxel walk against a slab test of every cell.
//!
//! The properties themselves are `firsthit_verify::walk`'s; here they run on the crate's
//! walk and on planted bugs they must reject.

use firsthit_core::{Ray, glam::Vec3};
use firsthit_traversal::{AmanatidesWoo, CellBox, CellSpan, Traversal};

fn run<W: Traversal>(walk: &W, cases: u32) -> Result<usize, String> {
    firsthit_verify::walk::cells(walk, cases)
        .map(|r| r.exercised)
        .map_err(|e| e.to_string())
}

#[test]
fn walk_visits_exactly_the_cells_a_slab_test_finds_in_t_order() {
    let cases = firsthit_tests::configured_cases(4000);
    match run(&AmanatidesWoo, cases) {
        // The generator must mostly produce rays that cross the box, or the property is idle.
        Ok(crossing) => assert!(
            crossing * 3 > cases as usize,
            "only {crossing} of {cases} rays crossed a cell"
        ),
        Err(e) => panic!("{e}"),
    }
}

/// A walk that loses its last cell: the oracle must notice.
struct DropsLast;
impl Traversal for DropsLast {
    type Walk = std::vec::IntoIter<CellSpan>;
    fn walk(&self, ray: Ray, cells: CellBox) -> Self::Walk {
        let mut v: Vec<_> = AmanatidesWoo.walk(ray, cells).collect();
        v.pop();
        v.into_iter()
    }
}

/// A walk that treats `-0.0` as a negative direction (a classic sign bug), by nudging zero
/// components: it starts in the wrong cell when the origin sits on a cell plane.
struct NegativeZeroIsNegative;
impl Traversal for NegativeZeroIsNegative {
    type Walk = std::vec::IntoIter<CellSpan>;
    fn walk(&self, ray: Ray, cells: CellBox) -> Self::Walk {
        let mut spans: Vec<_> = AmanatidesWoo.walk(ray, cells).collect();
        for a in 0..3 {
            let (o, d) = (ray.origin[a], ray.dir[a]);
            if d == 0.0
                && d.is_sign_negative()
                && o == o.floor()
                && o > cells.lo[a] as f32
                && o < cells.hi[a] as f32
            {
                for s in &mut spans {
                    s.cell[a] -= 1;
                }
            }
        }
        spans.into_iter()
    }
}

/// A walk whose ties go the wrong way round in t: swaps the first two spans.
struct SwapsFirstTwo;
impl Traversal for SwapsFirstTwo {
    type Walk = std::vec::IntoIter<CellSpan>;
    fn walk(&self, ray: Ray, cells: CellBox) -> Self::Walk {
        let mut v: Vec<_> = AmanatidesWoo.walk(ray, cells).collect();
        if v.len() >= 2 {
            v.swap(0, 1);
        }
        v.into_iter()
    }
}

#[test]
fn the_walk_property_rejects_planted_bugs() {
    for (name, result, expect) in [
        (
            "drops its last cell",
            run(&DropsLast, 1000),
            &["reported 0 times", "walk is empty", "ends at"][..],
        ),
        (
            "mistakes -0.0 for negative",
            run(&NegativeZeroIsNegative, 1000),
            &["reported 0 times", "misses"],
        ),
        (
            "is out of t order",
            run(&SwapsFirstTwo, 1000),
            &["gap or overlap", "starts at"],
        ),
    ] {
        match result {
            Ok(_) => panic!("a walk that {name} passed the property"),
            Err(e) => assert!(
                expect.iter().any(|x| e.contains(x)),
                "a walk that {name} failed for another reason: {e}"
            ),
        }
    }
}

#[test]
fn axis_parallel_rays_with_negative_zero_from_a_cell_corner() {
    let b = CellBox::new([0; 3], [3, 3, 3]);
    for dir in [
        Vec3::new(1.0, -0.0, -0.0),
        Vec3::new(-0.0, -1.0, 0.0),
        Vec3::new(0.0, 0.0, -1.0),
    ] {
        let ray = Ray::from_origin(Vec3::new(1.0, 2.0, 1.0), dir);
        firsthit_verify::walk::check_ray(&AmanatidesWoo, ray, b).unwrap();
    }
}

fn run_sub_box<W: Traversal>(walk: &W, cases: u32) -> Result<usize, String> {
    firsthit_verify::walk::sub_box(walk, cases)
        .map(|r| r.exercised)
        .map_err(|e| e.to_string())
}

#[test]
fn a_walk_of_a_sub_box_reproduces_the_whole_walk_bit_for_bit() {
    let cases = firsthit_tests::configured_cases(4000);
    let crossed = run_sub_box(&AmanatidesWoo, cases).unwrap_or_else(|e| panic!("{e}"));
    eprintln!("{crossed} of {cases} rays crossed their sub-box");
    // The ray's box is random and the whole walk's is 16^3: about half the rays cross it.
    assert!(
        crossed * 3 > cases as usize,
        "only {crossed} rays crossed their sub-box"
    );
}

/// Planted bug: the first span of every walk starts one float step late (what a start
/// computed from the entry point rather than the planes' crossings can do).
struct NudgesEntry;
impl Traversal for NudgesEntry {
    type Walk = std::vec::IntoIter<CellSpan>;
    fn walk(&self, ray: Ray, cells: CellBox) -> Self::Walk {
        let mut v: Vec<_> = AmanatidesWoo.walk(ray, cells).collect();
        if let Some(first) = v.first_mut() {
            // The next f32 up (f32::next_up is newer than the MSRV).
            let t = first.t_enter;
            first.t_enter = match t {
                t if t > 0.0 => f32::from_bits(t.to_bits() + 1),
                t if t < 0.0 => f32::from_bits(t.to_bits() - 1),
                _ => f32::from_bits(1),
            };
        }
        v.into_iter()
    }
}

#[test]
fn the_sub_box_property_rejects_a_walk_whose_start_is_off_by_a_float_step() {
    let e = run_sub_box(&NudgesEntry, 1000).expect_err("a nudged start passed");
    // A case failed the comparison (not an abort, such as too many rejected inputs): with the
    // seed and cases of the passing run, only the nudge can make it fail.
    assert!(e.starts_with("Test failed:"), "{e}");
}

#[test]
fn regression_far_eye_starts_a_sub_box_walk_in_the_right_cell() {
    // Found in review (100 000 rays against every 4^3 macro-cell of a 16^3 box): with the
    // origin ~1000 voxels away, floor(ray.at(t0)) started the macro-cell's walk one cell late
    // on a non-entry axis, dropping a sliver ([5, 14, 4] and [3, 4, 4]) the whole walk reports.
    let cases = [
        (
            [-688.29034, -534.0622, -430.6496],
            [0.70409435, 0.55673844, 0.44078723],
            [4, 12, 4],
        ),
        (
            [1246.4625, -36.62982, -1114.331],
            [-0.7427421, 0.024361972, 0.66913426],
            [0, 4, 4],
        ),
    ];
    let whole = CellBox::new([0; 3], [16, 16, 16]);
    for (o, d, lo) in cases {
        let ray = Ray::from_origin(Vec3::from(o), Vec3::from(d));
        let sub = CellBox::new(lo, [lo[0] + 4, lo[1] + 4, lo[2] + 4]);
        let positive = |s: &CellSpan| s.t_exit > s.t_enter;
        let global: Vec<_> = AmanatidesWoo
            .walk(ray, whole)
            .filter(|s| positive(s) && sub.contains(s.cell))
            .collect();
        let local: Vec<_> = AmanatidesWoo.walk(ray, sub).filter(positive).collect();
        assert_eq!(local, global, "sub-box at {lo:?}");
    }
}
