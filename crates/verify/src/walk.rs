//! The voxel walk ([`Traversal`]) against a slab test of every cell.

use crate::oracle::{brute_force_cells, slab};
use crate::{Failure, Report, run};
use firsthit_core::{Ray, glam::Vec3};
use firsthit_traversal::{AmanatidesWoo, CellBox, CellSpan, Traversal};
use proptest::prelude::*;
use proptest::test_runner::TestCaseError;

/// The walk of every `(ray, box)` case reports exactly the cells a slab test of each cell
/// finds the ray crossing (cells it only touches, an interval shorter than f32 rounding, may
/// be reported or not), each once, in `t` order, contiguous from the box's entry to its exit,
/// each with its slab interval, each step to a face neighbour. Rays through lattice points,
/// with `-0.0` or subnormal components, from inside, outside, far away or on cell planes.
/// `exercised`: the cases whose ray crossed a cell.
pub fn cells<W: Traversal>(walk: &W, cases: u32) -> Result<Report, Failure> {
    run("walk::cells", cases, &ray_and_box(), |(ray, b)| {
        check_ray(walk, ray, b)?;
        Ok(walk.walk(ray, b).any(|s| s.t_exit > s.t_enter))
    })
}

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

/// A ray and a box of 1 to 8 cells per axis: direction components zero of either sign,
/// subnormal, small integers or log-uniform, half of the rays aimed at a point of the box;
/// the interval the whole line ahead or a random stretch.
pub fn ray_and_box() -> impl Strategy<Value = (Ray, CellBox)> {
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
pub fn check_ray<W: Traversal>(walk: &W, ray: Ray, b: CellBox) -> Result<(), TestCaseError> {
    let spans: Vec<CellSpan> = walk.walk(ray, b).collect();
    let speed = f64::from(ray.dir.length());
    // The walk's crossings are f32 `(plane - origin) * inverse`: three roundings, an error of
    // a few f32 epsilons of the distance from the origin to the plane, at most its distance
    // to the box's far corner (`reach`).
    let reach = 1.0
        + f64::from(ray.origin.abs().max_element())
        + f64::from(b.hi[0].max(b.hi[1]).max(b.hi[2]));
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
    // Whatever the ray crosses: every span in the box, none backwards, each next to the last
    // across a face.
    for s in &spans {
        prop_assert!(s.t_enter <= s.t_exit, "backwards span {s:?}");
        prop_assert!(b.contains(s.cell), "{s:?} outside {b:?}");
    }
    for w in spans.windows(2) {
        let diff: u32 = (0..3).map(|a| w[0].cell[a].abs_diff(w[1].cell[a])).sum();
        prop_assert_eq!(
            diff,
            1,
            "{:?} -> {:?} is not a face step",
            w[0].cell,
            w[1].cell
        );
    }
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
    for w in spans.windows(2) {
        prop_assert_eq!(
            w[0].t_exit,
            w[1].t_enter,
            "gap or overlap between {:?} and {:?}",
            w[0],
            w[1]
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

/// A walk started at a sub-box's entry (a macro-cell, for the cell-based renderer) reports
/// bit for bit the spans of positive length that the same walk of the whole box (16^3
/// cells) reports inside the sub-box, also for eyes thousands of voxels away: what lets the
/// cell-based renderer give the image of a reference that walks alike, to the bit. (The
/// sub-box is placed around a cell firsthit's own walk finds the ray crossing.)
/// `exercised`: the cases whose ray crossed its sub-box.
pub fn sub_box<W: Traversal>(walk: &W, cases: u32) -> Result<Report, Failure> {
    let whole = CellBox::new([0; 3], [16, 16, 16]);
    let case = (
        ray_and_box(),
        any::<u32>(),
        prop::array::uniform3(0u32..4),
        prop::array::uniform3(1u32..5),
    );
    run("walk::sub_box", cases, &case, |((ray, _), pick, off, n)| {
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
        // Equal as numbers, which is bit for bit but for the sign of a zero: a crossing at
        // `t = 0` is `-0.0` where the ray runs down through a plane it starts on, and the
        // whole walk may come to it across that plane while the sub-box's walk starts there
        // by its slab test. No use of a span tells the two apart: a hit at a span's entry
        // lies at `t_enter + 0 * (t_exit - t_enter)`, which is `+0.0` either way.
        prop_assert_eq!(&local, &global);
        Ok(!global.is_empty())
    })
}
