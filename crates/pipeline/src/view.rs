use crate::RenderError;
use firsthit_core::{
    Camera, Class, IsoSet, Ray, Sample, Volume,
    glam::{DMat3, Mat3, Vec3},
};

/// The largest index-space eye coordinate a frame accepts: f32 then still resolves about a
/// hundredth of a voxel.
pub const MAX_INDEX_COORDINATE: f64 = 1e5;

/// The voxel spacings (mm) a frame accepts: beyond them a volume's index space and its world
/// space differ by so many orders of magnitude that the f32 rays of the one and the f64
/// projection of the other no longer agree.
pub const SPACING_RANGE: std::ops::RangeInclusive<f64> = 1e-6..=1e6;

/// A camera expressed in a volume's voxel index space, set up once per frame.
///
/// Pixel rays have unit length in world space, so their parameter `t` is the distance from
/// the eye in millimetres; in index space the direction carries the inverse affine.
#[derive(Debug, Clone, Copy)]
pub struct VoxelView {
    camera: Camera,
    /// The eye in index space.
    pub eye: Vec3,
    forward: Vec3,
    pub(crate) right: Vec3,
    pub(crate) up: Vec3,
    /// Maps an index-space gradient to a world-space one (the inverse affine, transposed).
    pub gradient_to_world: Mat3,
    /// Maps an index-space direction to a world-space one (the affine's linear part).
    pub dir_to_world: Mat3,
}

impl VoxelView {
    /// The view of `camera` on `volume`, or an error when the volume has no cell, when its
    /// spacing is absurd, or when the eye lies so far out in index space (a far eye, a minute
    /// spacing) that single-precision rays would be meaningless. Every renderer starts here.
    pub fn new<T: Sample>(volume: &Volume<T>, camera: &Camera) -> Result<Self, RenderError> {
        if !volume.has_cells() {
            return Err(RenderError::NoCells {
                dims: volume.dims(),
            });
        }
        let spacing = volume.spacing();
        if !spacing.to_array().iter().all(|s| SPACING_RANGE.contains(s)) {
            return Err(RenderError::Spacing {
                spacing: spacing.to_array(),
            });
        }
        let w2v = volume.world_to_voxel();
        let m: DMat3 = w2v.matrix3;
        let eye = w2v.transform_point3(camera.eye());
        if !eye.is_finite() || eye.abs().max_element() > MAX_INDEX_COORDINATE {
            return Err(RenderError::EyeOutOfRange {
                eye: eye.to_array(),
            });
        }
        Ok(VoxelView {
            camera: *camera,
            eye: eye.as_vec3(),
            forward: (m * camera.forward()).as_vec3(),
            right: (m * camera.right()).as_vec3(),
            up: (m * camera.up()).as_vec3(),
            gradient_to_world: m.transpose().as_mat3(),
            dir_to_world: volume.voxel_to_world().matrix3.as_mat3(),
        })
    }

    /// The camera.
    pub fn camera(&self) -> &Camera {
        &self.camera
    }

    /// The ray through the centre of pixel `(x, y)`, in index space, over `[0, inf)`.
    #[inline]
    pub fn pixel_ray(&self, x: u32, y: u32) -> Ray {
        let (a, b) = self.camera.plane_offsets(f64::from(x), f64::from(y));
        self.ray_through(a, b)
    }

    /// The image-plane offsets of every column and of every row: [`Camera::plane_offsets`]'s
    /// `a` depends on the column alone and `b` on the row alone, so a renderer casting several
    /// rays per pixel looks them up instead of dividing again (three f64 divisions a ray).
    pub(crate) fn offset_tables(&self) -> (Vec<f64>, Vec<f64>) {
        let c = &self.camera;
        let a = (0..c.width()).map(|x| c.plane_offsets(f64::from(x), 0.0).0);
        let b = (0..c.height()).map(|y| c.plane_offsets(0.0, f64::from(y)).1);
        (a.collect(), b.collect())
    }

    /// The ray through the image-plane offsets `(a, b)` of a pixel: [`Self::pixel_ray`] of the
    /// pixel whose offsets they are.
    #[inline]
    pub(crate) fn ray_through(&self, a: f64, b: f64) -> Ray {
        let inv_len = (1.0 / (1.0 + a * a + b * b).sqrt()) as f32;
        let (a, b) = (a as f32, b as f32);
        let dir = (self.forward + self.right * a + self.up * b) * inv_len;
        Ray::from_origin(self.eye, dir)
    }

    /// A unit world-space normal from an index-space gradient, oriented to face the viewer
    /// of `ray` (an index-space pixel ray). A vanishing gradient faces the viewer.
    #[inline]
    pub fn facing_normal(&self, gradient: Vec3, ray: &Ray) -> Vec3 {
        // n_world . d_world = (M^T g) . (M^-1 d) = g . d: orient in index space.
        let flip = if gradient.dot(ray.dir) > 0.0 {
            -1.0
        } else {
            1.0
        };
        let n = (self.gradient_to_world * gradient * flip).normalize_or_zero();
        if n == Vec3::ZERO {
            -(self.dir_to_world * ray.dir).normalize()
        } else {
            n
        }
    }
}

/// The class every pixel ray starts in: that of the value at the eye when the eye is inside
/// the volume's cells, else the outside class (below every threshold).
pub fn start_class<T: Sample>(volume: &Volume<T>, iso: &IsoSet, eye: Vec3) -> Class {
    if volume.cell_box().contains(eye) {
        iso.class(volume.sample(eye))
    } else {
        iso.outside_class()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use firsthit_core::glam::{DAffine3, DVec3};

    /// Rays from the offset tables are the pixel rays, to the bit, on wide and narrow images
    /// and fields of view, through an oblique affine.
    #[test]
    fn rays_from_the_offset_tables_are_the_pixel_rays() {
        let affine = DAffine3::from_cols_array(&[
            0.7, 0.1, 0.0, -0.05, 0.7, 0.02, 0.0, 0.0, 2.5, -90.0, 12.0, 300.0,
        ]);
        let volume = Volume::new([4, 5, 6], vec![0i16; 120], affine).unwrap();
        for (fov, w, h) in [
            (30.0, 37, 19),
            (90.0, 8, 64),
            (170.0, 101, 100),
            (1e-3, 3, 1),
        ] {
            let camera = Camera::new(
                DVec3::new(-80.0, 20.0, 310.0),
                DVec3::new(3.0, -7.0, 290.0),
                DVec3::Z,
                fov,
                w,
                h,
            )
            .unwrap();
            let view = VoxelView::new(&volume, &camera).unwrap();
            let (a, b) = view.offset_tables();
            for y in 0..h {
                for x in 0..w {
                    let (want, got) = (
                        view.pixel_ray(x, y),
                        view.ray_through(a[x as usize], b[y as usize]),
                    );
                    assert_eq!(
                        (
                            want.origin.to_array().map(f32::to_bits),
                            want.dir.to_array().map(f32::to_bits)
                        ),
                        (
                            got.origin.to_array().map(f32::to_bits),
                            got.dir.to_array().map(f32::to_bits)
                        ),
                        "fov {fov} {w}x{h} pixel ({x}, {y})"
                    );
                }
            }
        }
    }
}
