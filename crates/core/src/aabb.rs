use crate::Ray;
use glam::Vec3;

/// An axis-aligned box `[min, max]` (closed).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Aabb {
    /// Lower corner.
    pub min: Vec3,
    /// Upper corner.
    pub max: Vec3,
}

impl Aabb {
    /// The box between two corners; `min <= max` componentwise.
    pub fn new(min: Vec3, max: Vec3) -> Self {
        debug_assert!(min.cmple(max).all(), "box {min} {max}");
        Aabb { min, max }
    }

    /// Whether `p` lies in the closed box.
    #[inline]
    pub fn contains(&self, p: Vec3) -> bool {
        p.cmpge(self.min).all() && p.cmple(self.max).all()
    }

    /// The slab test: the parameter interval of `ray` inside the box, clipped to the ray's own
    /// interval, or `None` when it is empty or a single point.
    ///
    /// Plane crossings are computed as `(plane - origin) * (1 / dir)`, the same expression the
    /// voxel walk uses, so a box's entry parameter equals the walk's parameter for the same
    /// plane to the bit. A direction component whose inverse is infinite (zero of either sign,
    /// or subnormal) makes that slab all or nothing, decided by the origin alone and
    /// half-open (`min <= o < max`): a ray lying in a face shared by two boxes (or cells)
    /// belongs to the upper one only, and one lying in a box's upper face misses it.
    #[inline]
    pub fn clip(&self, ray: &Ray) -> Option<(f32, f32)> {
        self.clip_with_axis(ray).map(|(t0, t1, _)| (t0, t1))
    }

    /// As [`Aabb::clip`], also saying which axis' slab the entry parameter came from
    /// (`None` when the ray's own `t_min` was the later bound, e.g. it starts inside).
    #[inline]
    pub fn clip_with_axis(&self, ray: &Ray) -> Option<(f32, f32, Option<usize>)> {
        self.clip_with_inverse(ray, Vec3::ONE / ray.dir)
    }

    /// As [`Aabb::clip_with_axis`], given the direction's componentwise inverse `inv`
    /// (`1 / ray.dir`, computed by the caller who needs it too): the same test to the bit.
    #[inline]
    pub fn clip_with_inverse(&self, ray: &Ray, inv: Vec3) -> Option<(f32, f32, Option<usize>)> {
        let mut t0 = ray.t_min;
        let mut t1 = ray.t_max;
        let mut axis = None;
        for a in 0..3 {
            let o = ray.origin[a];
            let inv = inv[a];
            // Zero (of either sign) or so small that its inverse overflows: parallel to the
            // slab, in it or not by the origin alone (a subnormal drift is below f32 anyway).
            // Half-open, so a ray lying in a face two boxes share is in exactly one of them.
            if !inv.is_finite() {
                if o < self.min[a] || o >= self.max[a] {
                    return None;
                }
                continue;
            }
            let ta = (self.min[a] - o) * inv;
            let tb = (self.max[a] - o) * inv;
            let (near, far) = if ta <= tb { (ta, tb) } else { (tb, ta) };
            if near > t0 {
                t0 = near;
                axis = Some(a);
            }
            if far < t1 {
                t1 = far;
            }
        }
        (t0 < t1).then_some((t0, t1, axis))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn unit() -> Aabb {
        Aabb::new(Vec3::ZERO, Vec3::ONE)
    }

    #[test]
    fn clip_through_the_middle() {
        let r = Ray::from_origin(Vec3::new(-1.0, 0.5, 0.5), Vec3::X);
        assert_eq!(unit().clip_with_axis(&r), Some((1.0, 2.0, Some(0))));
    }

    #[test]
    fn negative_zero_component_is_parallel() {
        let r = Ray::from_origin(Vec3::new(0.5, -1.0, 0.5), Vec3::new(-0.0, 1.0, -0.0));
        assert_eq!(unit().clip(&r), Some((1.0, 2.0)));
        let outside = Ray::from_origin(Vec3::new(1.5, -1.0, 0.5), Vec3::new(-0.0, 1.0, 0.0));
        assert_eq!(unit().clip(&outside), None);
    }

    #[test]
    fn subnormal_component_is_parallel() {
        // Regression (review): 1 / 1e-40 overflows, and 0 * inf made the slab NaN.
        let r = Ray::from_origin(Vec3::new(0.0, -1.0, 0.5), Vec3::new(1e-40, 1.0, 0.0));
        assert_eq!(unit().clip(&r), Some((1.0, 2.0)));
    }

    #[test]
    fn starting_inside_begins_at_t_min() {
        let r = Ray::from_origin(Vec3::splat(0.5), Vec3::new(1.0, 1.0, 0.0));
        assert_eq!(unit().clip_with_axis(&r), Some((0.0, 0.5, None)));
    }

    #[test]
    fn behind_the_ray_misses() {
        let r = Ray::from_origin(Vec3::new(2.0, 0.5, 0.5), Vec3::X);
        assert_eq!(unit().clip(&r), None);
    }
}
