use firsthit_core::{Hit, Image};

/// What a renderer did for one frame.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct FrameStats {
    /// Rays cast (for the reference renderer, one per pixel).
    pub rays: u64,
    /// Cells visited by all rays together (one iteration of the voxel walk each).
    pub ray_steps: u64,
    /// Pixels whose ray hit a surface.
    pub pixels_hit: u64,
    /// Wall-clock time of the render, in seconds.
    pub seconds: f64,
}

impl FrameStats {
    /// Adds another part's counts (not its time).
    pub fn add_counts(&mut self, other: &FrameStats) {
        self.rays += other.rays;
        self.ray_steps += other.ray_steps;
        self.pixels_hit += other.pixels_hit;
    }
}

/// The result of rendering: a first hit (or none) per pixel, and statistics.
#[derive(Debug, Clone)]
pub struct Frame {
    /// Per pixel, where its ray first left its start class.
    pub hits: Image<Option<Hit>>,
    /// What it cost.
    pub stats: FrameStats,
}

impl Frame {
    /// Number of pixels.
    pub fn pixels(&self) -> u64 {
        u64::from(self.hits.width()) * u64::from(self.hits.height())
    }
}
