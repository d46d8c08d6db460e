//! Projection and rasterisation (the paper's section 2.3): which pixels a box in index space
//! covers on the image, as scan lines.
//!
//! [`Projection`] maps index-space points to continuous pixel coordinates in which pixel
//! `(x, y)`'s centre ray passes through `(x, y)` exactly (the inverse of
//! [`Camera::plane_offsets`]). [`Raster::scan`] hands out, row by row, the pixels whose centre
//! lies inside the box's projected outline or within a small margin of it, so every pixel
//! whose centre ray meets the box is among them, with at most a margin (well under a pixel)
//! more.
//!
//! [`Hull`] is the implementation: the box's faces clipped to the part of space the
//! margin-widened image sees, beyond a cut just in front of the eye (so a box straddling the
//! eye plane is handled like any other, and the projected points stay of the image's size),
//! projected, their convex hull, and for each row the hull's extent over the row's margin
//! band. An eye on or inside the box gets the directions that enter it: half-planes of the
//! image (the whole image from inside).

use firsthit_core::Camera;
use firsthit_core::glam::{DMat3, DVec2, DVec3, Mat3, Vec3};

/// How far outside the projected outline (in pixels) a pixel centre may lie and still be
/// handed out, at least: covers the rounding of f32 pixel rays against this f64 projection
/// when a pixel spans far more angle than f32 resolves. [`Projection`] widens it for narrow
/// pixels (a tiny field of view), so that the rounding never exceeds it.
pub const MARGIN: f64 = 0.1;

/// The angle (radians, relative) by which an f32 pixel ray may stray from the exact one: a
/// few units in the last place of its components, times ten.
const F32_RAY_ANGLE: f64 = 3e-6;

/// Points this close to the eye plane (in mm along the view direction) are cut off, or closer
/// if the box is nearer the eye than that (no point a pixel ray sees is lost).
pub const NEAR: f64 = 1e-4;

/// A camera seen from a volume's index space.
#[derive(Debug, Clone, Copy)]
pub struct Projection {
    eye: DVec3,
    /// Index-space direction to world direction (the affine's linear part).
    to_world: DMat3,
    forward: DVec3,
    right: DVec3,
    up: DVec3,
    tan_x: f64,
    tan_y: f64,
    width: u32,
    height: u32,
    /// Index-space direction from world direction (the inverse linear part).
    to_index: DMat3,
    /// A lower bound of `|to_world v| / |v|`.
    min_stretch: f64,
    /// The cosine of the widest angle between a pixel ray (margin included) and the view
    /// direction.
    cos_widest: f64,
    /// The margin in pixels: [`MARGIN`], widened to cover f32 rays' stray angle where pixels
    /// are narrow.
    margin: f64,
}

impl Projection {
    /// The projection of `camera` for a volume whose index-space eye is `eye` and whose
    /// voxel-to-world linear part is `to_world`.
    pub fn new(camera: &Camera, eye: Vec3, to_world: Mat3) -> Self {
        let (a, b) = camera.plane_offsets(f64::from(camera.width()) - 0.5, -0.5);
        let m = to_world.as_dmat3();
        let to_index = m.inverse();
        let frobenius = (to_index.x_axis.length_squared()
            + to_index.y_axis.length_squared()
            + to_index.z_axis.length_squared())
        .sqrt();
        // Two pixels' worth past the image corner, for the margin.
        let (ca, cb) = camera.plane_offsets(-2.5, -2.5);
        let cos_widest = 1.0 / (1.0 + ca * ca + cb * cb).sqrt();
        // The narrowest pixel's angle (at the image corner), and how far f32 rays may stray:
        // rounding, plus a component below f32's range taken as zero (the walk's parallel
        // rule), relative to the smallest an index-space direction can be.
        let pixel_angle = 2.0 * b / f64::from(camera.height()) * cos_widest * cos_widest;
        let stretch_max =
            (m.x_axis.length_squared() + m.y_axis.length_squared() + m.z_axis.length_squared())
                .sqrt();
        let stray = F32_RAY_ANGLE + 3e-39 * stretch_max;
        let margin = MARGIN + stray / pixel_angle;
        Projection {
            to_index,
            min_stretch: 1.0 / frobenius,
            cos_widest,
            margin: if margin.is_finite() { margin } else { f64::MAX },
            eye: eye.as_dvec3(),
            to_world: m,
            forward: camera.forward(),
            right: camera.right(),
            up: camera.up(),
            tan_x: a,
            tan_y: b,
            width: camera.width(),
            height: camera.height(),
        }
    }

    /// How far outside the projected outline (pixels) a pixel centre may lie and be handed
    /// out: [`MARGIN`], or more where pixels are narrower than f32 rays resolve.
    pub fn margin(&self) -> f64 {
        self.margin
    }

    /// The eye in index space.
    pub fn eye(&self) -> DVec3 {
        self.eye
    }

    /// Image width and height in pixels.
    pub fn size(&self) -> (u32, u32) {
        (self.width, self.height)
    }

    /// Index-space point `p` in camera coordinates: (depth, right, up) in world mm from the
    /// eye.
    pub fn camera_coords(&self, p: DVec3) -> DVec3 {
        let q = self.to_world * (p - self.eye);
        DVec3::new(q.dot(self.forward), q.dot(self.right), q.dot(self.up))
    }

    /// The continuous pixel coordinates of a point given in camera coordinates
    /// ([`Projection::camera_coords`]), which must lie in front of the eye.
    pub fn to_pixel(&self, c: DVec3) -> DVec2 {
        let (w, h) = (f64::from(self.width), f64::from(self.height));
        DVec2::new(
            (c.y / c.x / self.tan_x + 1.0) * 0.5 * w - 0.5,
            (1.0 - c.z / c.x / self.tan_y) * 0.5 * h - 0.5,
        )
    }
}

impl Projection {
    /// Whether a pixel ray of image rows `rows` (first and last, inclusive; margin included)
    /// may meet the box `[lo, hi]`. False only where the box lies wholly behind the eye plane
    /// or wholly beyond one side of those rows' margin-widened view, with the eye not on the
    /// box: then [`Hull`] hands out none of the rows' pixels for it, and none of their rays
    /// meets it. For culling whole octree nodes before rasterising their macro-cells.
    pub fn may_see(&self, lo: DVec3, hi: DVec3, rows: (u32, u32)) -> bool {
        if self.eye_gap(lo, hi).is_none() {
            return true;
        }
        let c = corners(lo, hi).map(|p| self.camera_coords(p));
        let [a_lo, a_hi, b_lo, b_hi] = self.window_slopes(rows);
        let outside = |f: &dyn Fn(DVec3) -> f64| c.iter().all(|&q| f(q) < 0.0);
        !(outside(&|q| q.x)
            || outside(&|q| q.y - a_lo * q.x)
            || outside(&|q| a_hi * q.x - q.y)
            || outside(&|q| q.z - b_lo * q.x)
            || outside(&|q| b_hi * q.x - q.z))
    }

    /// How far (index units, per axis) the eye lies outside the box `[lo, hi]`; `None` if it
    /// is on the box or so near it that a cut in front of it would be lost in the rounding of
    /// the box's own coordinates.
    fn eye_gap(&self, lo: DVec3, hi: DVec3) -> Option<DVec3> {
        let e = self.eye;
        let touch = 1e-6 * (1.0 + e.abs().max_element());
        let gap = (lo - e).max(e - hi).max(DVec3::ZERO);
        (gap.max_element() > touch).then_some(gap)
    }

    /// The image-plane bounds (slopes a/z left and right, b/z bottom and top) of the part of
    /// the image rows `rows` (first, last) see, widened by twice the margin.
    fn window_slopes(&self, rows: (u32, u32)) -> [f64; 4] {
        let m = self.margin;
        let (w_f, h_f) = (f64::from(self.width), f64::from(self.height));
        let a_of = |x: f64| (2.0 * (x + 0.5) / w_f - 1.0) * self.tan_x;
        let b_of = |y: f64| (1.0 - 2.0 * (y + 0.5) / h_f) * self.tan_y;
        [
            a_of(-0.5 - 2.0 * m),
            a_of(w_f - 0.5 + 2.0 * m),
            b_of(f64::from(rows.1) + 0.5 + 2.0 * m),
            b_of(f64::from(rows.0) - 0.5 - 2.0 * m),
        ]
    }

    /// The pixels whose ray enters the box `[lo, hi]` straight from the eye `e`, which lies
    /// in the closed box or a hair beyond it: every pixel if `e` is inside; otherwise those
    /// whose index-space direction points into the box across each face `e` lies on or beyond.
    /// Each such condition is a half-plane of the image; each is widened by the margin.
    fn scan_tangent_cone(
        &self,
        e: DVec3,
        lo: DVec3,
        hi: DVec3,
        row: &mut dyn FnMut(u32, u32, u32),
    ) {
        let (w, h) = (f64::from(self.width), f64::from(self.height));
        // d_index[k](x, y) = c0 + cx x + cy y for the ray through pixel position (x, y).
        let (ax1, ax0) = (2.0 * self.tan_x / w, (1.0 / w - 1.0) * self.tan_x);
        let (by1, by0) = (-2.0 * self.tan_y / h, (1.0 - 1.0 / h) * self.tan_y);
        let mut planes: Vec<(f64, f64, f64)> = Vec::with_capacity(3);
        for k in 0..3 {
            let sign = if e[k] <= lo[k] {
                1.0
            } else if e[k] >= hi[k] {
                -1.0
            } else {
                continue;
            };
            if lo[k] == hi[k] {
                return; // a flat box: no ray enters it for a stretch
            }
            let g = self.to_index.row(k);
            let (f, r, u) = (g.dot(self.forward), g.dot(self.right), g.dot(self.up));
            let (c0, cx, cy) = (f + ax0 * r + by0 * u, ax1 * r, by1 * u);
            planes.push((sign * c0, sign * cx, sign * cy));
        }
        for y in 0..self.height {
            let (mut x0, mut x1) = (0.0f64, w - 1.0);
            for &(c0, cx, cy) in &planes {
                // c0 + cx x + cy y > -slack, the margin's worth of slack.
                let slack = self.margin * (cx.abs() + cy.abs());
                let b = c0 + cy * f64::from(y) + slack;
                if cx > 0.0 {
                    x0 = x0.max(((-b) / cx).ceil());
                } else if cx < 0.0 {
                    x1 = x1.min(((-b) / cx).floor());
                } else if b <= 0.0 {
                    x1 = -1.0;
                }
            }
            if x0 <= x1 {
                row(y, x0 as u32, x1 as u32);
            }
        }
    }
}

/// The rasterisation stage's seam.
pub trait Raster {
    /// Calls `row(y, x0, x1)` (inclusive) for each image row, top to bottom, with the pixels
    /// of that row whose centre ray may meet the index-space box `[lo, hi]`: every pixel
    /// whose centre ray does is among them, and, since the renderer casts its rays in f32,
    /// which strays from the exact ray by up to [`Projection::margin`] pixels, every pixel
    /// whose centre lies within that margin of the box's outline. Early termination relies
    /// on it: the pixel before a scan line's first is taken to miss the box. The image is
    /// right with any such superset (a local ray through a pixel that does not see the box
    /// finds nothing); firsthit's contract also bounds the work, to pixels within a pixel of
    /// the box's outline (`firsthit_verify::raster::coverage` checks both).
    fn scan(&self, projection: &Projection, lo: Vec3, hi: Vec3, row: &mut dyn FnMut(u32, u32, u32));
}

/// Convex-hull rasterisation of the box's part in front of the eye.
#[derive(Debug, Clone, Copy, Default)]
pub struct Hull;

/// The box's corners, index `i` at `(i & 1, i >> 1 & 1, i >> 2 & 1)`.
fn corners(lo: DVec3, hi: DVec3) -> [DVec3; 8] {
    std::array::from_fn(|i| {
        DVec3::new(
            if i & 1 == 1 { hi.x } else { lo.x },
            if i & 2 == 2 { hi.y } else { lo.y },
            if i & 4 == 4 { hi.z } else { lo.z },
        )
    })
}

/// The box's 6 faces as corner loops.
const FACES: [[usize; 4]; 6] = [
    [0, 2, 6, 4],
    [1, 3, 7, 5],
    [0, 1, 5, 4],
    [2, 3, 7, 6],
    [0, 1, 3, 2],
    [4, 5, 7, 6],
];

/// The convex hull of `points`, counter-clockwise (Andrew's monotone chain); collinear
/// points dropped.
fn hull(points: &mut Vec<DVec2>) -> Vec<DVec2> {
    points.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
    points.dedup();
    if points.len() < 3 {
        return points.clone();
    }
    let cross = |o: DVec2, a: DVec2, b: DVec2| (a - o).perp_dot(b - o);
    let mut out: Vec<DVec2> = Vec::with_capacity(2 * points.len());
    for pass in 0..2 {
        let start = out.len();
        let iter: Box<dyn Iterator<Item = &DVec2>> = if pass == 0 {
            Box::new(points.iter())
        } else {
            Box::new(points.iter().rev())
        };
        for &p in iter {
            while out.len() >= start + 2 && cross(out[out.len() - 2], out[out.len() - 1], p) <= 0.0
            {
                out.pop();
            }
            out.push(p);
        }
        out.pop();
    }
    out
}

/// The projected points whose hull is the outline of the box with corners `c` (camera
/// coordinates) clipped to `planes` (each >= 0 on the kept side): each face clipped, its
/// vertices projected. A box wholly on the kept side of every plane (and `shortcut`) keeps
/// every face as it is, so its 8 corners, projected, are the same points (without the
/// repeats a corner gets from its three faces).
fn outline_points(
    projection: &Projection,
    c: &[DVec3; 8],
    planes: &[&dyn Fn(DVec3) -> f64; 5],
    shortcut: bool,
) -> Vec<DVec2> {
    if shortcut
        && c.iter()
            .all(|&q| planes.iter().all(|plane| plane(q) >= 0.0))
    {
        return c.iter().map(|&q| projection.to_pixel(q)).collect();
    }
    let mut pts: Vec<DVec2> = Vec::with_capacity(48);
    for face in FACES {
        let mut poly: Vec<DVec3> = face.iter().map(|&i| c[i]).collect();
        for plane in planes {
            let mut out = Vec::with_capacity(poly.len() + 2);
            for (i, &p) in poly.iter().enumerate() {
                let q = poly[(i + 1) % poly.len()];
                let (fp, fq) = (plane(p), plane(q));
                if fp >= 0.0 {
                    out.push(p);
                }
                if (fp >= 0.0) != (fq >= 0.0) {
                    out.push(p + (q - p) * (fp / (fp - fq)));
                }
            }
            poly = out;
            if poly.is_empty() {
                break;
            }
        }
        pts.extend(poly.into_iter().map(|q| projection.to_pixel(q)));
    }
    pts
}

impl Raster for Hull {
    fn scan(
        &self,
        projection: &Projection,
        lo: Vec3,
        hi: Vec3,
        row: &mut dyn FnMut(u32, u32, u32),
    ) {
        self.scan_with(projection, lo, hi, row, true);
    }
}

impl Hull {
    /// [`Raster::scan`], with or without the shortcut for boxes that need no clipping.
    fn scan_with(
        &self,
        projection: &Projection,
        lo: Vec3,
        hi: Vec3,
        row: &mut dyn FnMut(u32, u32, u32),
        shortcut: bool,
    ) {
        let (w, h) = projection.size();
        let (lo, hi) = (lo.as_dvec3(), hi.as_dvec3());
        let e = projection.eye;
        // An eye on the box, or so near it that a cut in front of it would be lost in the
        // rounding of the box's own coordinates: the directions that move towards the box
        // along every axis the eye lies beyond (a superset of those that meet it).
        let Some(gap) = projection.eye_gap(lo, hi) else {
            return projection.scan_tangent_cone(e, lo, hi, row);
        };
        // The eye is outside, `gap` (index units) away: every point of the box a pixel ray can
        // see lies at least `gap * sigma * cos(widest angle)` mm in front of the eye plane
        // (sigma bounds how much the affine shrinks a length), so cutting at half of that
        // loses nothing.
        let near = NEAR.min(0.5 * gap.length() * projection.min_stretch * projection.cos_widest);
        // The box's faces clipped to the part of space the (margin-widened) image sees,
        // beyond the near cut: the projected points stay within a margin of the image, so
        // the hull below is computed on numbers of the image's size, however near the eye.
        let c = corners(lo, hi).map(|p| projection.camera_coords(p));
        let m = projection.margin;
        // Image-plane bounds of the widened window, as slopes a/z and b/z.
        let [a_lo, a_hi, b_lo, b_hi] = projection.window_slopes((0, h - 1));
        // Each plane as a function that is >= 0 on the kept side, of (z, a, b).
        let planes: [&dyn Fn(DVec3) -> f64; 5] = [
            &|q| q.x - near,
            &|q| q.y - a_lo * q.x,
            &|q| a_hi * q.x - q.y,
            &|q| q.z - b_lo * q.x,
            &|q| b_hi * q.x - q.z,
        ];
        let mut pts = outline_points(projection, &c, &planes, shortcut);
        if pts.is_empty() {
            return; // nothing of the box where the image looks
        }
        if pts.iter().any(|p| !p.is_finite()) {
            for y in 0..h {
                row(y, 0, w - 1);
            }
            return;
        }
        let poly = hull(&mut pts);
        let (ymin, ymax) = poly
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
                (a.min(p.y), b.max(p.y))
            });
        let y0 = (ymin - m).ceil().max(0.0);
        let y1 = (ymax + m).floor().min(f64::from(h) - 1.0);
        if y0 > y1 {
            return;
        }
        for y in y0 as u32..=y1 as u32 {
            // The hull's x-extent over the band [y - m, y + m].
            let (b0, b1) = (f64::from(y) - m, f64::from(y) + m);
            let (mut xmin, mut xmax) = (f64::INFINITY, f64::NEG_INFINITY);
            let mut take = |x: f64| {
                xmin = xmin.min(x);
                xmax = xmax.max(x);
            };
            for (i, &p) in poly.iter().enumerate() {
                if p.y >= b0 && p.y <= b1 {
                    take(p.x);
                }
                let q = poly[(i + 1) % poly.len()];
                for yb in [b0, b1] {
                    if (p.y - yb) * (q.y - yb) < 0.0 {
                        take(p.x + (q.x - p.x) * (yb - p.y) / (q.y - p.y));
                    }
                }
            }
            if xmin > xmax {
                continue;
            }
            let x0 = (xmin - m).ceil().max(0.0);
            let x1 = (xmax + m).floor().min(f64::from(w) - 1.0);
            if x0 <= x1 {
                row(y, x0 as u32, x1 as u32);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The shortcut for boxes wholly in view gives the very rows clipping gives.
    #[test]
    fn unclipped_boxes_get_the_rows_clipping_gives() {
        let camera = Camera::new(
            DVec3::new(20.0, -60.0, 15.0),
            DVec3::new(22.0, 20.0, 18.0),
            DVec3::Z,
            50.0,
            64,
            48,
        )
        .expect("a valid camera");
        let to_world = Mat3::from_diagonal(Vec3::new(0.7, 0.7, 1.3));
        let eye = (to_world.inverse() * camera.eye().as_vec3()).to_array();
        let projection = Projection::new(&camera, Vec3::from(eye), to_world);
        let mut seed = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f32 / (1u64 << 53) as f32
        };
        let (mut whole, mut clipped) = (0, 0);
        for _ in 0..4000 {
            let lo = Vec3::new(
                next() * 100.0 - 30.0,
                next() * 90.0 - 40.0,
                next() * 70.0 - 25.0,
            )
            .floor();
            let size = Vec3::new(1.0 + next() * 8.0, 1.0 + next() * 8.0, 1.0 + next() * 8.0);
            let hi = lo + size.floor();
            let mut fast = Vec::new();
            let mut slow = Vec::new();
            Hull.scan_with(
                &projection,
                lo,
                hi,
                &mut |y, a, b| fast.push((y, a, b)),
                true,
            );
            Hull.scan_with(
                &projection,
                lo,
                hi,
                &mut |y, a, b| slow.push((y, a, b)),
                false,
            );
            assert_eq!(fast, slow, "box {lo} {hi}");
            let (w, h) = (64.0, 48.0);
            let seen = |p: Vec3| {
                let c = projection.camera_coords(p.as_dvec3());
                let q = projection.to_pixel(c);
                c.x > 0.0 && q.x > 0.0 && q.y > 0.0 && q.x < w - 1.0 && q.y < h - 1.0
            };
            if seen(lo) && seen(hi) && !fast.is_empty() {
                whole += 1;
            } else {
                clipped += 1;
            }
        }
        // Both kinds were exercised.
        assert!(
            whole > 200 && clipped > 200,
            "{whole} in view, {clipped} at the edges"
        );
    }
}
