use crate::Error;
use glam::DVec3;

/// The widest vertical field of view accepted, in degrees (angioscopy uses very wide ones).
pub const MAX_FOV_DEGREES: f64 = 170.0;
/// The longest image side accepted, in pixels.
pub const MAX_IMAGE_SIDE: u32 = 16384;
/// The most pixels an image may have (64 Mi, e.g. 8192 x 8192): a frame's buffers then stay
/// under about 2.5 GB.
pub const MAX_PIXELS: u64 = 1 << 26;
/// How far from the world origin, in mm, the eye and look-at point may be (10 km): beyond
/// that single-precision rays lose all meaning.
pub const MAX_CAMERA_DISTANCE: f64 = 1e7;

/// A validated perspective pinhole camera in world millimetres.
///
/// Pixel `(x, y)` looks through its centre `(x + 0.5, y + 0.5)`; row 0 is the top of the image
/// (the `up` side), column 0 the left. The basis is right-handed: `right = forward x up`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    eye: DVec3,
    forward: DVec3,
    right: DVec3,
    up: DVec3,
    tan_half_fov_y: f64,
    fov_y_degrees: f64,
    width: u32,
    height: u32,
}

fn camera_error(field: &'static str, value: String) -> Error {
    Error::Camera { field, value }
}

/// A position within `MAX_CAMERA_DISTANCE` of the origin.
fn position(field: &'static str, v: DVec3) -> Result<DVec3, Error> {
    if !v.is_finite() {
        Err(camera_error(
            field,
            format!("{} is not finite", crate::xyz(v)),
        ))
    } else if v.abs().max_element() > MAX_CAMERA_DISTANCE {
        Err(camera_error(
            field,
            format!(
                "{:?},{:?},{:?} is farther than {MAX_CAMERA_DISTANCE} mm",
                v.x, v.y, v.z
            ),
        ))
    } else {
        Ok(v)
    }
}

impl Camera {
    /// A camera at `eye` looking at `look_at`, with `up` giving the image's upward direction
    /// (it need not be orthogonal to the view direction, only not parallel to it), a vertical
    /// field of view in degrees in `(0, 170]`, and an image of `width x height` pixels.
    pub fn new(
        eye: DVec3,
        look_at: DVec3,
        up: DVec3,
        fov_y_degrees: f64,
        width: u32,
        height: u32,
    ) -> Result<Self, Error> {
        let eye = position("eye", eye)?;
        let look_at = position("look-at", look_at)?;
        if !up.is_finite() {
            return Err(camera_error(
                "up",
                format!("{} is not finite", crate::xyz(up)),
            ));
        }
        // Scaled by its largest component, so a huge but finite vector does not overflow.
        let up_hint = up / up.abs().max_element().max(f64::MIN_POSITIVE);
        if !(fov_y_degrees > 0.0 && fov_y_degrees <= MAX_FOV_DEGREES) {
            return Err(camera_error(
                "fov",
                format!("{fov_y_degrees} is not in (0, {MAX_FOV_DEGREES}] degrees"),
            ));
        }
        let pixels = u64::from(width) * u64::from(height);
        if width == 0
            || height == 0
            || width > MAX_IMAGE_SIDE
            || height > MAX_IMAGE_SIDE
            || pixels > MAX_PIXELS
        {
            return Err(camera_error(
                "size",
                format!(
                    "{width}x{height} is not within 1..={MAX_IMAGE_SIDE} pixels per side and {MAX_PIXELS} in all"
                ),
            ));
        }
        let view = look_at - eye;
        let distance = view.length();
        if distance <= 1e-9 * (1.0 + eye.length()) {
            return Err(camera_error(
                "look-at",
                format!("{} is the eye position", crate::xyz(look_at)),
            ));
        }
        let forward = view / distance;
        let right = forward.cross(up_hint);
        let right_len = right.length();
        if right_len <= 1e-9 * up_hint.length() || up_hint.length() == 0.0 {
            return Err(camera_error(
                "up",
                format!(
                    "{} is zero or parallel to the view direction",
                    crate::xyz(up)
                ),
            ));
        }
        let right = right / right_len;
        let up = right.cross(forward);
        let tan_half_fov_y = (fov_y_degrees.to_radians() * 0.5).tan();
        Ok(Camera {
            eye,
            forward,
            right,
            up,
            tan_half_fov_y,
            fov_y_degrees,
            width,
            height,
        })
    }

    /// Eye position (world mm).
    pub fn eye(&self) -> DVec3 {
        self.eye
    }
    /// Unit viewing direction through the image centre.
    pub fn forward(&self) -> DVec3 {
        self.forward
    }
    /// Unit vector towards the image's right edge.
    pub fn right(&self) -> DVec3 {
        self.right
    }
    /// Unit vector towards the image's top edge.
    pub fn up(&self) -> DVec3 {
        self.up
    }
    /// Vertical field of view in degrees.
    pub fn fov_y_degrees(&self) -> f64 {
        self.fov_y_degrees
    }
    /// Image width in pixels.
    pub fn width(&self) -> u32 {
        self.width
    }
    /// Image height in pixels.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// The image-plane offsets `(a, b)` of the centre of pixel `(x, y)` (column and row
    /// index; the centre is at `x + 0.5, y + 0.5`): the unnormalised world direction through
    /// it is `forward + a * right + b * up`.
    #[inline]
    pub fn plane_offsets(&self, x: f64, y: f64) -> (f64, f64) {
        let tan_x = self.tan_half_fov_y * self.width as f64 / self.height as f64;
        let a = (2.0 * (x + 0.5) / self.width as f64 - 1.0) * tan_x;
        let b = (1.0 - 2.0 * (y + 0.5) / self.height as f64) * self.tan_half_fov_y;
        (a, b)
    }

    /// Unit world direction through the centre of pixel `(x, y)`.
    pub fn pixel_dir(&self, x: u32, y: u32) -> DVec3 {
        let (a, b) = self.plane_offsets(x as f64, y as f64);
        (self.forward + a * self.right + b * self.up).normalize()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn centre_pixel_looks_forward_and_corners_span_the_fov() {
        let cam = Camera::new(DVec3::ZERO, DVec3::Y, DVec3::Z, 90.0, 3, 3).unwrap();
        assert!((cam.pixel_dir(1, 1) - DVec3::Y).length() < 1e-12);
        assert!((cam.right() - DVec3::X).length() < 1e-12);
        // Top row looks up; the left column looks to -x.
        assert!(cam.pixel_dir(1, 0).z > 0.0);
        assert!(cam.pixel_dir(0, 1).x < 0.0);
        let (_, b) = cam.plane_offsets(1.0, -0.5);
        assert!((b - 1.0).abs() < 1e-12, "top edge at tan(45)");
    }

    #[test]
    fn rejects_degenerate_cameras() {
        let e = DVec3::new(1.0, 2.0, 3.0);
        let err = Camera::new(e, e, DVec3::Z, 60.0, 8, 8).unwrap_err();
        assert!(
            err.to_string()
                .contains("look-at 1,2,3 is the eye position"),
            "{err}"
        );
        assert!(Camera::new(DVec3::ZERO, DVec3::Z, DVec3::Z, 60.0, 8, 8).is_err());
        assert!(Camera::new(DVec3::ZERO, DVec3::Y, DVec3::Z, 0.0, 8, 8).is_err());
        assert!(Camera::new(DVec3::ZERO, DVec3::Y, DVec3::Z, f64::NAN, 8, 8).is_err());
        assert!(Camera::new(DVec3::ZERO, DVec3::Y, DVec3::Z, 171.0, 8, 8).is_err());
        assert!(Camera::new(DVec3::ZERO, DVec3::Y, DVec3::Z, 60.0, 0, 8).is_err());
        assert!(Camera::new(DVec3::ZERO, DVec3::Y, DVec3::Z, 60.0, 16384, 16384).is_err());
        assert!(
            Camera::new(
                DVec3::ZERO,
                DVec3::Y,
                DVec3::new(0.0, 1e200, 1e200),
                60.0,
                8,
                8
            )
            .is_ok()
        );
        assert!(Camera::new(DVec3::ZERO, DVec3::Y, DVec3::ZERO, 60.0, 8, 8).is_err());
        assert!(Camera::new(DVec3::NAN, DVec3::Y, DVec3::Z, 60.0, 8, 8).is_err());
        assert!(Camera::new(DVec3::splat(1e300), DVec3::Y, DVec3::Z, 60.0, 8, 8).is_err());
    }
}
