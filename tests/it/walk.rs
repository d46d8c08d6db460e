//! The voxel walk against a slab test of every cell.

use firsthit_core::{Ray, glam::Vec3};
use firsthit_tests::{brute_force_cells, config, slab};
use firsthit_traversal::{AmanatidesWoo, CellBox, CellSpan, Traversal};
use proptest::prelude::*;
use proptest::test_runner::{TestCaseError, TestRunner};
use std::sync::atomic::{AtomicUsize, Ordering};

/// A direction component: zero of either sign, subnormal, a small integer (rays through
/// lattice points tie exactly at edges and corners), or a log-uniform magnitude of either
/// sign.
fn component() -> impl Strategy<Value = f32> {
    prop_oneof![
        1 => Just(0.0f32),
        1 => Just(-0.0f32),
        1 => prop_oneof![Just(1e-40f32), Just(-1e-40f32)],
        2 => (-3i32..=3).prop_map(|n| n as f32),
        6 => (any::<bool>(), -4.0f32..2.0).prop_map(|(neg, e)| if neg { -(10f32.powf(e)) } else { 10f32.powf(e) }),
    ]
}

fn cell_box() -> impl Strategy<Value = CellBox> {
    (
        prop::array::uniform3(0u32..4),
        prop::array::uniform3(1u32..9),
    )
        .prop_map(|(lo, n)| CellBox::new(lo, [lo[0] + n[0], lo[1] + n[1], lo[2] + n[2]]))
}

/// An origin inside the box, outside it, or on cell planes (integer coordinates).
fn origin(b: CellBox) -> impl Strategy<Value = Vec3> {
    let lo = b.aabb().min;
    let hi = b.aabb().max;
    let inside = (0.0f32..1.0, 0.0f32..1.0, 0.0f32..1.0)
        .prop_map(move |(x, y, z)| lo + (hi - lo) * Vec3::new(x, y, z));
    let outside = prop::array::uniform3(-40.0f32..50.0).prop_map(Vec3::from);
    let far = (prop::array::uniform3(-1.0f32..1.0), 500.0f32..3000.0)
        .prop_map(|(d, r)| Vec3::from(d).normalize_or(Vec3::X) * r);
    let on_planes = (
        prop::array::uniform3(-2i32..12),
        prop::array::uniform3(prop::bool::ANY),
        prop::array::uniform3(0.0f32..1.0),
    )
        .prop_map(|(ints, snap, frac)| {
            Vec3::from(std::array::from_fn::<f32, 3, _>(|a| {
                ints[a] as f32 + if snap[a] { 0.0 } else { frac[a] }
            }))
        });
    prop_oneof![inside, outside, on_planes, far]
}

fn ray_and_box() -> impl Strategy<Value = (Ray, CellBox)> {
    cell_box().prop_flat_map(|b| {
        let interval = prop_oneof![
            3 => Just((0.0f32, f32::INFINITY)),
            1 => (-5.0f32..5.0, 0.0f32..20.0).prop_map(|(t0, len)| (t0, t0 + len)),
        ];
        let lo = b.aabb().min;
        let size = b.aabb().max - lo;
        // Half the rays aim at a point of the box (keeping any zero components), so most
        // cases exercise the walk rather than a miss.
        let target =
            prop::array::uniform3(0.0f32..1.0).prop_map(move |u| lo + size * Vec3::from(u));
        (
            origin(b),
            (component(), component(), component()),
            prop::option::of(target),
            interval,
            Just(b),
        )
            .prop_map(|(o, (x, y, z), target, (t0, t1), b)| {
                let mut d = Vec3::new(x, y, z);
                let lattice = d == d.round();
                if let (Some(p), false) = (target, lattice) {
                    let aim = p - o;
                    for a in 0..3 {
                        if d[a] != 0.0 && aim[a] != 0.0 {
                            d[a] = aim[a];
                        }
                    }
                }
                (Ray::new(o, d, t0, t1), b)
            })
            .prop_filter("a direction", |(r, _)| r.dir != Vec3::ZERO)
    })
}

/// Checks one walk against the brute-force oracle. Cells the ray only touches (an interval
/// shorter than `eps` in position) may be reported or not; every other cell must be
/// reported, exactly once, in order, with its slab interval.
fn check<W: Traversal>(walk: &W, ray: Ray, b: CellBox) -> Result<(), TestCaseError> {
    let spans: Vec<CellSpan> = walk.walk(ray, b).collect();
    let speed = f64::from(ray.dir.length());
    // The walk's crossings are f32 `(plane - origin) * inverse`: three roundings, an error of
    // a few f32 epsilons of the distance from the origin to the plane, at most its distance
    // to the box's far corner (`reach`).
    let reach =
        1.0 + f64::from(ray.origin.abs().max_element()) + f64::from(*b.hi.iter().max().unwrap());
    let eps_t = 8.0 * f64::from(f32::EPSILON) * reach / speed;
    let touched = brute_force_cells(&ray, b.lo, b.hi);
    let crossed: Vec<_> = touched.iter().filter(|c| c.2 - c.1 > eps_t).collect();

    let limit = (0..3).map(|a| (b.hi[a] - b.lo[a]) as usize).sum::<usize>() + 3;
    prop_assert!(
        spans.len() <= limit,
        "{} spans for a box of {:?}",
        spans.len(),
        b
    );
    if crossed.is_empty() {
        let long: Vec<_> = spans
            .iter()
            .filter(|s| f64::from(s.t_exit - s.t_enter) > eps_t)
            .collect();
        prop_assert!(
            long.is_empty(),
            "the ray crosses no cell but the walk reports {long:?}"
        );
        return Ok(());
    }
    prop_assert!(
        !spans.is_empty(),
        "walk is empty; cells crossed: {crossed:?}"
    );

    // Contiguous from the box entry to the box exit.
    let (t0, t1) =
        slab(&ray, b.aabb().min, b.aabb().max).ok_or_else(|| TestCaseError::fail("box missed"))?;
    prop_assert!(
        (f64::from(spans[0].t_enter) - t0).abs() <= eps_t,
        "starts at {} not {t0}",
        spans[0].t_enter
    );
    let last = spans[spans.len() - 1];
    prop_assert!(
        (f64::from(last.t_exit) - t1).abs() <= eps_t,
        "ends at {} not {t1}",
        last.t_exit
    );
    for s in &spans {
        prop_assert!(s.t_enter <= s.t_exit, "backwards span {s:?}");
        prop_assert!(b.contains(s.cell), "{s:?} outside {b:?}");
    }
    for w in spans.windows(2) {
        prop_assert_eq!(
            w[0].t_exit,
            w[1].t_enter,
            "gap or overlap between {:?} and {:?}",
            w[0],
            w[1]
        );
        let diff: u32 = (0..3).map(|a| w[0].cell[a].abs_diff(w[1].cell[a])).sum();
        prop_assert_eq!(
            diff,
            1,
            "{:?} -> {:?} is not a face step",
            w[0].cell,
            w[1].cell
        );
    }
    // Every crossed cell appears with its interval; every long span is a crossed cell.
    for &&(cell, a, z) in &crossed {
        let found = spans.iter().filter(|s| s.cell == cell).collect::<Vec<_>>();
        prop_assert_eq!(
            found.len(),
            1,
            "cell {:?} ({}..{}) reported {} times",
            cell,
            a,
            z,
            found.len()
        );
        let s = found[0];
        prop_assert!(
            (f64::from(s.t_enter) - a).abs() <= eps_t && (f64::from(s.t_exit) - z).abs() <= eps_t,
            "cell {cell:?}: walk {}..{}, slab {a}..{z}",
            s.t_enter,
            s.t_exit
        );
    }
    for s in spans
        .iter()
        .filter(|s| f64::from(s.t_exit - s.t_enter) > eps_t)
    {
        prop_assert!(
            touched.iter().any(|c| c.0 == s.cell),
            "span {s:?} is in a cell the ray misses"
        );
    }
    Ok(())
}

/// Runs the property; returns how many cases crossed at least one cell, or the failure.
fn run<W: Traversal>(walk: &W, cases: u32) -> Result<usize, String> {
    let mut runner = TestRunner::new(config(cases));
    let hits = AtomicUsize::new(0);
    runner
        .run(&ray_and_box(), |(ray, b)| {
            let crossed = walk.walk(ray, b).any(|s| s.t_exit > s.t_enter);
            hits.fetch_add(usize::from(crossed), Ordering::Relaxed);
            check(walk, ray, b)
        })
        .map_err(|e| e.to_string())?;
    Ok(hits.into_inner())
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
        check(&AmanatidesWoo, ray, b).unwrap();
    }
}

/// A walk started at a sub-box's entry (a macro-cell, for the cell-based renderer) reports
/// bit for bit the spans of positive length that the walk of the whole box reports inside
/// the sub-box, also for eyes thousands of voxels away. Returns the cases in which the ray
/// crossed the sub-box.
fn run_sub_box<W: Traversal>(walk: &W, cases: u32) -> Result<usize, String> {
    let whole = CellBox::new([0; 3], [16, 16, 16]);
    let case = (
        ray_and_box(),
        any::<u32>(),
        prop::array::uniform3(0u32..4),
        prop::array::uniform3(1u32..5),
    );
    let crossed = std::cell::Cell::new(0);
    TestRunner::new(config(cases))
        .run(&case, |((ray, _), pick, off, n)| {
            let positive = |s: &CellSpan| s.t_exit > s.t_enter;
            // A sub-box around a cell the whole walk crosses (if it crosses any), that cell
            // `off` from its lower corner.
            let crossed_cells: Vec<[u32; 3]> = AmanatidesWoo
                .walk(ray, whole)
                .filter(positive)
                .map(|s| s.cell)
                .collect();
            let around = crossed_cells
                .get(pick as usize % crossed_cells.len().max(1))
                .copied()
                .unwrap_or([8; 3]);
            let lo: [u32; 3] =
                std::array::from_fn(|a| around[a].saturating_sub(off[a] % n[a]).min(16 - n[a]));
            let sub = CellBox::new(lo, [lo[0] + n[0], lo[1] + n[1], lo[2] + n[2]]);
            let global: Vec<CellSpan> = walk
                .walk(ray, whole)
                .filter(|s| positive(s) && sub.contains(s.cell))
                .collect();
            let local: Vec<CellSpan> = walk.walk(ray, sub).filter(positive).collect();
            crossed.set(crossed.get() + usize::from(!global.is_empty()));
            prop_assert_eq!(local, global);
            Ok(())
        })
        .map_err(|e| e.to_string())?;
    Ok(crossed.get())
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
