use crate::reference::Traced;
use firsthit_core::{Hit, Image};

/// What a renderer did for one frame.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct FrameStats {
    /// Rays cast (for the reference renderer, one per pixel).
    pub rays: u64,
    /// Cells visited by all rays together (one iteration of the voxel walk each).
    pub ray_steps: u64,
    /// Of those, steps into *boundary cells*: cells with a corner outside the ray's start
    /// class (or NaN), crossed with positive length. A walk that decides a cell by its
    /// corners must test each boundary cell its ray crosses before the hit (and the hit's),
    /// so the reference's count is a floor for any renderer's `ray_steps`, less only what a
    /// proof that a whole box holds no hit (early termination) spares.
    pub boundary_steps: u64,
    /// Of `ray_steps`, those each ray took before its first boundary cell (all of its steps
    /// if it met none). `ray_steps - steps_before_boundary` is what a walk that knew where
    /// each of these rays first meets a boundary cell, and started there, would take.
    pub steps_before_boundary: u64,
    /// Runs of cells wholly in the start class that rays crossed between two boundary cells.
    /// `boundary_steps + boundary_gaps` is what a walk would take that also crossed each such
    /// run in one step: with `boundary_steps` and the above, floors of other walks' steps
    /// on the same rays.
    pub boundary_gaps: u64,
    /// Pixels whose ray hit a surface.
    pub pixels_hit: u64,
    /// Wall-clock time of the render, in seconds.
    pub seconds: f64,
    /// Cell-based rendering: macro-cells the octree traversal handed out (active ones).
    pub macro_cells_visited: u64,
    /// Cell-based rendering: macro-cells projected and rasterised (active ones left with a
    /// boundary cell after trimming, while pixels were still open).
    pub macro_cells_projected: u64,
    /// Seconds spent traversing the octree (and trimming).
    pub octree_seconds: f64,
    /// Seconds spent projecting and rasterising.
    pub raster_seconds: f64,
    /// Seconds spent casting rays (local rays for the cell-based renderer).
    pub rays_seconds: f64,
    /// Cell-based rendering: boxes scanned with early termination (their critical region
    /// marked).
    pub est_boxes: u64,
    /// Cell-based rendering: open pixels early termination dropped without a local ray.
    pub est_dropped: u64,
    /// Cell-based rendering: local rays that missed and were verified clear of the surfaces
    /// (the sound rule's trigger for dropping what follows).
    pub pixels_verified: u64,
    /// Cell-based rendering: pixels hole recovery cast a whole ray for.
    pub holes_found: u64,
    /// Cell-based rendering: of those, pixels that then hit a surface.
    pub holes_recovered: u64,
    /// Seconds spent finding critical regions.
    pub est_seconds: f64,
    /// Seconds spent on hole recovery.
    pub holes_seconds: f64,
}

impl FrameStats {
    /// Adds one ray's walk.
    pub(crate) fn add_steps(&mut self, traced: &Traced) {
        self.ray_steps += traced.steps;
        self.boundary_steps += traced.boundary;
        self.steps_before_boundary += traced.before_boundary;
        self.boundary_gaps += traced.gaps;
    }

    /// Adds another part's counts (not its time).
    pub fn add_counts(&mut self, other: &FrameStats) {
        self.rays += other.rays;
        self.ray_steps += other.ray_steps;
        self.boundary_steps += other.boundary_steps;
        self.steps_before_boundary += other.steps_before_boundary;
        self.boundary_gaps += other.boundary_gaps;
        self.pixels_hit += other.pixels_hit;
        self.macro_cells_visited += other.macro_cells_visited;
        self.macro_cells_projected += other.macro_cells_projected;
        self.est_boxes += other.est_boxes;
        self.est_dropped += other.est_dropped;
        self.pixels_verified += other.pixels_verified;
        self.holes_found += other.holes_found;
        self.holes_recovered += other.holes_recovered;
    }
}

/// The result of rendering: a first hit (or none) per pixel, and statistics.
#[derive(Debug, Clone)]
pub struct Frame {
    /// Per pixel, where its ray first left its start class.
    pub hits: Image<Option<Hit>>,
    /// Per pixel, how many rays were cast for it (local rays, for the cell-based renderer),
    /// saturating; `None` where the renderer does not count them.
    pub rays_per_pixel: Option<Image<u16>>,
    /// What it cost.
    pub stats: FrameStats,
}

impl Frame {
    /// Number of pixels.
    pub fn pixels(&self) -> u64 {
        u64::from(self.hits.width()) * u64::from(self.hits.height())
    }
}
