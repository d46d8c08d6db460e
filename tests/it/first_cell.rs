//! The reference renderer against its specification, cell by cell, on hard volumes: thin
//! shells, sub-voxel struts in random directions, a trilinear saddle and white noise.
//!
//! The oracle lists the cells a pixel ray crosses by a slab test of every cell, evaluates
//! the trilinear field in f64 at each cell's entry and exit, and predicts the hit: the first
//! cell whose entry or exit value lies outside the start class. The renderer must hit in that
//! cell, with the predicted threshold, and nowhere when the oracle predicts no hit.

use firsthit_core::{
    Camera, IsoSet, Sample, Volume,
    glam::{DAffine3, DMat3, DVec3, Vec3},
};
use firsthit_intersect::{Crossing, Fast, Intersector, Segment};
use firsthit_phantom::analytic;
use firsthit_pipeline::{NoProgress, Reference, Renderer, VoxelView};
use firsthit_tests::{brute_force_cells, config, trilinear64};
use firsthit_traversal::AmanatidesWoo;
use proptest::prelude::*;
use proptest::test_runner::{TestCaseError, TestRunner};
use std::fmt;
use std::sync::atomic::{AtomicUsize, Ordering};

#[derive(Clone)]
pub(crate) struct Scene {
    pub(crate) name: String,
    pub(crate) volume: Volume<f32>,
    pub(crate) iso: Vec<f32>,
}

impl fmt::Debug for Scene {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} iso {:?}", self.name, self.iso)
    }
}

pub(crate) fn scene() -> impl Strategy<Value = Scene> {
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
    let noise = (any::<u64>(), -0.6f32..0.0, 0.05f32..0.6, any::<bool>()).prop_map(
        move |(seed, lo, gap, two)| Scene {
            name: format!("noise seed {seed}"),
            volume: analytic::noise([n, n, n], seed),
            iso: if two { vec![lo, lo + gap] } else { vec![lo] },
        },
    );
    let placed = prop_oneof![shell, struts, saddle, noise];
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
pub(crate) fn sized_in_world(cam: &Camera, w: u32, h: u32, volume: &Volume<f32>) -> Option<Camera> {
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
pub(crate) fn in_world(cam: &Camera, volume: &Volume<f32>) -> Option<Camera> {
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

pub(crate) fn camera(dims: usize) -> impl Strategy<Value = Camera> {
    let mid = (dims as f64 - 1.0) / 2.0;
    let outside = (prop::array::uniform3(-1.0f64..1.0), 1.2f64..4.0)
        .prop_map(move |(d, r)| DVec3::from(d).normalize_or(DVec3::X) * r * mid);
    let inside = prop::array::uniform3(-0.9f64..0.9).prop_map(move |d| DVec3::from(d) * mid);
    let axis = (0usize..6, 1.5f64..3.0).prop_map(move |(a, r)| {
        let mut d = DVec3::ZERO;
        d[a % 3] = if a < 3 { r * mid } else { -r * mid };
        d
    });
    (
        prop_oneof![outside, inside, axis],
        prop::array::uniform3(-1.0f64..1.0),
        10.0f64..=170.0,
        prop::array::uniform3(-1.0f64..1.0),
    )
        .prop_filter_map("a valid camera", move |(offset, look, fov, up)| {
            let eye = DVec3::splat(mid) + offset;
            let target = DVec3::splat(mid) + DVec3::from(look) * mid * 0.5;
            let up = if DVec3::from(up).length() < 0.1 {
                DVec3::Z
            } else {
                DVec3::from(up)
            };
            Camera::new(eye, target, up, fov, 10, 10).ok()
        })
}

/// What the oracle expects of one pixel.
#[derive(Debug, PartialEq)]
enum Expect {
    Miss,
    /// A hit in this cell, between these parameters, crossing this threshold.
    Hit {
        cell: [u32; 3],
        t0: f64,
        t1: f64,
        iso: u8,
    },
    /// A value within rounding of a threshold decides it: not compared.
    Ambiguous,
}

fn class(iso: &[f32], v: f64) -> u8 {
    iso.iter().filter(|&&t| f64::from(t) <= v).count() as u8
}

fn near_threshold(iso: &[f32], v: f64) -> bool {
    iso.iter().any(|&t| (v - f64::from(t)).abs() < 1e-4)
}

fn expect<T: Sample>(volume: &Volume<T>, iso: &[f32], view: &VoxelView, x: u32, y: u32) -> Expect {
    let ray = view.pixel_ray(x, y);
    let d = volume.dims();
    let hi = [d[0] as u32 - 1, d[1] as u32 - 1, d[2] as u32 - 1];
    let eye = view.eye;
    let inside = (0..3).all(|a| eye[a] >= 0.0 && eye[a] <= hi[a] as f32);
    let start = if inside {
        let v = f64::from(volume.sample(eye));
        if near_threshold(iso, v) {
            return Expect::Ambiguous;
        }
        class(iso, v)
    } else {
        0
    };
    let boundary = |to: u8| if to > start { start } else { start - 1 };
    for (cell, t0, t1) in brute_force_cells(&ray, [0; 3], hi) {
        if t1 <= t0 {
            continue;
        }
        let corners = volume.cell_corners(cell);
        let local = |t: f64| {
            let p = ray.origin.as_dvec3() + ray.dir.as_dvec3() * t;
            std::array::from_fn::<f64, 3, _>(|a| (p[a] - f64::from(cell[a])).clamp(0.0, 1.0))
        };
        let (v0, v1) = (
            trilinear64(&corners, local(t0)),
            trilinear64(&corners, local(t1)),
        );
        if near_threshold(iso, v0) || near_threshold(iso, v1) {
            return Expect::Ambiguous;
        }
        for v in [v0, v1] {
            let c = class(iso, v);
            if c != start {
                return Expect::Hit {
                    cell,
                    t0,
                    t1,
                    iso: boundary(c),
                };
            }
        }
    }
    Expect::Miss
}

fn check<R: Renderer>(r: &R, scene: &Scene, cam: &Camera) -> Result<usize, TestCaseError> {
    let iso = IsoSet::new(&scene.iso).map_err(|e| TestCaseError::fail(e.to_string()))?;
    let frame = r
        .render(&scene.volume, &iso, cam, &NoProgress)
        .map_err(|e| TestCaseError::fail(e.to_string()))?;
    let view =
        VoxelView::new(&scene.volume, cam).map_err(|e| TestCaseError::fail(e.to_string()))?;
    let sorted = iso.values();
    let mut ambiguous = 0;
    for y in 0..cam.height() {
        for x in 0..cam.width() {
            let hit = frame.hits.get(x, y);
            match (expect(&scene.volume, sorted, &view, x, y), hit) {
                (Expect::Ambiguous, _) => ambiguous += 1,
                (Expect::Miss, None) => {}
                (Expect::Hit { t0, t1, iso, cell }, Some(h)) => {
                    let eps = 1e-4 * (1.0 + t1.abs());
                    prop_assert!(
                        f64::from(h.t) >= t0 - eps && f64::from(h.t) <= t1 + eps,
                        "pixel {x},{y}: hit at t {} outside the expected cell {cell:?} ({t0}..{t1})",
                        h.t
                    );
                    prop_assert_eq!(h.iso, iso, "pixel {},{}: threshold", x, y);
                    let dir = cam.pixel_dir(x, y).as_vec3();
                    prop_assert!(
                        (h.normal.length() - 1.0).abs() < 1e-4,
                        "pixel {x},{y}: normal {}",
                        h.normal
                    );
                    prop_assert!(
                        h.normal.dot(dir) <= 1e-6,
                        "pixel {x},{y}: normal {} faces away",
                        h.normal
                    );
                }
                (e, h) => prop_assert!(false, "pixel {x},{y}: expected {e:?}, rendered {h:?}"),
            }
        }
    }
    Ok(ambiguous)
}

fn run<R: Renderer>(r: &R, cases: u32) -> Result<(), String> {
    let config = config(cases);
    let cases = config.cases;
    let mut runner = TestRunner::new(config);
    let ambiguous = AtomicUsize::new(0);
    runner
        .run(&(scene(), camera(20)), |(s, cam)| {
            let cam = in_world(&cam, &s.volume).ok_or_else(|| TestCaseError::reject("camera"))?;
            ambiguous.fetch_add(check(r, &s, &cam)?, Ordering::Relaxed);
            Ok(())
        })
        .map_err(|e| e.to_string())?;
    let ambiguous = ambiguous.into_inner();
    let pixels = cases as usize * 100;
    // Pixels decided by a value within 1e-4 of a threshold are skipped; they must be rare.
    if ambiguous * 100 > pixels {
        return Err(format!("{ambiguous} of {pixels} pixels were ambiguous"));
    }
    Ok(())
}

#[test]
fn reference_hits_the_first_cell_that_leaves_the_start_class() {
    if let Err(e) = run(&Reference::new(AmanatidesWoo, Fast::default()), 1500) {
        panic!("{e}");
    }
}

/// Only looks at the exit value, so a ray that enters a cell already beyond its class (a
/// cap at the border, or a value on a corner) is not stopped there.
struct ExitOnly;
impl Intersector for ExitOnly {
    fn first_crossing(&self, seg: &Segment, iso: &IsoSet, class: u8) -> Option<Crossing> {
        let entry = iso.class(seg.value(0.0));
        if entry != class {
            None
        } else {
            Fast::default().first_crossing(seg, iso, class)
        }
    }
}

/// Believes two thresholds make one class boundary: it tests only the lowest threshold.
struct FirstThresholdOnly;
impl Renderer for FirstThresholdOnly {
    fn render<T: Sample>(
        &self,
        volume: &Volume<T>,
        iso: &IsoSet,
        camera: &Camera,
        progress: &dyn firsthit_pipeline::Progress,
    ) -> Result<firsthit_pipeline::Frame, firsthit_pipeline::RenderError> {
        let lowest = IsoSet::new(&iso.values()[..1]).map_err(|_| {
            firsthit_pipeline::RenderError::NoCells {
                dims: volume.dims(),
            }
        })?;
        Reference::new(AmanatidesWoo, Fast::default()).render(volume, &lowest, camera, progress)
    }
}

#[test]
fn the_first_cell_property_rejects_planted_bugs() {
    assert!(
        run(&Reference::new(AmanatidesWoo, ExitOnly), 600).is_err(),
        "a renderer ignoring entry values passed"
    );
    assert!(
        run(&FirstThresholdOnly, 600).is_err(),
        "a renderer ignoring the second threshold passed"
    );
}
