//! The min-max octree against brute force: every node's range is the range of the voxels it
//! touches (the shared layer included), and the traversal hands out macro-cells in the order
//! any ray from the eye meets them.

use firsthit_core::{Ray, Volume, glam::DAffine3, glam::Vec3};
use firsthit_octree::{CellRange, MacroCell, MacroCells, MinMaxOctree, Range};
use firsthit_tests::{config, slab};
use proptest::prelude::*;
use proptest::test_runner::{TestCaseError, TestRunner};
use std::ops::ControlFlow;

/// A volume of random dims (2..=34 voxels per axis) with values from a few kinds of fields;
/// f32 ones hold NaN now and then.
fn volume() -> impl Strategy<Value = Volume<f32>> {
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
            Volume::new(dims, data, DAffine3::IDENTITY).unwrap()
        })
}

/// The range of the voxels `lo..=hi` per axis, NaN as -inf, by looking at each.
fn brute_range(v: &Volume<f32>, cells: CellRange) -> Range {
    let mut r = Range {
        min: f32::INFINITY,
        max: f32::NEG_INFINITY,
    };
    for k in cells.lo[2]..=cells.hi[2] {
        for j in cells.lo[1]..=cells.hi[1] {
            for i in cells.lo[0]..=cells.hi[0] {
                let x = v.value(i as usize, j as usize, k as usize);
                let x = if x.is_nan() { f32::NEG_INFINITY } else { x };
                r.min = r.min.min(x);
                r.max = r.max.max(x);
            }
        }
    }
    r
}

/// Every node of every level against brute force. `range(level, c)` is the tree under test.
fn check_ranges(
    v: &Volume<f32>,
    tree: &MinMaxOctree,
    range: &dyn Fn(usize, [u32; 3]) -> Range,
) -> Result<(), TestCaseError> {
    let (dims, edges) = (v.dims(), tree.macro_cell_edges());
    for level in 0..tree.depth() {
        let g = tree.level_grid(level);
        for z in 0..g[2] {
            for y in 0..g[1] {
                for x in 0..g[0] {
                    let c = [x, y, z];
                    // The node's voxels worked out here, not taken from the tree: its 2^level
                    // macro-cells per axis, and the layer shared with the next node (the
                    // grid's last voxel at the end).
                    let span = |a: usize| edges[a] << level;
                    let cells = CellRange {
                        lo: [0, 1, 2].map(|a| c[a] * span(a)),
                        hi: [0, 1, 2].map(|a| ((c[a] + 1) * span(a)).min(dims[a] as u32 - 1)),
                    };
                    prop_assert_eq!(
                        tree.node_cells(level, c),
                        cells,
                        "level {} node {:?}",
                        level,
                        c
                    );
                    let want = brute_range(v, cells);
                    let got = range(level, c);
                    prop_assert_eq!(got, want, "level {} node {:?}", level, c);
                }
            }
        }
    }
    Ok(())
}

/// Per axis, how many times the macro-cell edge is halved: none for half the cases.
fn edge_shifts() -> impl Strategy<Value = [u32; 3]> {
    prop_oneof![Just([0u32; 3]), prop::array::uniform3(0u32..=4)]
}

fn run_ranges(cases: u32, broken: bool) -> Result<(), String> {
    let mut runner = TestRunner::new(config(cases));
    runner
        .run(&(volume(), 4u32..=16, edge_shifts()), |(v, n, shift)| {
            // Half the cases cubic, half with fewer cells along some axes (thick slices).
            let edges = [0, 1, 2].map(|a| (n >> shift[a]).max(1));
            let tree = if shift == [0; 3] {
                MinMaxOctree::build(&v, n).unwrap()
            } else {
                MinMaxOctree::build_with_edges(&v, edges).unwrap()
            };
            prop_assert_eq!(tree.macro_cell_edges(), edges);
            if broken {
                // Planted bug: macro-cells that leave out the voxel layer they share with
                // their upper neighbours.
                let own = |level: usize, c: [u32; 3]| {
                    let mut cells = tree.node_cells(level, c);
                    for a in 0..3 {
                        if cells.hi[a] < v.dims()[a] as u32 - 1 {
                            cells.hi[a] -= 1;
                        }
                    }
                    brute_range(&v, cells)
                };
                check_ranges(&v, &tree, &own)
            } else {
                check_ranges(&v, &tree, &|l, c| tree.node_range(l, c))
            }
        })
        .map_err(|e| e.to_string())
}

#[test]
fn octree_node_ranges_equal_a_brute_force_scan_shared_layer_included() {
    run_ranges(2000, false).unwrap();
}

#[test]
fn octree_range_property_rejects_ranges_without_the_shared_layer() {
    let e = run_ranges(2000, true).expect_err("the planted bug went unnoticed");
    assert!(e.contains("level"), "{e}");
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

/// Along each ray from the eye, the macro-cells it pierces (a stretch longer than `eps` in
/// front of the eye) come in the order the ray meets them.
fn check_order(
    tree: &dyn MacroCells,
    grid_cells: [u32; 3],
    eye: Vec3,
    dirs: &[Vec3],
) -> Result<(), TestCaseError> {
    let order = emitted(tree, eye);
    let all: usize = {
        let e = tree.macro_cell_edges();
        (0..3)
            .map(|a| grid_cells[a].div_ceil(e[a]) as usize)
            .product()
    };
    prop_assert_eq!(order.len(), all, "every macro-cell once");
    // And each one of the grid's (not one twice and another never): their first cells are
    // `all` distinct multiples of the edges.
    let e = tree.macro_cell_edges();
    let firsts: std::collections::BTreeSet<[u32; 3]> = order.iter().map(|m| m.cells.lo).collect();
    prop_assert_eq!(firsts.len(), all, "a macro-cell handed out twice");
    prop_assert!(
        firsts
            .iter()
            .all(|lo| (0..3).all(|a| lo[a] % e[a] == 0 && lo[a] < grid_cells[a])),
        "a macro-cell off the grid"
    );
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
        for w in met.windows(2) {
            if w[1].0 - w[0].0 > eps {
                prop_assert!(
                    w[0].1 < w[1].1,
                    "ray {:?}: met {:?} at t {} before {:?} at t {}, emitted after it",
                    d,
                    order[w[0].1].index,
                    w[0].0,
                    order[w[1].1].index,
                    w[1].0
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

/// A grid that hands its macro-cells out in storage order, whatever the eye: the planted bug.
struct StorageOrder(MinMaxOctree);

impl MacroCells for StorageOrder {
    fn macro_cell_edges(&self) -> [u32; 3] {
        self.0.macro_cell_edges()
    }
    fn front_to_back(
        &self,
        _eye: Vec3,
        active: &mut dyn FnMut(Range, CellRange) -> bool,
        visit: &mut dyn FnMut(MacroCell) -> ControlFlow<()>,
    ) -> ControlFlow<()> {
        let g = self.0.grid();
        for z in 0..g[2] {
            for y in 0..g[1] {
                for x in 0..g[0] {
                    let c = [x, y, z];
                    let (range, cells) = (self.0.node_range(0, c), self.0.node_cells(0, c));
                    if active(range, cells) {
                        visit(MacroCell {
                            index: c,
                            cells,
                            range,
                        })?;
                    }
                }
            }
        }
        ControlFlow::Continue(())
    }
}

fn run_order(cases: u32, broken: bool) -> Result<(), String> {
    let mut runner = TestRunner::new(config(cases));
    let case = (prop::array::uniform3(1u32..=60), 4u32..=16, edge_shifts()).prop_flat_map(
        |(cells, n, shift)| {
            let edges = [0, 1, 2].map(|a| (n >> shift[a]).max(1));
            (
                Just(cells),
                Just(edges),
                eye(cells, edges),
                prop::collection::vec(prop::array::uniform3(-1.0f32..1.0), 8),
            )
        },
    );
    runner
        .run(&case, |(cells, edges, eye, dirs)| {
            let dims = cells.map(|c| c as usize + 1);
            let v =
                Volume::new(dims, vec![0i16; dims.iter().product()], DAffine3::IDENTITY).unwrap();
            let tree = MinMaxOctree::build_with_edges(&v, edges).unwrap();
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
            if broken {
                check_order(&StorageOrder(tree), cells, eye, &dirs)
            } else {
                check_order(&tree, cells, eye, &dirs)
            }
        })
        .map_err(|e| e.to_string())
}

#[test]
fn macro_cells_come_in_the_order_every_ray_from_the_eye_meets_them() {
    run_order(2000, false).unwrap();
}

#[test]
fn view_order_property_rejects_storage_order() {
    let e = run_order(2000, true).expect_err("the planted bug went unnoticed");
    assert!(e.contains("emitted after it"), "{e}");
}

/// A traversal that asks about every node but descends regardless of the answer (and drops
/// inactive macro-cells only when it hands them out): right macro-cells, no pruning.
struct NoPruning(MinMaxOctree);
impl MacroCells for NoPruning {
    fn macro_cell_edges(&self) -> [u32; 3] {
        self.0.macro_cell_edges()
    }
    fn front_to_back(
        &self,
        eye: Vec3,
        active: &mut dyn FnMut(Range, CellRange) -> bool,
        visit: &mut dyn FnMut(MacroCell) -> ControlFlow<()>,
    ) -> ControlFlow<()> {
        let leaf = std::cell::RefCell::new(std::collections::HashMap::new());
        self.0.front_to_back(
            eye,
            &mut |r, c| {
                leaf.borrow_mut().insert((c.lo, c.hi), active(r, c));
                true
            },
            &mut |m| {
                let on = leaf.borrow().get(&(m.cells.lo, m.cells.hi)) == Some(&true);
                if on {
                    visit(m)
                } else {
                    ControlFlow::Continue(())
                }
            },
        )
    }
}

/// With a threshold query, exactly the macro-cells whose range straddles the threshold come
/// out, and no node inside one found inactive is asked about (the inactive one is pruned).
fn run_straddling(
    cases: u32,
    wrap: impl Fn(MinMaxOctree) -> Box<dyn MacroCells>,
) -> Result<(), String> {
    let mut runner = TestRunner::new(config(cases));
    runner
        .run(&(volume(), 4u32..=16, -1000.0f32..5000.0), |(v, n, iso)| {
            let tree = MinMaxOctree::build(&v, n).unwrap();
            let g = tree.grid();
            let mut want = Vec::new();
            for z in 0..g[2] {
                for y in 0..g[1] {
                    for x in 0..g[0] {
                        if straddles(brute_range(&v, tree.node_cells(0, [x, y, z])), iso) {
                            want.push([x, y, z]);
                        }
                    }
                }
            }
            let tree = wrap(tree);
            let mut asked: Vec<(CellRange, bool)> = Vec::new();
            let mut seen = Vec::new();
            let _ = tree.front_to_back(
                Vec3::splat(-1.0),
                &mut |r, c| {
                    let on = straddles(r, iso);
                    asked.push((c, on));
                    on
                },
                &mut |m| {
                    seen.push(m.index);
                    ControlFlow::Continue(())
                },
            );
            // Depth first: whatever is asked after an inactive node, inside it, is below it.
            for (i, (a, on)) in asked.iter().enumerate() {
                if *on {
                    continue;
                }
                let inside =
                    |b: &CellRange| (0..3).all(|k| a.lo[k] <= b.lo[k] && b.hi[k] <= a.hi[k]);
                if let Some((b, _)) = asked[i + 1..].iter().find(|(b, _)| inside(b)) {
                    return Err(TestCaseError::fail(format!(
                        "node {b:?} asked about inside inactive node {a:?}"
                    )));
                }
            }
            seen.sort();
            want.sort();
            prop_assert_eq!(seen, want);
            Ok(())
        })
        .map_err(|e| e.to_string())
}

fn straddles(r: Range, iso: f32) -> bool {
    r.min < iso && r.max >= iso
}

#[test]
fn only_macro_cells_straddling_the_threshold_are_visited() {
    run_straddling(2000, |t| Box::new(t)).unwrap();
}

#[test]
fn straddling_property_rejects_a_traversal_without_pruning() {
    let e = run_straddling(500, |t| Box::new(NoPruning(t))).expect_err("no pruning passed");
    assert!(e.contains("inside inactive node"), "{e}");
}

/// The tree's ranges take at most 2 % of an i16 volume's bytes with the default macro-cell
/// (the demo chest's size); the figure for every size is printed.
#[test]
fn octree_memory_overhead() {
    let dims = [512usize, 512, 266];
    let v = Volume::new(dims, vec![0i16; dims.iter().product()], DAffine3::IDENTITY).unwrap();
    let bytes = (dims.iter().product::<usize>() * 2) as f64;
    for n in [4, 6, 8, 12, 16] {
        let tree = MinMaxOctree::build(&v, n).unwrap();
        let share = tree.memory_bytes() as f64 / bytes;
        eprintln!(
            "macro-cell {n}: {} bytes, {:.3} % of the volume",
            tree.memory_bytes(),
            100.0 * share
        );
        if n == firsthit_octree::DEFAULT_MACRO_CELL {
            assert!(share <= 0.02, "{share}");
        }
    }
}
