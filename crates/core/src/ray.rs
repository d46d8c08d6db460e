use glam::Vec3;

/// A ray with an explicit parameter interval: the points `origin + t * dir` for
/// `t_min <= t <= t_max`.
///
/// Rays are values; stages take and return them, never mutate a shared one.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ray {
    /// Where `t = 0` is.
    pub origin: Vec3,
    /// Direction; not necessarily of unit length (in voxel space it carries the spacing).
    pub dir: Vec3,
    /// Start of the interval.
    pub t_min: f32,
    /// End of the interval (may be `f32::INFINITY`).
    pub t_max: f32,
}

impl Ray {
    /// A ray over `[t_min, t_max]`.
    #[inline]
    pub fn new(origin: Vec3, dir: Vec3, t_min: f32, t_max: f32) -> Self {
        debug_assert!(origin.is_finite() && dir.is_finite(), "ray {origin} {dir}");
        debug_assert!(!t_min.is_nan() && !t_max.is_nan());
        Ray {
            origin,
            dir,
            t_min,
            t_max,
        }
    }

    /// A ray from `origin` over `[0, inf)`.
    #[inline]
    pub fn from_origin(origin: Vec3, dir: Vec3) -> Self {
        Ray::new(origin, dir, 0.0, f32::INFINITY)
    }

    /// The point at parameter `t`.
    #[inline(always)]
    pub fn at(&self, t: f32) -> Vec3 {
        self.origin + self.dir * t
    }

    /// The same ray restricted to `[t_min, t_max]`.
    #[inline]
    pub fn with_interval(self, t_min: f32, t_max: f32) -> Self {
        Ray::new(self.origin, self.dir, t_min, t_max)
    }
}
