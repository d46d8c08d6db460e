//! The rasteriser against brute force: every pixel whose centre ray meets the box is handed
//! out, and every pixel handed out lies within one pixel of one whose ray does (sub-pixel
//! rays within a pixel of its centre are tried).
//!
//! The property itself is `firsthit_verify::raster`'s; here it runs on the crate's raster,
//! on planted bugs it must reject, and on pinned counterexamples.

use firsthit_core::{Camera, glam::DMat3, glam::DVec3, glam::Vec3};
use firsthit_raster::{Hull, Projection, Raster};
use firsthit_verify::raster::{Case, check_box};

fn run<R: Raster>(raster: &R, cases: u32) -> Result<(), String> {
    firsthit_verify::raster::coverage(raster, cases)
        .map(|_| ())
        .map_err(|e| e.to_string())
}

#[test]
fn raster_hands_out_every_pixel_that_sees_the_box_and_at_most_a_pixel_more() {
    run(&Hull, 2000).unwrap_or_else(|e| panic!("{e}"));
}

/// Planted bug: the projected outline's bounding rectangle (too many pixels).
struct Rectangle;
impl Raster for Rectangle {
    fn scan(&self, p: &Projection, lo: Vec3, hi: Vec3, row: &mut dyn FnMut(u32, u32, u32)) {
        let mut rows: Vec<(u32, u32, u32)> = Vec::new();
        Hull.scan(p, lo, hi, &mut |y, x0, x1| rows.push((y, x0, x1)));
        let (Some(x0), Some(x1)) = (
            rows.iter().map(|r| r.1).min(),
            rows.iter().map(|r| r.2).max(),
        ) else {
            return;
        };
        for &(y, _, _) in &rows {
            row(y, x0, x1);
        }
    }
}

/// Planted bug: the outline shrunk by a row at the top and the bottom.
struct Shrunk;
impl Raster for Shrunk {
    fn scan(&self, p: &Projection, lo: Vec3, hi: Vec3, row: &mut dyn FnMut(u32, u32, u32)) {
        let mut rows: Vec<(u32, u32, u32)> = Vec::new();
        Hull.scan(p, lo, hi, &mut |y, x0, x1| rows.push((y, x0, x1)));
        let n = rows.len();
        for (i, &(y, x0, x1)) in rows.iter().enumerate() {
            if i > 0 && i + 1 < n {
                row(y, x0, x1);
            }
        }
    }
}

/// Planted bug: exactly the pixels whose centres lie inside the projected outline, with no
/// margin for the f32 rays' stray (the hull's rows where the box is not wholly in front).
struct NoMargin;
impl Raster for NoMargin {
    fn scan(&self, p: &Projection, lo: Vec3, hi: Vec3, row: &mut dyn FnMut(u32, u32, u32)) {
        let corners: Vec<_> = (0..8)
            .map(|i| {
                let pick = |a: usize| if i >> a & 1 == 1 { hi[a] } else { lo[a] };
                p.camera_coords(DVec3::new(pick(0).into(), pick(1).into(), pick(2).into()))
            })
            .collect();
        if corners.iter().any(|c| c.x <= 1e-9) {
            return Hull.scan(p, lo, hi, row);
        }
        let px: Vec<_> = corners.iter().map(|&c| p.to_pixel(c)).collect();
        // Inside the convex hull of the corners: on the inner side of some hull edge for
        // none of them, found by testing every pair of corners as a candidate edge.
        let inside = |x: f64, y: f64| {
            (0..8).all(|a| {
                (0..8).all(|b| {
                    let (pa, pb) = (px[a], px[b]);
                    let n = (pb.y - pa.y, pa.x - pb.x);
                    let side =
                        |q: firsthit_core::glam::DVec2| n.0 * (q.x - pa.x) + n.1 * (q.y - pa.y);
                    // An edge of the hull has every corner on one side; the point must be on it.
                    let (mut lo_s, mut hi_s) = (0f64, 0f64);
                    for &q in &px {
                        lo_s = lo_s.min(side(q));
                        hi_s = hi_s.max(side(q));
                    }
                    let s = side(firsthit_core::glam::DVec2::new(x, y));
                    !(lo_s >= -1e-12 && s < 0.0 || hi_s <= 1e-12 && s > 0.0)
                })
            })
        };
        let (w, h) = p.size();
        for y in 0..h {
            let xs: Vec<u32> = (0..w)
                .filter(|&x| inside(f64::from(x), f64::from(y)))
                .collect();
            if let (Some(&x0), Some(&x1)) = (xs.first(), xs.last()) {
                row(y, x0, x1);
            }
        }
    }
}

#[test]
fn the_raster_property_rejects_planted_bugs() {
    let e = run(&Rectangle, 2000).expect_err("the bounding rectangle passed");
    assert!(e.contains("no ray within a pixel"), "{e}");
    let e = run(&Shrunk, 2000).expect_err("a shrunk outline passed");
    assert!(e.contains("not handed out"), "{e}");
    // Under the default seed a pixel within the margin (only the margin check rejects it);
    // under others, shrinking may settle on a pixel on the outline itself.
    let e = run(&NoMargin, 2000).expect_err("an outline without the margin passed");
    if firsthit_verify::seed() == firsthit_verify::SEED {
        assert!(e.contains("within the margin"), "{e}");
    } else {
        assert!(e.contains("not handed out"), "{e}");
    }
}

/// A pinned counterexample, rebuilt from its printed camera.
fn pinned(eye: [f64; 3], forward: [f64; 3], up: [f64; 3], fov: f64, size: (u32, u32)) -> Case {
    let eye = DVec3::from(eye);
    let camera = Camera::new(
        eye,
        eye + DVec3::from(forward),
        DVec3::from(up),
        fov,
        size.0,
        size.1,
    )
    .unwrap_or_else(|e| panic!("{e}"));
    Case {
        camera,
        eye,
        to_world: DMat3::IDENTITY,
        lo: Vec3::ZERO,
        hi: Vec3::splat(0.05),
    }
}

/// Found by the raster property (a bug in the code): with the eye on a corner of the box
/// and looking away from it, every pixel was handed out (a box holding the eye was taken to
/// cover the image); now the rays that enter the box from there are found.
#[test]
fn regression_raster_eye_on_a_box_corner_looking_away() {
    let case = pinned(
        [0.0, 0.0, 0.0],
        [0.6687, -0.32509, 0.6687],
        [-0.60140, 0.29237, 0.74353],
        5.0,
        (1, 1),
    );
    check_box(&Hull, &case).unwrap_or_else(|e| panic!("{e}"));
}

/// Found by the raster property (a bug in the code): with the eye on a face of the box, a
/// ray through the thin sliver between the eye and a nearby edge met the box only within the
/// near cut-off, and its pixel was lost; an eye on the box is now handled by the directions
/// that enter it, and an eye near it cuts closer.
#[test]
fn regression_raster_eye_on_a_box_face_next_to_an_edge() {
    let case = pinned(
        [0.0, 0.049528632, 0.016395644],
        [0.91296, -0.38505, 0.13507],
        [0.12446, -0.05249, -0.99084],
        151.97862,
        (7, 1),
    );
    check_box(&Hull, &case).unwrap_or_else(|e| panic!("{e}"));
}

/// Found by the raster property (a bug in the code): with the eye on an edge of the box, the
/// half-plane bound of a row was rounded outwards twice, handing out a pixel whose ray
/// leaves the box at once.
#[test]
fn regression_raster_eye_on_a_box_edge_rounding() {
    let case = pinned(
        [0.0, 0.032965849, 0.0],
        [0.68981, -0.21980, 0.68981],
        [-0.15542, -0.97555, -0.15542],
        161.05123,
        (1, 12),
    );
    check_box(&Hull, &case).unwrap_or_else(|e| panic!("{e}"));
}

/// Found by the raster property (a bug in the oracle): a box far smaller than a pixel,
/// rightly handed out, was missed by the oracle's quarter-pixel ray samples; the oracle now
/// measures the distance to the projected outline.
#[test]
fn regression_raster_oracle_box_far_smaller_than_a_pixel() {
    let case = pinned(
        [0.0, 0.0, 28.253216],
        [0.00088564, 0.0020653, -0.99999748],
        [-0.39411, -0.91906, -0.0022472],
        99.612918,
        (7, 15),
    );
    check_box(&Hull, &case).unwrap_or_else(|e| panic!("{e}"));
}

/// Found by the raster property once it held the raster to the margin (a bug in the oracle):
/// with the eye on the plane of a box face, that face is seen edge-on and four corners
/// project onto one line; the oracle's gift wrapping of the outline went round in circles
/// and gave a polygon reaching over pixels three pixels beyond the outline, which the
/// margin check then demanded. The outline test now takes the normals of every pair of
/// corners as separating axes and builds no hull.
#[test]
fn regression_raster_oracle_outline_with_a_face_seen_edge_on() {
    let eye = DVec3::new(10.21811294555664, 3.70872677312762, -1.4755107207270965);
    let camera = Camera::new(
        eye,
        eye + DVec3::new(
            -0.48329640077490293,
            0.2647670412513173,
            -0.8344597071549037,
        ),
        DVec3::new(-0.41419736560027787, 0.770586996375396, 0.4843926334565125),
        54.29952003534531,
        36,
        32,
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let case = Case {
        camera,
        eye,
        to_world: DMat3::IDENTITY,
        lo: Vec3::new(5.9774427, 3.6476533, -7.150689),
        hi: Vec3::new(10.218113, 11.775041, -2.4173923),
    };
    check_box(&Hull, &case).unwrap_or_else(|e| panic!("{e}"));
}
