//! A whole renderer ([`Renderer`]) against the first-hit rule, pixel by pixel, on hard
//! volumes.
//!
//! The oracle lists the cells a pixel ray crosses by a slab test of every cell (the
//! renderer's own rays, checked against a pinhole camera worked out here), evaluates
//! the trilinear field in f64 at each cell's entry and exit, and predicts the hit: the first
//! cell whose entry or exit value lies outside the start class (the class of the value at
//! the eye when the eye is in the volume, else the class below every threshold).

use crate::oracle::{brute_force_cells, trilinear64};
use crate::scene::{Scene, camera, in_world, scene};
use crate::{Failure, Report, config, fail, failure};
use firsthit_core::{Camera, IsoSet, Sample, Volume, glam::DAffine3};
use firsthit_pipeline::{NoProgress, Renderer, VoxelView};
use proptest::prelude::*;
use proptest::test_runner::{TestCaseError, TestRunner};
use std::sync::atomic::{AtomicUsize, Ordering};

/// The renderer hits every pixel of [`scene`]s seen by [`camera`]s (10 x 10 pixels, placed
/// in the world by the scene's affine) in the first cell its ray crosses whose entry or exit
/// value lies outside the start class, between that cell's entry and exit, on the threshold
/// crossed, with a unit normal facing the eye; and it misses every pixel whose ray never
/// leaves its class. This is the rule of a renderer whose intersection decides by a cell's
/// entry and exit values (the fast one): an exact intersection may rightly hit earlier, in a
/// cell that a surface enters and leaves. Pixels that a value within 1e-4 of a threshold
/// decides are not compared; they must be under 1 % of all. `exercised`: the scenes with a
/// pixel hit.
pub fn first_hits<R: Renderer>(r: &R, cases: u32) -> Result<Report, Failure> {
    let config = config(cases);
    let cases = config.cases;
    let ambiguous = AtomicUsize::new(0);
    let exercised = AtomicUsize::new(0);
    TestRunner::new(config)
        .run(&(scene(), camera(20)), |(s, cam)| {
            let cam = in_world(&cam, &s.volume).ok_or_else(|| TestCaseError::reject("camera"))?;
            let (not_compared, hit) = check_frame(r, &s, &cam)?;
            ambiguous.fetch_add(not_compared, Ordering::Relaxed);
            exercised.fetch_add(usize::from(hit > 0), Ordering::Relaxed);
            Ok(())
        })
        .map_err(|e| failure("renderer::first_hits", cases, e.to_string()))?;
    let ambiguous = ambiguous.into_inner();
    let pixels = cases as usize * 100;
    // Pixels decided by a value within 1e-4 of a threshold are skipped; they must be rare.
    if ambiguous * 100 > pixels {
        return Err(failure(
            "renderer::first_hits",
            cases,
            format!("{ambiguous} of {pixels} pixels were ambiguous"),
        ));
    }
    Ok(Report {
        cases,
        exercised: exercised.into_inner(),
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

/// The oracle walks the renderer's own pixel rays ([`VoxelView::pixel_ray`], so that it
/// and the renderer agree on every cell a ray grazes); this checks those rays against a
/// pinhole camera worked out here in f64: from the eye, through the centre of pixel `(x, y)`
/// on an image plane one unit ahead whose height is `2 tan(fov / 2)`, mapped into index
/// space by the inverse of the volume's affine, the direction's world length one (so that
/// a hit's `t` is millimetres from the eye).
fn check_pixel_ray(
    to_index: &DAffine3,
    cam: &Camera,
    view: &VoxelView,
    x: u32,
    y: u32,
) -> Result<(), TestCaseError> {
    let (w, h) = (f64::from(cam.width()), f64::from(cam.height()));
    let half_height = (cam.fov_y_degrees().to_radians() / 2.0).tan();
    let a = ((f64::from(x) + 0.5) / w * 2.0 - 1.0) * half_height * w / h;
    let b = (1.0 - (f64::from(y) + 0.5) / h * 2.0) * half_height;
    let world = (cam.forward() + cam.right() * a + cam.up() * b).normalize();
    let eye = to_index.transform_point3(cam.eye());
    let dir = to_index.transform_vector3(world);
    let ray = view.pixel_ray(x, y);
    let eye_off = (ray.origin.as_dvec3() - eye).length();
    let dir_off = (ray.dir.as_dvec3() - dir).length() / dir.length();
    prop_assert!(
        eye_off <= 1e-5 * (1.0 + eye.length()) && dir_off <= 1e-5,
        "pixel {x},{y}: the renderer's ray {ray:?} is not the camera's (eye {eye}, direction \
         {dir}: {eye_off} voxel and {dir_off} of the direction off)"
    );
    Ok(())
}

/// Checks one frame of `r` against the oracle; returns the number of pixels not compared and
/// the number hit.
pub fn check_frame<R: Renderer>(
    r: &R,
    scene: &Scene,
    cam: &Camera,
) -> Result<(usize, u64), TestCaseError> {
    let iso = IsoSet::new(&scene.iso).map_err(fail)?;
    let frame = r
        .render(&scene.volume, &iso, cam, &NoProgress)
        .map_err(fail)?;
    let view = VoxelView::new(&scene.volume, cam).map_err(fail)?;
    let sorted = iso.values();
    let mut ambiguous = 0;
    let to_index = scene.volume.voxel_to_world().inverse();
    for y in 0..cam.height() {
        for x in 0..cam.width() {
            check_pixel_ray(&to_index, cam, &view, x, y)?;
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
    let hit = frame.hits.pixels().iter().filter(|h| h.is_some()).count() as u64;
    Ok((ambiguous, hit))
}
