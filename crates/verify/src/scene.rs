//! The scenes and cameras the whole-image checks draw from.

use firsthit_core::{
    Camera, Volume,
    glam::{DAffine3, DMat3, DVec3, Vec3},
};
use firsthit_phantom::analytic;
use proptest::prelude::*;
use std::fmt;

/// A volume (in f32, on a 20^3 grid) and its thresholds.
#[derive(Clone)]
pub struct Scene {
    /// What it is, with its parameters (printed with a failing case).
    pub name: String,
    /// The volume.
    pub volume: Volume<f32>,
    /// Its thresholds, one or two.
    pub iso: Vec<f32>,
}

impl fmt::Debug for Scene {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} iso {:?}", self.name, self.iso)
    }
}

/// Hard volumes of 20^3 voxels: thin shells (0.15 to 2 voxels thick), sub-voxel struts in
/// random directions, a trilinear saddle, white noise with one or two thresholds (the lower
/// one in two cases equal to a voxel's value), integer labels with thresholds on their
/// plateaus ([`analytic::labels`]: the first-hit oracle leaves a pixel that a value on a
/// threshold decides uncompared, so there they check that no pixel hits where none can,
/// and the image checks compare them to the bit); half of them on an anisotropic, rotated,
/// sheared, shifted grid.
pub fn scene() -> impl Strategy<Value = Scene> {
    let n = 20usize;
    let c = prop::array::uniform3(7.0f32..13.0).prop_map(Vec3::from);
    let shell = (c.clone(), 3.0f32..8.0, 0.15f32..2.0).prop_map(move |(c, r, t)| Scene {
        name: format!("thin_shell c {c} r {r} thickness {t}"),
        volume: analytic::thin_shell([n, n, n], c, r, t),
        iso: vec![0.0],
    });
    let struts =
        (any::<u64>(), 2usize..9, 0.15f32..0.8).prop_map(move |(seed, count, sigma)| Scene {
            name: format!("struts seed {seed} count {count} sigma {sigma}"),
            volume: analytic::struts([n, n, n], seed, count, sigma),
            iso: vec![0.0],
        });
    let saddle = (c, -0.5f32..0.5, -3.0f32..3.0).prop_map(move |(c, slope, iso)| Scene {
        name: format!("saddle c {c} slope {slope}"),
        volume: analytic::saddle([n, n, n], c, slope),
        iso: vec![iso],
    });
    let noise = (
        any::<u64>(),
        -0.6f32..0.0,
        0.05f32..0.6,
        any::<bool>(),
        prop::option::of(0usize..n * n * n),
    )
        .prop_map(move |(seed, lo, gap, two, on_sample)| {
            let volume = analytic::noise([n, n, n], seed);
            // Or a threshold equal to one voxel's value.
            let lo = on_sample.map_or(lo, |i| volume.samples()[i]);
            Scene {
                name: format!("noise seed {seed}"),
                volume,
                iso: if two { vec![lo, lo + gap] } else { vec![lo] },
            }
        });
    let labels =
        (any::<u64>(), 1usize..12, 0usize..3).prop_map(move |(seed, count, which)| Scene {
            name: format!("labels seed {seed} count {count}"),
            volume: analytic::labels([n, n, n], seed, count),
            iso: [vec![1.0], vec![2.0], vec![1.0, 2.0]][which].clone(),
        });
    let placed = prop_oneof![shell, struts, saddle, noise, labels];
    // Half the scenes sit on an anisotropic, rotated, sheared, shifted grid.
    (placed, prop::option::of(affine())).prop_map(|(mut s, affine)| {
        if let Some(a) = affine {
            s.name = format!("{} on {a:?}", s.name);
            let dims = s.volume.dims();
            s.volume =
                Volume::new(dims, s.volume.samples().to_vec(), a).unwrap_or_else(|e| panic!("{e}"));
        }
        s
    })
}

fn affine() -> impl Strategy<Value = DAffine3> {
    (
        prop::array::uniform3(0.5f64..1.6),
        prop::array::uniform3(-1.0f64..1.0),
        0.0f64..3.0,
        -0.2f64..0.2,
        prop::array::uniform3(-50.0f64..50.0),
    )
        .prop_map(|(scale, axis, angle, shear, shift)| {
            let rotation = DMat3::from_axis_angle(DVec3::from(axis).normalize_or(DVec3::Z), angle);
            let mut m = rotation * DMat3::from_diagonal(DVec3::from(scale));
            m.z_axis += m.x_axis * shear; // a gantry-tilt-like shear
            DAffine3::from_mat3_translation(m, DVec3::from(shift))
        })
}

/// `cam` (given in the scene's index space) with a `w` x `h` image, placed in the world by the
/// volume's affine.
pub fn sized_in_world(cam: &Camera, w: u32, h: u32, volume: &Volume<f32>) -> Option<Camera> {
    let cam = Camera::new(
        cam.eye(),
        cam.eye() + cam.forward(),
        cam.up(),
        cam.fov_y_degrees(),
        w,
        h,
    )
    .ok()?;
    in_world(&cam, volume)
}

/// A camera given in the scene's index space, placed in the world by its affine.
pub fn in_world(cam: &Camera, volume: &Volume<f32>) -> Option<Camera> {
    let a = volume.voxel_to_world();
    let eye = a.transform_point3(cam.eye());
    let look_at = a.transform_point3(cam.eye() + cam.forward());
    let up = a.transform_vector3(cam.up());
    Camera::new(
        eye,
        look_at,
        up,
        cam.fov_y_degrees(),
        cam.width(),
        cam.height(),
    )
    .ok()
}

/// A camera in the index space of a `dims`^3 grid (10 x 10 pixels): outside (1.2 to 4 half
/// grids from the centre), inside, on an axis, or on a cell face (an integer coordinate: the
/// volume's own face at 0 or `dims - 1`, a macro-cell's face where it is a multiple of the
/// edge) or a lattice point, inside the grid or on its border; looking near the centre, or
/// (one camera in four) straight along an axis with its up along another, so that whole rows
/// of pixel rays have zero components; fields of view 10 to 170 degrees.
pub fn camera(dims: usize) -> impl Strategy<Value = Camera> {
    let mid = (dims as f64 - 1.0) / 2.0;
    let centre = DVec3::splat(mid);
    let outside = (prop::array::uniform3(-1.0f64..1.0), 1.2f64..4.0)
        .prop_map(move |(d, r)| centre + DVec3::from(d).normalize_or(DVec3::X) * r * mid);
    let inside =
        prop::array::uniform3(-0.9f64..0.9).prop_map(move |d| centre + DVec3::from(d) * mid);
    let axis = (0usize..6, 1.5f64..3.0).prop_map(move |(a, r)| {
        let mut d = centre;
        d[a % 3] += if a < 3 { r * mid } else { -r * mid };
        d
    });
    let last = dims as u32 - 1;
    let on_face = (
        prop::array::uniform3(-0.9f64..0.9),
        0usize..3,
        prop_oneof![Just(0u32), Just(last), 0u32..=last],
        any::<bool>(),
    )
        .prop_map(move |(d, a, i, lattice)| {
            let mut p = centre + DVec3::from(d) * mid;
            if lattice {
                p = p.round();
            }
            p[a] = f64::from(i);
            p
        });
    let aligned = prop::option::weighted(0.25, (0usize..6, 1usize..3));
    (
        prop_oneof![outside, inside, axis, on_face],
        prop::array::uniform3(-1.0f64..1.0),
        10.0f64..=170.0,
        prop::array::uniform3(-1.0f64..1.0),
        aligned,
    )
        .prop_filter_map("a valid camera", move |(eye, look, fov, up, aligned)| {
            let (target, up) = match aligned {
                Some((k, j)) => {
                    let mut f = DVec3::ZERO;
                    f[k % 3] = if k < 3 { 1.0 } else { -1.0 };
                    let mut u = DVec3::ZERO;
                    u[(k + j) % 3] = 1.0;
                    (eye + f * mid, u)
                }
                None => {
                    let up = if DVec3::from(up).length() < 0.1 {
                        DVec3::Z
                    } else {
                        DVec3::from(up)
                    };
                    (centre + DVec3::from(look) * mid * 0.5, up)
                }
            };
            Camera::new(eye, target, up, fov, 10, 10).ok()
        })
}

/// Macro-cell edges for a case's size `n` (4..=16): cubic for even `n`; for odd `n` fewer
/// cells along y and z (1 to 3 along z), as thick-slice volumes get.
pub fn edges(n: u32) -> [u32; 3] {
    if n % 2 == 0 {
        [n; 3]
    } else {
        [n, n.div_ceil(2), (n / 4).max(1)]
    }
}
