//! The macro-cell traversal ([`MacroCells`]) against brute force: macro-cells that split the
//! grid's cells (each cell in exactly one), each once, in the order every ray from the eye
//! meets them; with a threshold query, exactly the macro-cells whose voxels straddle it, and
//! nothing asked about inside a node found inactive.
//!
//! A stage under test is built by the caller's `build(volume, edges)` for each case: edges
//! of 1 to 16 cells per axis (cubic for half the cases, fewer cells along some axes for the
//! others, as thick-slice volumes get). The edges are a request: a uniform grid (firsthit's
//! octree) uses them, a k-d tree or an adaptive grid may split the cells otherwise; the
//! renderer reads only a macro-cell's `cells` and `range`, and so do these checks (`index`
//! and `macro_cell_edges` are the structure's own business).

use crate::oracle::slab;
use crate::{Failure, Report, TestSample, fail, requantised, run, threshold_in};
use firsthit_core::{Ray, Sample, Volume, glam::DAffine3, glam::Vec3};
use firsthit_octree::{CellRange, MacroCell, MacroCells, Range};
use proptest::prelude::*;
use proptest::test_runner::TestCaseError;
use std::ops::ControlFlow;

/// A volume of random dims (2..=34 voxels per axis) with values from a few kinds of fields:
/// uniform noise, mostly flat with rare spikes (ranges differ between neighbours), a ramp;
/// f32 ones hold NaN now and then (a min-max tree counts NaN as -inf).
pub fn volume() -> impl Strategy<Value = Volume<f32>> {
    (
        prop::array::uniform3(2usize..=34),
        any::<u64>(),
        0u8..3,
        prop::bool::weighted(0.2),
    )
        .prop_map(|(dims, seed, kind, nan)| {
            let mut s = seed | 1;
            let mut next = move || {
                s ^= s << 13;
                s ^= s >> 7;
                s ^= s << 17;
                s
            };
            let n = dims[0] * dims[1] * dims[2];
            let data = (0..n)
                .map(|i| {
                    let r = next();
                    if nan && r % 97 == 0 {
                        return f32::NAN;
                    }
                    match kind {
                        0 => (r % 2001) as f32 - 1000.0,
                        // Mostly flat with rare spikes: ranges differ between neighbours.
                        1 => {
                            if r % 61 == 0 {
                                (r % 5000) as f32
                            } else {
                                0.0
                            }
                        }
                        _ => (i % dims[0]) as f32 * 3.0 - (i / (dims[0] * dims[1])) as f32,
                    }
                })
                .collect();
            Volume::new(dims, data, DAffine3::IDENTITY)
                .unwrap_or_else(|e| unreachable!("a valid volume: {e}"))
        })
}

/// [`volume`]'s volumes in `T` (see [`TestSample`]: -1000..5000 become -5000..25000 in
/// i16, 0..60000 in u16, 0..255 in u8; integers have no NaN).
pub fn volume_of<T: TestSample>() -> impl Strategy<Value = Volume<T>> {
    volume().prop_map(|v| requantised(&v, T::FIELD))
}

/// The range of the voxels `lo..=hi` per axis (a macro-cell's cells and the voxel layer it
/// shares with its upper neighbours), NaN as -inf, by looking at each.
pub fn brute_range<T: Sample>(v: &Volume<T>, cells: CellRange) -> Range {
    let mut r = Range {
        min: f32::INFINITY,
        max: f32::NEG_INFINITY,
    };
    for k in cells.lo[2]..=cells.hi[2] {
        for j in cells.lo[1]..=cells.hi[1] {
            for i in cells.lo[0]..=cells.hi[0] {
                let x = v.value(i as usize, j as usize, k as usize).to_f32();
                let x = if x.is_nan() { f32::NEG_INFINITY } else { x };
                r.min = r.min.min(x);
                r.max = r.max.max(x);
            }
        }
    }
    r
}

/// Per axis, how many times the macro-cell edge is halved: none for half the cases.
pub fn edge_shifts() -> impl Strategy<Value = [u32; 3]> {
    prop_oneof![Just([0u32; 3]), prop::array::uniform3(0u32..=4)]
}

/// Macro-cell edges from a size `n` and [`edge_shifts`].
fn edges(n: u32, shift: [u32; 3]) -> [u32; 3] {
    [0, 1, 2].map(|a| (n >> shift[a]).max(1))
}

/// The macro-cells `tree` hands out from `eye`, every one active.
fn emitted(tree: &dyn MacroCells, eye: Vec3) -> Vec<MacroCell> {
    let mut out = Vec::new();
    let _ = tree.front_to_back(eye, &mut |_, _| true, &mut |m| {
        out.push(m);
        ControlFlow::Continue(())
    });
    out
}

/// Whether `macro_cells` split the `grid_cells` cells of a grid: each a box of at least one
/// cell inside the grid, and every cell in exactly one of them.
pub fn check_partition(
    macro_cells: &[MacroCell],
    grid_cells: [u32; 3],
) -> Result<(), TestCaseError> {
    let [nx, ny, _] = grid_cells.map(|c| c as usize);
    let mut owners = vec![0u32; grid_cells.iter().map(|&c| c as usize).product()];
    for m in macro_cells {
        let c = m.cells;
        prop_assert!(
            (0..3).all(|a| c.lo[a] < c.hi[a] && c.hi[a] <= grid_cells[a]),
            "macro-cell {:?} is empty or reaches beyond the grid's {:?} cells",
            c,
            grid_cells
        );
        for k in c.lo[2]..c.hi[2] {
            for j in c.lo[1]..c.hi[1] {
                for i in c.lo[0]..c.hi[0] {
                    owners[i as usize + nx * (j as usize + ny * k as usize)] += 1;
                }
            }
        }
    }
    if let Some(at) = owners.iter().position(|&n| n != 1) {
        let cell = [at % nx, at / nx % ny, at / (nx * ny)];
        return Err(TestCaseError::fail(format!(
            "cell {cell:?} lies in {} macro-cells handed out, not in one",
            owners[at]
        )));
    }
    Ok(())
}

/// Along each ray from the eye, the macro-cells it pierces (a stretch longer than `eps` in
/// front of the eye) come in the order the ray meets them; and the macro-cells split the
/// grid's cells, each handed out once ([`check_partition`]).
pub fn check_order(
    tree: &dyn MacroCells,
    grid_cells: [u32; 3],
    eye: Vec3,
    dirs: &[Vec3],
) -> Result<(), TestCaseError> {
    let order = emitted(tree, eye);
    check_partition(&order, grid_cells)?;
    for &d in dirs {
        let ray = Ray::new(eye, d, 0.0, f32::INFINITY);
        let eps = 1e-3 / f64::from(d.length());
        let mut met: Vec<(f64, usize)> = order
            .iter()
            .enumerate()
            .filter_map(|(i, m)| {
                let lo = Vec3::from(m.cells.lo.map(|c| c as f32));
                let hi = Vec3::from(m.cells.hi.map(|c| c as f32));
                slab(&ray, lo, hi)
                    .filter(|(t0, t1)| t1 - t0 > eps)
                    .map(|(t0, _)| (t0, i))
            })
            .collect();
        met.sort_by(|a, b| a.0.total_cmp(&b.0));
        // Every pair, not only neighbours: a near-tie between neighbours must not hide a
        // macro-cell emitted after one the ray meets clearly later.
        for (k, a) in met.iter().enumerate() {
            for b in met[k + 1..].iter().filter(|b| b.0 - a.0 > eps) {
                prop_assert!(
                    a.1 < b.1,
                    "ray {:?}: met {:?} at t {} before {:?} at t {}, emitted after it",
                    d,
                    order[a.1].cells,
                    a.0,
                    order[b.1].cells,
                    b.0
                );
            }
        }
    }
    Ok(())
}

/// An eye outside the grid, inside it, or on macro-cell boundary planes.
fn eye(cells: [u32; 3], n: [u32; 3]) -> impl Strategy<Value = Vec3> {
    let size = Vec3::from(cells.map(|c| c as f32));
    let inside = prop::array::uniform3(0.0f32..1.0).prop_map(move |u| size * Vec3::from(u));
    let outside = prop::array::uniform3(-1.0f32..2.0).prop_map(move |u| size * Vec3::from(u));
    let planes = (
        prop::array::uniform3(0u32..6),
        prop::array::uniform3(prop::bool::ANY),
        prop::array::uniform3(0.0f32..1.0),
    )
        .prop_map(move |(k, snap, f)| {
            Vec3::from(std::array::from_fn::<f32, 3, _>(|a| {
                let p = (k[a] * n[a]) as f32;
                if snap[a] { p } else { p + f[a] * n[a] as f32 }
            }))
        });
    prop_oneof![inside, outside, planes]
}

/// [`check_order`] on grids of 1 to 60 cells per axis (all active), eyes inside, outside
/// and on the planes of a grid of the requested edges, eight rays each (half aimed at the
/// grid's centre region). `build(volume, edges)` makes the stage under test. `exercised`:
/// the cases with more than one macro-cell.
pub fn order<O: MacroCells>(
    build: impl Fn(&Volume<f32>, [u32; 3]) -> Result<O, String>,
    cases: u32,
) -> Result<Report, Failure> {
    order_check::<f32, O>("macro_cells::order", build, cases)
}

/// [`order`] for a stage built from volumes of sample type `T` (an octree of i16 samples,
/// say): the same cases, the volumes in `T`.
pub fn order_of<T: TestSample, O: MacroCells>(
    build: impl Fn(&Volume<T>, [u32; 3]) -> Result<O, String>,
    cases: u32,
) -> Result<Report, Failure> {
    order_check::<T, O>("macro_cells::order_of", build, cases)
}

fn order_check<T: TestSample, O: MacroCells>(
    check: &'static str,
    build: impl Fn(&Volume<T>, [u32; 3]) -> Result<O, String>,
    cases: u32,
) -> Result<Report, Failure> {
    let case = (prop::array::uniform3(1u32..=60), 4u32..=16, edge_shifts()).prop_flat_map(
        |(cells, n, shift)| {
            let edges = edges(n, shift);
            (
                Just(cells),
                Just(edges),
                eye(cells, edges),
                prop::collection::vec(prop::array::uniform3(-1.0f32..1.0), 8),
            )
        },
    );
    run(check, cases, &case, |(cells, edges, eye, dirs)| {
        let dims = cells.map(|c| c as usize + 1);
        let v = Volume::new(
            dims,
            vec![T::nearest(0.0); dims.iter().product()],
            DAffine3::IDENTITY,
        )
        .map_err(fail)?;
        let tree = build(&v, edges).map_err(TestCaseError::fail)?;
        // Half the rays aim at the grid's centre region, so that they pierce cells.
        let centre = Vec3::from(cells.map(|c| c as f32)) * 0.5;
        let dirs: Vec<Vec3> = dirs
            .iter()
            .enumerate()
            .map(|(i, d)| {
                let d = Vec3::from(*d);
                if i % 2 == 0 {
                    centre + d * centre - eye
                } else {
                    d
                }
            })
            .filter(|d| d.length() > 1e-3)
            .collect();
        check_order(&tree, cells, eye, &dirs)?;
        Ok(emitted(&tree, eye).len() > 1)
    })
}

fn straddles(r: Range, iso: f32) -> bool {
    r.min < iso && r.max >= iso
}

/// With the threshold query of a renderer (a node is active when its range straddles the
/// threshold), exactly the macro-cells (of those handed out with every one active, which
/// must split the grid: [`check_partition`]) whose voxels (by [`brute_range`], the shared
/// layer included) straddle it come out, each with that range; every node or macro-cell
/// `active` is asked about comes with its voxels' range; and nothing inside (or equal to) a
/// node found inactive is asked about afterwards. Over [`volume`]s (NaN now and then) and
/// thresholds from -1000 to 5000. `build(volume, edges)` makes the stage under test.
/// `exercised`: the cases with an active macro-cell.
pub fn active<O: MacroCells>(
    build: impl Fn(&Volume<f32>, [u32; 3]) -> Result<O, String>,
    cases: u32,
) -> Result<Report, Failure> {
    active_check::<f32, O>("macro_cells::active", build, cases)
}

/// [`active`] for a stage built from volumes of sample type `T` (an octree of i16 samples,
/// say): [`volume_of`]'s volumes, the thresholds turned as their values are (in an integer
/// type half of them on a sample value, where a range's ends and the classes meet).
pub fn active_of<T: TestSample, O: MacroCells>(
    build: impl Fn(&Volume<T>, [u32; 3]) -> Result<O, String>,
    cases: u32,
) -> Result<Report, Failure> {
    active_check::<T, O>("macro_cells::active_of", build, cases)
}

fn active_check<T: TestSample, O: MacroCells>(
    check: &'static str,
    build: impl Fn(&Volume<T>, [u32; 3]) -> Result<O, String>,
    cases: u32,
) -> Result<Report, Failure> {
    let case = (
        volume_of::<T>(),
        4u32..=16,
        edge_shifts(),
        -1000.0f32..5000.0,
    );
    run(check, cases, &case, |(v, n, shift, iso)| {
        let iso = threshold_in::<T>(iso, T::FIELD);
        let edges = edges(n, shift);
        let tree = build(&v, edges).map_err(TestCaseError::fail)?;
        let d = v.dims();
        let grid_cells = [0, 1, 2].map(|a| d[a] as u32 - 1);
        let eye = Vec3::splat(-1.0);
        let all = emitted(&tree, eye);
        check_partition(&all, grid_cells)?;
        let mut want: Vec<([u32; 3], [u32; 3])> = all
            .iter()
            .filter(|m| straddles(brute_range(&v, m.cells), iso))
            .map(|m| (m.cells.lo, m.cells.hi))
            .collect();
        let mut asked: Vec<(CellRange, bool)> = Vec::new();
        let mut wrong_range = None;
        let mut seen = Vec::new();
        let _ = tree.front_to_back(
            eye,
            &mut |r, c| {
                // Whatever is asked about, node or macro-cell, comes with its voxels' range.
                let want = brute_range(&v, c);
                if r != want && wrong_range.is_none() {
                    wrong_range = Some(format!(
                        "asked about {c:?} with range {r:?}, its voxels' is {want:?}"
                    ));
                }
                let on = straddles(r, iso);
                asked.push((c, on));
                on
            },
            &mut |m| {
                seen.push(m);
                ControlFlow::Continue(())
            },
        );
        if let Some(e) = wrong_range {
            return Err(TestCaseError::fail(e));
        }
        for m in &seen {
            prop_assert_eq!(
                m.range,
                brute_range(&v, m.cells),
                "range of macro-cell {:?}",
                m.cells
            );
        }
        let mut seen: Vec<([u32; 3], [u32; 3])> =
            seen.iter().map(|m| (m.cells.lo, m.cells.hi)).collect();
        // Depth first: whatever is asked after an inactive node, inside it, is below it.
        for (i, (a, on)) in asked.iter().enumerate() {
            if *on {
                continue;
            }
            let inside = |b: &CellRange| (0..3).all(|k| a.lo[k] <= b.lo[k] && b.hi[k] <= a.hi[k]);
            if let Some((b, _)) = asked[i + 1..].iter().find(|(b, _)| inside(b)) {
                return Err(TestCaseError::fail(format!(
                    "node {b:?} asked about inside inactive node {a:?}"
                )));
            }
        }
        seen.sort_unstable();
        want.sort_unstable();
        prop_assert_eq!(
            &seen,
            &want,
            "active macro-cells (first and one-past-last cells)"
        );
        Ok(!want.is_empty())
    })
}
