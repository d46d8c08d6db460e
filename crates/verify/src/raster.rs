//! The rasteriser ([`Raster`]) against brute force: every pixel whose centre ray meets the
//! box is handed out, and every pixel handed out lies within one pixel of one whose ray does
//! (sub-pixel rays within a pixel of its centre are tried, and the distance to the outline
//! of a box wholly in front of the eye is measured).

use crate::oracle::slab;
use crate::{Failure, Report, run};
use firsthit_core::{Camera, Ray, glam::DMat3, glam::DVec3, glam::Vec3};
use firsthit_raster::{Projection, Raster};
use proptest::prelude::*;
use proptest::test_runner::TestCaseError;

/// The raster hands out, for every [`case`], every pixel whose ray meets the box or whose
/// centre lies within the projection's margin of the box's outline (the renderer's f32 rays
/// stray by that much), and no pixel farther than a pixel from it, rows in order. A conservative raster that hands out whole
/// bounding rectangles fails: it is not wrong, but its extra local rays are work the
/// contract rules out. `exercised`: the cases in which some pixel was handed out.
pub fn coverage<R: Raster>(raster: &R, cases: u32) -> Result<Report, Failure> {
    run("raster::coverage", cases, &case(), |case| {
        check_box(raster, &case)?;
        let projection = case.projection();
        let mut any = false;
        raster.scan(&projection, case.lo, case.hi, &mut |_, _, _| any = true);
        Ok(any)
    })
}

/// A camera in the world, a grid's linear voxel-to-world part and a box in the grid's index
/// space.
#[derive(Debug, Clone)]
pub struct Case {
    /// The camera, in the world.
    pub camera: Camera,
    /// The eye in index space (`to_world` times it is the camera's eye, to rounding).
    pub eye: DVec3,
    /// Index-space direction to world direction.
    pub to_world: DMat3,
    /// The box's lower corner, in index space.
    pub lo: Vec3,
    /// The box's upper corner, in index space.
    pub hi: Vec3,
}

impl Case {
    /// The projection the renderer would make of the case.
    pub fn projection(&self) -> Projection {
        Projection::new(&self.camera, self.eye.as_vec3(), self.to_world.as_mat3())
    }

    /// The ray (in index space) through continuous pixel position `(x, y)`.
    fn ray(&self, x: f64, y: f64) -> Ray {
        let c = &self.camera;
        let (a, b) = c.plane_offsets(x, y);
        let d = (c.forward() + c.right() * a + c.up() * b).normalize();
        Ray::from_origin(self.eye.as_vec3(), (self.to_world.inverse() * d).as_vec3())
    }
}

/// A grid's voxel-to-world linear part: half the cases the identity, the others rotated,
/// scaled 0.3 to 3 per axis and sheared.
fn grid() -> impl Strategy<Value = DMat3> {
    let placed = (
        prop::array::uniform3(0.3f64..3.0),
        prop::array::uniform3(-1.0f64..1.0),
        0.0f64..3.2,
        -0.5f64..0.5,
    )
        .prop_map(|(scale, axis, angle, shear)| {
            let r = DMat3::from_axis_angle(DVec3::from(axis).normalize_or(DVec3::Z), angle);
            let mut m = r * DMat3::from_diagonal(DVec3::from(scale));
            m.z_axis += m.x_axis * shear;
            m
        });
    prop_oneof![Just(DMat3::IDENTITY), placed]
}

/// Boxes 0.05 to 12 units a side, eyes far, near, inside the box or on the plane of one of
/// its faces, looking anywhere near the box, fields of view 5 to 170 degrees, images of 1 to
/// 40 pixels a side; on grids the identity or rotated, scaled and sheared (`grid`).
pub fn case() -> impl Strategy<Value = Case> {
    let corner = prop::array::uniform3(-10.0f32..10.0).prop_map(Vec3::from);
    let size = prop::array::uniform3(0.05f32..12.0).prop_map(Vec3::from);
    (corner, size, grid()).prop_flat_map(|(lo, size, to_world)| {
        let hi = lo + size;
        let mid = (lo + hi) * 0.5;
        // Eyes far, near, inside the box, or on the plane of one of its faces.
        let eye = prop_oneof![
            prop::array::uniform3(-40.0f64..40.0).prop_map(DVec3::from),
            prop::array::uniform3(0.0f64..1.0)
                .prop_map(move |u| lo.as_dvec3() + (hi - lo).as_dvec3() * DVec3::from(u)),
            (
                prop::array::uniform3(-0.2f64..1.2),
                0usize..3,
                any::<bool>()
            )
                .prop_map(move |(u, a, top)| {
                    let mut p = lo.as_dvec3() + (hi - lo).as_dvec3() * DVec3::from(u);
                    p[a] = if top {
                        f64::from(hi[a])
                    } else {
                        f64::from(lo[a])
                    };
                    p
                }),
        ];
        (
            eye,
            prop::array::uniform3(-1.0f64..1.0),
            prop::array::uniform3(-1.0f64..1.0),
            5.0f64..=170.0,
            (1u32..=40, 1u32..=40),
        )
            .prop_filter_map("a camera", move |(eye, look, up, fov, (w, h))| {
                let target = mid.as_dvec3() + DVec3::from(look) * f64::from(size.max_element());
                Camera::new(
                    to_world * eye,
                    to_world * target,
                    DVec3::from(up),
                    fov,
                    w,
                    h,
                )
                .ok()
                .map(|camera| Case {
                    camera,
                    eye,
                    to_world,
                    lo,
                    hi,
                })
            })
    })
}

/// Whether the ray through continuous pixel position `(x, y)` (centre of pixel `(x, y)` at
/// integers) meets the box for a positive stretch in front of the eye.
fn meets(case: &Case, x: f64, y: f64) -> bool {
    slab(&case.ray(x, y), case.lo, case.hi)
        .is_some_and(|(t0, t1)| t1 - t0 > 1e-6 * (1.0 + t1.abs()))
}

/// The box's outline on the image when it lies wholly in front of the eye: its corners'
/// continuous pixel positions, whose convex hull it is.
fn outline(case: &Case) -> Option<Vec<[f64; 2]>> {
    let (c, lo, hi) = (&case.camera, case.lo, case.hi);
    let tan_y = c.fov_y_degrees().to_radians() * 0.5;
    let tan_y = tan_y.tan();
    let tan_x = tan_y * f64::from(c.width()) / f64::from(c.height());
    let mut pts = Vec::new();
    for i in 0..8 {
        let p = case.to_world
            * (DVec3::new(
                f64::from(if i & 1 == 1 { hi.x } else { lo.x }),
                f64::from(if i & 2 == 2 { hi.y } else { lo.y }),
                f64::from(if i & 4 == 4 { hi.z } else { lo.z }),
            ) - case.eye);
        let z = p.dot(c.forward());
        if z <= 1e-9 {
            return None;
        }
        let (a, b) = (p.dot(c.right()) / z, p.dot(c.up()) / z);
        pts.push([
            (a / tan_x + 1.0) * 0.5 * f64::from(c.width()) - 0.5,
            (1.0 - b / tan_y) * 0.5 * f64::from(c.height()) - 0.5,
        ]);
    }
    Some(pts)
}

/// Whether the square of half-side `r` around `(x, y)` meets the convex hull of `points`
/// (separating axes: the square's two and the normals of every pair of points, among which
/// are the hull's edges; no hull is built, so collinear corners, as a face seen edge-on
/// gives, cannot throw it).
fn square_meets(points: &[[f64; 2]], x: f64, y: f64, r: f64) -> bool {
    let square = [
        [x - r, y - r],
        [x + r, y - r],
        [x + r, y + r],
        [x - r, y + r],
    ];
    let mut axes = vec![[1.0, 0.0], [0.0, 1.0]];
    for (i, a) in points.iter().enumerate() {
        for b in &points[i + 1..] {
            axes.push([b[1] - a[1], a[0] - b[0]]);
        }
    }
    axes.iter().all(|n| {
        let proj = |pts: &[[f64; 2]]| {
            pts.iter()
                .map(|p| p[0] * n[0] + p[1] * n[1])
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), v| {
                    (l.min(v), h.max(v))
                })
        };
        let (a, b) = (proj(points), proj(&square));
        a.0 <= b.1 && b.0 <= a.1
    })
}

/// Checks one case: rows in order and on the image, every pixel whose centre ray meets the box
/// handed out, every pixel handed out within one pixel of the box's outline.
pub fn check_box<R: Raster>(raster: &R, case: &Case) -> Result<(), TestCaseError> {
    let c = &case.camera;
    let (w, h) = (c.width(), c.height());
    let projection = case.projection();
    let mut given = vec![false; (w * h) as usize];
    let mut last_row = None;
    raster.scan(&projection, case.lo, case.hi, &mut |y, x0, x1| {
        assert!(
            last_row < Some(y) || last_row.is_none(),
            "rows out of order"
        );
        last_row = Some(y);
        assert!(
            x0 <= x1 && x1 < w && y < h,
            "row {y}: {x0}..={x1} off a {w}x{h} image"
        );
        for x in x0..=x1 {
            given[(y * w + x) as usize] = true;
        }
    });
    // The renderer's f32 rays stray from these f64 ones by up to the projection's margin:
    // a pixel whose centre lies within it of the outline must be handed out too (a hair
    // inside it, so that the test does not hang on the last bit of the raster's rounding).
    let r = projection.margin() * (1.0 - 1e-6);
    let poly = outline(case);
    for y in 0..h {
        for x in 0..w {
            let g = given[(y * w + x) as usize];
            let (fx, fy) = (f64::from(x), f64::from(y));
            if meets(case, fx, fy) {
                prop_assert!(g, "pixel ({}, {}) sees the box but is not handed out", x, y);
            } else if poly.as_ref().is_some_and(|p| square_meets(p, fx, fy, r))
                || [
                    (-r, -r),
                    (-r, r),
                    (r, -r),
                    (r, r),
                    (-r, 0.0),
                    (r, 0.0),
                    (0.0, -r),
                    (0.0, r),
                ]
                .iter()
                .any(|&(dx, dy)| meets(case, fx + dx, fy + dy))
            {
                prop_assert!(
                    g,
                    "pixel ({}, {}) lies within the margin ({} pixel) of the box's outline but \
                     is not handed out",
                    x,
                    y,
                    projection.margin()
                );
            } else if g {
                // Within a pixel of the box's outline: the pixel's surrounding square meets
                // it (when the box lies wholly in front), or some ray within a pixel does.
                let near = poly.as_ref().is_some_and(|p| square_meets(p, fx, fy, 1.0))
                    || (-4..=4).any(|i| {
                        (-4..=4)
                            .any(|j| meets(case, fx + f64::from(i) / 4.0, fy + f64::from(j) / 4.0))
                    });
                prop_assert!(
                    near,
                    "pixel ({}, {}) is handed out, but no ray within a pixel of it meets the box",
                    x,
                    y
                );
            }
        }
    }
    Ok(())
}
