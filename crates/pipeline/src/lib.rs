//! Renderers composed from the stages, and what turns their output into pictures.
//!
//! This is the only crate that sees every stage. A renderer is generic over its stages so
//! the per-ray loop is monomorphised; [`Choice`] names a combination (from a CLI flag) and is
//! matched once per frame ([`render`]), never per ray.
//!
//! * [`Renderer`]: the seam every renderer implements; it fills a [`Frame`] of [`Hit`]s.
//! * [`CellBased`]: the paper's cell-based first-hit ray caster (section 2), generic over the
//!   macro-cells (octree), the rasteriser, the walk and the intersection.
//! * [`Reference`]: the paper's "conventional" ray caster (section 3): one ray per pixel from
//!   the eye through the whole volume, cell by cell, first hit only. It is the oracle every
//!   faster renderer is checked against.
//! * [`shade`] and [`depth`]: pictures from a frame.
//!
//! Per-frame state (hit buffers, statistics) lives in the frame, never in globals, so frames
//! and image tiles can be rendered concurrently.

#![deny(missing_docs)]

mod cell;
mod choice;
mod est;
pub mod experiments;
mod frame;
mod mask;
mod reference;
mod shade;
mod view;

pub use cell::{CellBased, Optimisations, SCREEN_REGION};
pub use choice::{Choice, IntersectionKind, RendererKind, prepare, render, render_prepared};
pub use est::Est;
pub use frame::{Frame, FrameStats};
pub use reference::Reference;
pub use shade::{Palette, depth, shade};
pub use view::{MAX_INDEX_COORDINATE, SPACING_RANGE, VoxelView, start_class};

use firsthit_core::{Camera, IsoSet, Sample, Volume};
pub use firsthit_core::{Hit, Image};
/// The octree [`prepare`] builds, to keep across frames.
pub use firsthit_octree::{DEFAULT_MACRO_CELL, MinMaxOctree};

/// Why a frame could not be rendered.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RenderError {
    /// The volume is a single slice (or row) along some axis, so it has no cells.
    #[error("volume dims {dims:?}: ray casting needs at least 2 voxels along every axis")]
    NoCells {
        /// The volume's dimensions.
        dims: [usize; 3],
    },
    /// A voxel spacing is outside [`SPACING_RANGE`].
    #[error("voxel spacing {spacing:?} mm: each must be 1e-6..1e6 mm to render")]
    Spacing {
        /// The spacing along each index axis.
        spacing: [f64; 3],
    },
    /// The macro-cell edge is outside what the octree supports.
    #[error("macro-cell size {size}: must be 4..=16 cells")]
    MacroCellSize {
        /// The size asked for.
        size: u32,
    },
    /// The macro-cells handed out a box that is empty or reaches beyond the volume's cells:
    /// they were built for another volume (or a swapped-in structure is broken).
    #[error(
        "macro-cell of cells {lo:?}..{hi:?} is empty or reaches beyond the volume's {cells:?} \
         cells: the macro-cells do not fit this volume (built for another, or broken)"
    )]
    MacroCellOutside {
        /// Its first cell per axis.
        lo: [u32; 3],
        /// One past its last cell per axis.
        hi: [u32; 3],
        /// The volume's cells per axis.
        cells: [u32; 3],
    },
    /// The eye is too far from the volume, in voxels, for single-precision rays.
    #[error("eye at voxel index {eye:?} is too far from the volume (limit {limit} voxels)", limit = view::MAX_INDEX_COORDINATE)]
    EyeOutOfRange {
        /// The eye in index space.
        eye: [f64; 3],
    },
}

/// Called as rows of the image are finished, from any thread.
pub trait Progress: Sync {
    /// `rows` more rows are done.
    fn rows_done(&self, rows: u32);
}

/// A [`Progress`] that ignores everything.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoProgress;

impl Progress for NoProgress {
    fn rows_done(&self, _rows: u32) {}
}

/// The renderer stage's seam: a whole frame of first hits.
pub trait Renderer {
    /// Renders the first hits of `camera`'s pixel rays with the iso-surfaces `iso` of
    /// `volume`, reporting finished rows to `progress`.
    fn render<T: Sample>(
        &self,
        volume: &Volume<T>,
        iso: &IsoSet,
        camera: &Camera,
        progress: &dyn Progress,
    ) -> Result<Frame, RenderError>;
}
