use glam::Vec3;

/// Where a pixel's ray first left its start class.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    /// Distance from the eye along the ray, in world millimetres.
    pub t: f32,
    /// Index (into the sorted [`crate::IsoSet`]) of the threshold crossed.
    pub iso: u8,
    /// Unit surface normal in world space, oriented towards the viewer.
    pub normal: Vec3,
}
