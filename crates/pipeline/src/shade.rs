use firsthit_core::{Camera, Hit, Image, glam::Vec3};

/// A colour (linear RGB in `[0, 1]`) per threshold, and the background.
#[derive(Debug, Clone, PartialEq)]
pub struct Palette {
    /// Colour of the surface of threshold `i` (sorted order); cycled when shorter.
    pub surfaces: Vec<[f32; 3]>,
    /// Colour of pixels without a hit.
    pub background: [f32; 3],
}

impl Default for Palette {
    fn default() -> Self {
        Palette {
            surfaces: vec![
                [0.92, 0.86, 0.72], // bone
                [0.80, 0.22, 0.18], // vessel / soft tissue
                [0.72, 0.80, 0.92], // metal
                [0.35, 0.75, 0.40],
                [0.85, 0.65, 0.20],
            ],
            background: [0.02, 0.02, 0.03],
        }
    }
}

impl Palette {
    /// The colour of threshold `iso`: the list cycled, light grey if it is empty.
    pub fn surface(&self, iso: u8) -> [f32; 3] {
        match self.surfaces.len() {
            0 => [0.8; 3],
            n => self.surfaces[usize::from(iso) % n],
        }
    }
}

/// Lights a frame with a head light: Lambert plus a small Blinn highlight, each threshold in
/// its own colour. Normals already face the viewer.
pub fn shade(hits: &Image<Option<Hit>>, camera: &Camera, palette: &Palette) -> Image<[u8; 3]> {
    let w = hits.width();
    let to_u8 = |c: f32| (c.clamp(0.0, 1.0).powf(1.0 / 2.2) * 255.0 + 0.5) as u8;
    let mut out = Image::new(w, hits.height(), [0u8; 3]);
    for (i, (px, hit)) in out.pixels_mut().iter_mut().zip(hits.pixels()).enumerate() {
        let rgb = match hit {
            None => palette.background,
            Some(hit) => {
                let (x, y) = (i as u32 % w, i as u32 / w);
                let to_eye = -camera.pixel_dir(x, y).as_vec3();
                let lambert = hit.normal.dot(to_eye).max(0.0);
                let base = Vec3::from(palette.surface(hit.iso));
                let c = base * (0.10 + 0.90 * lambert) + Vec3::splat(0.25 * lambert.powi(40));
                c.to_array()
            }
        };
        *px = rgb.map(to_u8);
    }
    out
}

/// Distance from the eye to each pixel's hit in mm, `+inf` where nothing was hit.
pub fn depth(hits: &Image<Option<Hit>>) -> Image<f32> {
    hits.map(|h| h.map_or(f32::INFINITY, |h| h.t))
}
