//! The min-max octree against brute force: every node's range is the range of the voxels it
//! touches (the shared layer included), and the traversal hands out macro-cells in the order
//! any ray from the eye meets them.

use firsthit_core::{Sample, Volume, glam::DAffine3, glam::Vec3};
use firsthit_octree::{CellRange, MacroCell, MacroCells, MinMaxOctree, Range};
use firsthit_tests::config;
use firsthit_verify::macro_cells::{brute_range, edge_shifts, volume};
use proptest::prelude::*;
use proptest::test_runner::{TestCaseError, TestRunner};
use std::ops::ControlFlow;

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

/// The volume's values stored as `T` by `to` (NaN and out-of-range values saturate, as `as`
/// does), and that volume's values as f32 again, for the brute-force ranges.
fn stored<T: Sample>(v: &Volume<f32>, to: impl Fn(f32) -> T) -> (Volume<T>, Volume<f32>) {
    let data: Vec<T> = v.samples().iter().map(|&x| to(x)).collect();
    let back: Vec<f32> = data.iter().map(|s| s.to_f32()).collect();
    (
        Volume::new(v.dims(), data, DAffine3::IDENTITY).unwrap(),
        Volume::new(v.dims(), back, DAffine3::IDENTITY).unwrap(),
    )
}

/// Volumes of the integer sample types (a CT's i16, u16, u8) get the ranges brute force finds
/// on their values, for each macro-cell shape.
#[test]
fn octree_ranges_of_integer_volumes_equal_a_brute_force_scan() {
    let mut runner = TestRunner::new(config(1000));
    runner
        .run(&(volume(), 4u32..=16, edge_shifts()), |(v, n, shift)| {
            let edges = [0, 1, 2].map(|a| (n >> shift[a]).max(1));
            let (i16s, i16_values) = stored(&v, |x| x as i16);
            let (u16s, u16_values) = stored(&v, |x| (x + 1000.0) as u16);
            let (u8s, u8_values) = stored(&v, |x| (x / 8.0 + 128.0) as u8);
            let trees = [
                (
                    MinMaxOctree::build_with_edges(&i16s, edges).unwrap(),
                    i16_values,
                ),
                (
                    MinMaxOctree::build_with_edges(&u16s, edges).unwrap(),
                    u16_values,
                ),
                (
                    MinMaxOctree::build_with_edges(&u8s, edges).unwrap(),
                    u8_values,
                ),
            ];
            for (tree, values) in &trees {
                check_ranges(values, tree, &|l, c| tree.node_range(l, c))?;
            }
            Ok(())
        })
        .unwrap();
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
    let build = |v: &Volume<f32>, edges| {
        MinMaxOctree::build_with_edges(v, edges).map_err(|e| e.to_string())
    };
    let r = if broken {
        firsthit_verify::macro_cells::order(|v, e| build(v, e).map(StorageOrder), cases)
    } else {
        firsthit_verify::macro_cells::order(build, cases)
    };
    r.map(|_| ()).map_err(|e| e.to_string())
}

#[test]
fn macro_cells_come_in_the_order_every_ray_from_the_eye_meets_them() {
    run_order(2000, false).unwrap();
}

/// The octree with what it hands out (`handed`) and the ranges it asks about (`asked`)
/// altered: planted bugs.
struct Tweaked {
    tree: MinMaxOctree,
    handed: fn(MacroCell) -> MacroCell,
    asked: fn(Range) -> Range,
}
impl MacroCells for Tweaked {
    fn macro_cell_edges(&self) -> [u32; 3] {
        self.tree.macro_cell_edges()
    }
    fn front_to_back(
        &self,
        eye: Vec3,
        active: &mut dyn FnMut(Range, CellRange) -> bool,
        visit: &mut dyn FnMut(MacroCell) -> ControlFlow<()>,
    ) -> ControlFlow<()> {
        self.tree
            .front_to_back(eye, &mut |r, c| active((self.asked)(r), c), &mut |m| {
                visit((self.handed)(m))
            })
    }
}

/// Planted bug: macro-cells handed out in the right order, but each one cell short along x
/// (where it has more than one): the renderer would trim and walk too little.
fn short_cells(tree: MinMaxOctree) -> Tweaked {
    Tweaked {
        tree,
        handed: |mut m| {
            if m.cells.hi[0] > m.cells.lo[0] + 1 {
                m.cells.hi[0] -= 1;
            }
            m
        },
        asked: |r| r,
    }
}

#[test]
fn view_order_property_rejects_macro_cells_with_the_wrong_cells() {
    let e = firsthit_verify::macro_cells::order(
        |v, edges| {
            MinMaxOctree::build_with_edges(v, edges)
                .map(short_cells)
                .map_err(|e| e.to_string())
        },
        500,
    )
    .expect_err("short macro-cells passed");
    assert!(
        e.message.contains("macro-cells handed out, not in one"),
        "{e}"
    );
}

/// firsthit's octree is a uniform grid of the edges it is asked for (what the checks, which
/// take any split of the cells, leave to it): macro-cell `index` holds the cells from
/// `index * edges`, `edges` per axis, fewer at the grid's end.
#[test]
fn the_octree_hands_out_the_grid_of_its_edges() {
    let case = (
        prop::array::uniform3(1u32..=40),
        4u32..=16,
        edge_shifts(),
        prop::array::uniform3(-1.0f32..2.0),
    );
    let mut runner = TestRunner::new(config(300));
    runner
        .run(&case, |(cells, n, shift, eye)| {
            let edges = [0, 1, 2].map(|a| (n >> shift[a]).max(1));
            let dims = cells.map(|c| c as usize + 1);
            let v = Volume::new(
                dims,
                vec![0.0f32; dims.iter().product()],
                DAffine3::IDENTITY,
            )
            .map_err(|e| TestCaseError::fail(e.to_string()))?;
            let tree = MinMaxOctree::build_with_edges(&v, edges)
                .map_err(|e| TestCaseError::fail(e.to_string()))?;
            prop_assert_eq!(tree.macro_cell_edges(), edges);
            let eye = Vec3::from(eye) * Vec3::from(cells.map(|c| c as f32));
            let mut n = 0usize;
            let _ = tree.front_to_back(eye, &mut |_, _| true, &mut |m| {
                n += 1;
                let want = CellRange {
                    lo: [0, 1, 2].map(|a| m.index[a] * edges[a]),
                    hi: [0, 1, 2].map(|a| ((m.index[a] + 1) * edges[a]).min(cells[a])),
                };
                assert_eq!(m.cells, want, "macro-cell {:?}", m.index);
                ControlFlow::Continue(())
            });
            let grid: usize = (0..3)
                .map(|a| cells[a].div_ceil(edges[a]) as usize)
                .product();
            prop_assert_eq!(n, grid);
            Ok(())
        })
        .unwrap_or_else(|e| panic!("{e}"));
}

/// Macro-cells of one's own that are no grid: whole slabs across x and y, 1, 2, 3, ... cells
/// thick along z (whatever edges are asked for), handed out from the eye's slab outwards.
struct Slabs(Vec<MacroCell>);

impl Slabs {
    fn build(v: &Volume<f32>) -> Slabs {
        let d = v.dims().map(|n| n as u32 - 1);
        let (mut slabs, mut z, mut thick) = (Vec::new(), 0, 1);
        while z < d[2] {
            let cells = CellRange {
                lo: [0, 0, z],
                hi: [d[0], d[1], (z + thick).min(d[2])],
            };
            slabs.push(MacroCell {
                index: [0, 0, slabs.len() as u32],
                cells,
                range: brute_range(v, cells),
            });
            z = cells.hi[2];
            thick += 1;
        }
        Slabs(slabs)
    }
}

impl MacroCells for Slabs {
    fn macro_cell_edges(&self) -> [u32; 3] {
        [0, 0, 0]
    }
    fn front_to_back(
        &self,
        eye: Vec3,
        active: &mut dyn FnMut(Range, CellRange) -> bool,
        visit: &mut dyn FnMut(MacroCell) -> ControlFlow<()>,
    ) -> ControlFlow<()> {
        // A ray moves one way along z: the slabs on each side of the eye's in turn.
        let at = self
            .0
            .iter()
            .position(|m| eye.z < m.cells.hi[2] as f32)
            .unwrap_or(self.0.len() - 1);
        let (below, above) = self.0.split_at(at);
        let order = above.iter().chain(below.iter().rev());
        for m in order {
            if active(m.range, m.cells) {
                visit(*m)?;
            }
        }
        ControlFlow::Continue(())
    }
}

#[test]
fn macro_cells_that_are_no_grid_pass_the_checks_and_the_image() {
    let build = |v: &Volume<f32>, _| Ok(Slabs::build(v));
    firsthit_verify::macro_cells::order(build, 500).unwrap_or_else(|e| panic!("{e}"));
    firsthit_verify::macro_cells::active(build, 500).unwrap_or_else(|e| panic!("{e}"));
    firsthit_verify::image::same_as_reference(
        build,
        firsthit_raster::Hull,
        firsthit_traversal::AmanatidesWoo,
        300,
    )
    .unwrap_or_else(|e| panic!("{e}"));
}

/// The octree built from volumes of each integer sample type passes the checks of a stage
/// that takes that type (`*_of`), through the image too.
#[test]
fn the_octree_of_integer_samples_passes_the_checks_for_its_type() {
    fn checks<T: firsthit_verify::TestSample>() {
        let build = |v: &Volume<T>, edges| {
            MinMaxOctree::build_with_edges(v, edges).map_err(|e| e.to_string())
        };
        let name = T::TYPE.name();
        let order = firsthit_verify::macro_cells::order_of(build, 300)
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        let active = firsthit_verify::macro_cells::active_of(build, 1000)
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        let image = firsthit_verify::image::same_as_reference_of(
            build,
            firsthit_raster::Hull,
            firsthit_traversal::AmanatidesWoo,
            200,
        )
        .unwrap_or_else(|e| panic!("{name}: {e}"));
        eprintln!("{name}: order {order:?}, active {active:?}, image {image:?}");
        assert!(active.exercised > 300 && image.exercised > 50, "{name}");
    }
    checks::<i16>();
    checks::<u16>();
    checks::<u8>();
}

/// A range of u16 samples kept in i16: values above 32767 wrap to negative ones.
fn wrapped_in_i16(r: Range) -> Range {
    Range {
        min: f32::from(r.min as u16 as i16),
        max: f32::from(r.max as u16 as i16),
    }
}

/// Planted bug, one only a stage of integer samples can have: an octree of u16 samples that
/// keeps its ranges in i16 (to halve its memory). `active_of` on u16 volumes rejects it, and
/// so does the image check.
fn ranges_in_i16(tree: MinMaxOctree) -> Tweaked {
    Tweaked {
        tree,
        handed: |mut m| {
            m.range = wrapped_in_i16(m.range);
            m
        },
        asked: wrapped_in_i16,
    }
}

#[test]
fn the_checks_for_a_sample_type_reject_ranges_that_wrap_in_it() {
    let build = |v: &Volume<u16>, edges| {
        MinMaxOctree::build_with_edges(v, edges)
            .map(ranges_in_i16)
            .map_err(|e| e.to_string())
    };
    let e = firsthit_verify::macro_cells::active_of(build, 1000)
        .expect_err("ranges wrapped in i16 went unnoticed");
    assert!(e.to_string().contains("range"), "{e}");
    let e = firsthit_verify::image::same_as_reference_of(
        build,
        firsthit_raster::Hull,
        firsthit_traversal::AmanatidesWoo,
        300,
    )
    .expect_err("ranges wrapped in i16 went unnoticed in the image");
    assert_eq!(e.check, "image::same_as_reference_of");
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

/// `firsthit_verify::macro_cells::active` on the tree wrapped by `wrap`.
fn run_straddling<O: MacroCells>(
    cases: u32,
    wrap: impl Fn(MinMaxOctree) -> O,
) -> Result<(), String> {
    firsthit_verify::macro_cells::active(
        |v, edges| {
            MinMaxOctree::build_with_edges(v, edges)
                .map(&wrap)
                .map_err(|e| e.to_string())
        },
        cases,
    )
    .map(|_| ())
    .map_err(|e| e.to_string())
}

#[test]
fn only_macro_cells_straddling_the_threshold_are_visited() {
    run_straddling(2000, |t| t).unwrap();
}

/// Planted bug: the right macro-cells, each handed out with a range 1 too low at the top
/// (as one that left out a voxel can be): early termination reads it.
fn low_range(tree: MinMaxOctree) -> Tweaked {
    Tweaked {
        tree,
        handed: |mut m| {
            m.range.max -= 1.0;
            m
        },
        asked: |r| r,
    }
}

/// Planted bug: asks about every node with a range 1 too low at the bottom, and hands out
/// what that finds active.
fn asks_with_low_range(tree: MinMaxOctree) -> Tweaked {
    Tweaked {
        tree,
        handed: |m| m,
        asked: |mut r| {
            r.min -= 1.0;
            r
        },
    }
}

#[test]
fn straddling_property_rejects_wrong_ranges() {
    let e = run_straddling(500, low_range).expect_err("low ranges passed");
    assert!(e.contains("range of macro-cell"), "{e}");
    let e = run_straddling(500, asks_with_low_range).expect_err("asking with low ranges passed");
    assert!(e.contains("with range"), "{e}");
}

#[test]
fn straddling_property_rejects_a_traversal_without_pruning() {
    let e = run_straddling(500, NoPruning).expect_err("no pruning passed");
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
