//! The min-max octree (the paper's section 2.2): the volume's cells grouped into macro-cells of
//! `n^3` cells, each with the least and greatest voxel value it touches, and a tree of ranges
//! above them, so that a threshold query skips every region whose values lie in one class.
//!
//! Built once per volume ([`MinMaxOctree::build`]); a threshold change costs only the query
//! (the `active` predicate of [`MacroCells::front_to_back`]). Cells live in index space: cell
//! `c` is the cube between voxel centres `c` and `c + 1`, so a volume of `d` voxels along an
//! axis has `d - 1` cells there and `ceil((d - 1) / n)` macro-cells, the last one partial.
//!
//! Volumes with thick slices get macro-cells of fewer cells along their coarse axes
//! ([`MinMaxOctree::build_with_edges`], [`edges_for_spacing`]): `n^3` cells of 0.57 mm pixels
//! and 5 mm slices would be 40 mm deep, and a thin airway would leave no macro-cell along it
//! wholly in the air.
//!
//! A macro-cell of `n` cells spans `n + 1` voxels per axis: its range includes the voxel layer
//! it shares with the next macro-cell (a convention the paper leaves open), or a surface that
//! crosses the shared face would be lost. NaN samples count as below every threshold (as the renderers classify them),
//! so they widen a range downwards to `-inf`.

use firsthit_core::glam::Vec3;
use firsthit_core::{Sample, Volume};
use rayon::prelude::*;
use std::ops::ControlFlow;

/// The smallest and largest macro-cell edge, in cells.
pub const MACRO_CELL_SIZES: std::ops::RangeInclusive<u32> = 4..=16;
/// The default macro-cell edge, in cells.
pub const DEFAULT_MACRO_CELL: u32 = 8;
/// The largest macro-cell edge along any axis, in cells (an edge along a coarse axis may be
/// as small as 1).
pub const MAX_EDGE: u32 = 16;

/// Macro-cell edges (cells per axis) for a volume with voxel `spacing` (mm per index step),
/// `n` along the finest axis: an axis `k` or more times coarser (`k` a power of two) gets
/// `n / k` cells, at least 1, so that a macro-cell is about as deep as it is wide in
/// millimetres. Isotropic and nearly isotropic volumes (no axis twice as coarse) get `n^3`.
pub fn edges_for_spacing(n: u32, spacing: [f64; 3]) -> [u32; 3] {
    let finest = spacing.iter().copied().fold(f64::INFINITY, f64::min);
    spacing.map(|s| {
        let ratio = s / finest;
        if !ratio.is_finite() || ratio < 2.0 {
            return n;
        }
        // Halve while the axis is at least twice as coarse again, down to one cell.
        let (mut e, mut r) = (n, ratio);
        while r >= 2.0 && e > 1 {
            e /= 2;
            r /= 2.0;
        }
        e.max(1)
    })
}

/// A closed range of values.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Range {
    /// The least value (NaN counted as `-inf`).
    pub min: f32,
    /// The greatest value.
    pub max: f32,
}

impl Range {
    const EMPTY: Range = Range {
        min: f32::INFINITY,
        max: f32::NEG_INFINITY,
    };

    fn union(self, o: Range) -> Range {
        Range {
            min: self.min.min(o.min),
            max: self.max.max(o.max),
        }
    }
}

/// A box of cells in index space: cells `lo[a] .. hi[a]` (half-open) along each axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CellRange {
    /// The first cell per axis.
    pub lo: [u32; 3],
    /// One past the last cell per axis.
    pub hi: [u32; 3],
}

/// One macro-cell as the traversal hands it out.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MacroCell {
    /// Its position in the grid of macro-cells.
    pub index: [u32; 3],
    /// The cells it holds.
    pub cells: CellRange,
    /// The values of the voxels it touches (its `n + 1` voxel layers per axis).
    pub range: Range,
}

/// A grouping of the cells into macro-cells that can hand out the active ones front to back.
/// The renderers see only this trait, so another structure (a flat grid, a k-d tree) can take
/// the octree's place; `firsthit_verify::macro_cells` (and `firsthit_verify::image`, with the
/// whole renderer) says whether it still works.
pub trait MacroCells: Send + Sync {
    /// The macro-cells' edges, in cells per axis.
    fn macro_cell_edges(&self) -> [u32; 3];

    /// Calls `visit` with exactly the macro-cells that `active` accepts, each once, in an
    /// order in which no macro-cell comes after one it hides from `eye` (index space; inside
    /// the volume or not): along any ray from the eye, macro-cells come in the order the ray
    /// meets them. A macro-cell's `range` is that of the voxels it touches, the layer shared
    /// with its upper neighbours included (NaN counted as -inf), and `active` is asked with
    /// it. `active` may be asked about nodes too, with the range and box of all they hold; it
    /// answers no for a node only if it would for all it holds, and nothing inside a node it
    /// refused need be asked about. `visit` may stop the traversal with `ControlFlow::Break`.
    fn front_to_back(
        &self,
        eye: Vec3,
        active: &mut dyn FnMut(Range, CellRange) -> bool,
        visit: &mut dyn FnMut(MacroCell) -> ControlFlow<()>,
    ) -> ControlFlow<()>;
}

/// Why an octree cannot be built.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum OctreeError {
    /// The macro-cell edge is outside [`MACRO_CELL_SIZES`].
    MacroCellSize(u32),
    /// The volume has no cell (fewer than two voxels along some axis).
    NoCells([usize; 3]),
}

impl std::fmt::Display for OctreeError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            OctreeError::MacroCellSize(n) => write!(
                f,
                "macro-cell size {n} is not in {}..={}",
                MACRO_CELL_SIZES.start(),
                MACRO_CELL_SIZES.end()
            ),
            OctreeError::NoCells(d) => write!(f, "a volume of {d:?} voxels has no cell"),
        }
    }
}

impl std::error::Error for OctreeError {}

/// One level of the tree: a grid of ranges.
#[derive(Debug, Clone)]
struct Level {
    dims: [u32; 3],
    ranges: Vec<Range>,
}

impl Level {
    fn index(&self, c: [u32; 3]) -> usize {
        (c[0] + self.dims[0] * (c[1] + self.dims[1] * c[2])) as usize
    }
}

/// The min-max octree: level 0 holds the macro-cells, each level above halves the grid
/// (rounding up) until one node is left.
#[derive(Debug, Clone)]
pub struct MinMaxOctree {
    /// Cells per macro-cell along each axis.
    edge: [u32; 3],
    /// Cells per axis.
    cells: [u32; 3],
    /// Level 0 (macro-cells) first, the root last.
    levels: Vec<Level>,
}

impl MinMaxOctree {
    /// Builds the tree of `volume` with macro-cells of `n^3` cells (in parallel over slabs of
    /// macro-cells).
    pub fn build<T: Sample>(volume: &Volume<T>, n: u32) -> Result<Self, OctreeError> {
        if !MACRO_CELL_SIZES.contains(&n) {
            return Err(OctreeError::MacroCellSize(n));
        }
        Self::build_with_edges(volume, [n; 3])
    }

    /// Builds the tree of `volume` with macro-cells of `edge[0] x edge[1] x edge[2]` cells
    /// (each 1 to [`MAX_EDGE`]).
    pub fn build_with_edges<T: Sample>(
        volume: &Volume<T>,
        edge: [u32; 3],
    ) -> Result<Self, OctreeError> {
        if let Some(&e) = edge.iter().find(|&&e| !(1..=MAX_EDGE).contains(&e)) {
            return Err(OctreeError::MacroCellSize(e));
        }
        if !volume.has_cells() {
            return Err(OctreeError::NoCells(volume.dims()));
        }
        let d = volume.dims();
        let cells = [d[0] as u32 - 1, d[1] as u32 - 1, d[2] as u32 - 1];
        let dims0 = [0, 1, 2].map(|a| cells[a].div_ceil(edge[a]));
        let [nx, ny, nz] = edge;
        let samples = volume.samples();
        let (sx, sy) = (d[0], d[0] * d[1]);
        // One z-slab of macro-cells per task: the voxels [nz k, nz k + nz] along z, clamped.
        // Per row of macro-cells, the least and greatest value of each voxel column across
        // its rows (y in [ny j, ny j + ny], z likewise) first, element by element (a loop the
        // compiler vectorises), then each macro-cell's run of columns [nx i, nx i + nx].
        let slabs: Vec<Vec<Range>> = (0..dims0[2])
            .into_par_iter()
            .map(|mz| {
                let mut out = Vec::with_capacity((dims0[0] * dims0[1]) as usize);
                let mut lo = vec![0f32; d[0]];
                let mut hi = vec![0f32; d[0]];
                let z0 = (mz * nz) as usize;
                let z1 = ((mz + 1) * nz).min(cells[2]) as usize;
                for my in 0..dims0[1] {
                    let y0 = (my * ny) as usize;
                    let y1 = ((my + 1) * ny).min(cells[1]) as usize;
                    lo.fill(f32::INFINITY);
                    hi.fill(f32::NEG_INFINITY);
                    for z in z0..=z1 {
                        for y in y0..=y1 {
                            let row = &samples[z * sy + y * sx..z * sy + y * sx + d[0]];
                            for ((lo, hi), s) in lo.iter_mut().zip(hi.iter_mut()).zip(row) {
                                let v = s.to_f32();
                                // NaN counts as -inf: it lowers the least value; `max`
                                // passes it over.
                                *lo = lo.min(if v.is_nan() { f32::NEG_INFINITY } else { v });
                                *hi = hi.max(v);
                            }
                        }
                    }
                    out.extend((0..dims0[0]).map(|mx| {
                        let x0 = (mx * nx) as usize;
                        let x1 = ((mx + 1) * nx).min(cells[0]) as usize;
                        Range {
                            min: lo[x0..=x1].iter().copied().fold(f32::INFINITY, f32::min),
                            max: hi[x0..=x1]
                                .iter()
                                .copied()
                                .fold(f32::NEG_INFINITY, f32::max),
                        }
                    }));
                }
                out
            })
            .collect();
        let mut levels = vec![Level {
            dims: dims0,
            ranges: slabs.concat(),
        }];
        while levels.last().is_some_and(|l| l.dims != [1, 1, 1]) {
            let below = levels.last().expect("one level at least");
            let dims = below.dims.map(|c| c.div_ceil(2));
            let mut ranges = vec![Range::EMPTY; (dims[0] * dims[1] * dims[2]) as usize];
            for z in 0..below.dims[2] {
                for y in 0..below.dims[1] {
                    for x in 0..below.dims[0] {
                        let up = (x / 2 + dims[0] * (y / 2 + dims[1] * (z / 2))) as usize;
                        ranges[up] = ranges[up].union(below.ranges[below.index([x, y, z])]);
                    }
                }
            }
            levels.push(Level { dims, ranges });
        }
        Ok(MinMaxOctree {
            edge,
            cells,
            levels,
        })
    }

    /// Cells per macro-cell along each axis.
    pub fn edges(&self) -> [u32; 3] {
        self.edge
    }

    /// Macro-cells per axis.
    pub fn grid(&self) -> [u32; 3] {
        self.levels[0].dims
    }

    /// Levels, the macro-cells' included.
    pub fn depth(&self) -> usize {
        self.levels.len()
    }

    /// The range of node `c` of level `level` (0: macro-cells).
    pub fn node_range(&self, level: usize, c: [u32; 3]) -> Range {
        let l = &self.levels[level];
        l.ranges[l.index(c)]
    }

    /// The grid of level `level`.
    pub fn level_grid(&self, level: usize) -> [u32; 3] {
        self.levels[level].dims
    }

    /// The cells node `c` of level `level` covers.
    pub fn node_cells(&self, level: usize, c: [u32; 3]) -> CellRange {
        let side = self.edge.map(|e| e << level);
        CellRange {
            lo: [0, 1, 2].map(|a| (c[a] * side[a]).min(self.cells[a])),
            hi: [0, 1, 2].map(|a| ((c[a] + 1) * side[a]).min(self.cells[a])),
        }
    }

    /// Bytes the tree's ranges take.
    pub fn memory_bytes(&self) -> usize {
        self.levels
            .iter()
            .map(|l| l.ranges.len() * size_of::<Range>())
            .sum()
    }

    fn descend(
        &self,
        level: usize,
        c: [u32; 3],
        eye: Vec3,
        active: &mut dyn FnMut(Range, CellRange) -> bool,
        visit: &mut dyn FnMut(MacroCell) -> ControlFlow<()>,
    ) -> ControlFlow<()> {
        let range = self.node_range(level, c);
        let cells = self.node_cells(level, c);
        if !active(range, cells) {
            return ControlFlow::Continue(());
        }
        if level == 0 {
            return visit(MacroCell {
                index: c,
                cells,
                range,
            });
        }
        // The sign rule: the child on the eye's side of each splitting plane first; child
        // k ^ near (k = 0..8) never hides one visited before it.
        let below = &self.levels[level - 1];
        let mut near = 0usize;
        for a in 0..3 {
            let side = (self.edge[a] << (level - 1)) as f32;
            let split = (2 * c[a] + 1) as f32 * side;
            if eye[a] >= split {
                near |= 1 << a;
            }
        }
        for k in 0..8 {
            let o = k ^ near;
            let child = [
                2 * c[0] + (o & 1) as u32,
                2 * c[1] + ((o >> 1) & 1) as u32,
                2 * c[2] + ((o >> 2) & 1) as u32,
            ];
            if (0..3).all(|a| child[a] < below.dims[a]) {
                self.descend(level - 1, child, eye, active, visit)?;
            }
        }
        ControlFlow::Continue(())
    }
}

impl MacroCells for MinMaxOctree {
    fn macro_cell_edges(&self) -> [u32; 3] {
        self.edge
    }

    fn front_to_back(
        &self,
        eye: Vec3,
        active: &mut dyn FnMut(Range, CellRange) -> bool,
        visit: &mut dyn FnMut(MacroCell) -> ControlFlow<()>,
    ) -> ControlFlow<()> {
        self.descend(self.levels.len() - 1, [0, 0, 0], eye, active, visit)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn coarse_axes_get_fewer_cells() {
        // The demo phantom (0.7, 0.7, 1 mm): cubic.
        assert_eq!(edges_for_spacing(8, [0.7, 0.7, 1.0]), [8, 8, 8]);
        // The pyradiomics chest CT (0.57 mm pixels, 5 mm slices): 4.6 x 4.6 x 5 mm.
        assert_eq!(edges_for_spacing(8, [0.5703, 0.5703, 5.0]), [8, 8, 1]);
        // Exactly twice, four times as coarse; any axis; the floor of one cell.
        assert_eq!(edges_for_spacing(8, [2.0, 1.0, 4.0]), [4, 8, 2]);
        assert_eq!(edges_for_spacing(16, [1.0, 1.99, 100.0]), [16, 16, 1]);
        assert_eq!(edges_for_spacing(4, [1.0, 1.0, 1.0]), [4, 4, 4]);
    }

    #[test]
    fn edges_outside_one_to_sixteen_are_refused() {
        let v = Volume::new(
            [3, 3, 3],
            vec![0u8; 27],
            firsthit_core::glam::DAffine3::IDENTITY,
        )
        .expect("a volume");
        assert!(MinMaxOctree::build_with_edges(&v, [1, 1, 1]).is_ok());
        assert_eq!(
            MinMaxOctree::build_with_edges(&v, [8, 0, 8]).err(),
            Some(OctreeError::MacroCellSize(0))
        );
        assert_eq!(
            MinMaxOctree::build_with_edges(&v, [8, 8, 17]).err(),
            Some(OctreeError::MacroCellSize(17))
        );
    }
}
