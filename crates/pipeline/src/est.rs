//! Early scan-line termination (paper, section 2.5.2): which cells of a box could make a scan
//! line wrong to cut short, in which of the four directions to scan, and the pixels of the
//! critical region. The argument for the sound rule is in `docs/early-termination.md`.

use crate::reference::Clearance;
use firsthit_core::{
    Class, IsoSet, Sample, Volume,
    glam::{DVec3, Vec3},
};
use firsthit_octree::{CellRange, Range};
use firsthit_raster::Projection;
use std::{fmt, str::FromStr};

/// How the cell-based renderer cuts scan lines short.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Est {
    /// Every covered open pixel gets a local ray.
    Off,
    /// Sound early termination: a clear miss outside the critical region (cells where a
    /// surface could begin further along the line, from exact bounds of the gradient and the
    /// box faces it crosses) drops the pixels up to the next critical pixel; the image equals
    /// the unoptimised one.
    #[default]
    Sound,
    /// The paper's heuristic: critical cells from one representative normal per boundary
    /// cell and from dangerous faces, the rest of a line dropped at its first miss after a
    /// hit. Can leave holes (and wrong pixels no hole recovery finds); kept to measure it.
    Paper,
}

impl fmt::Display for Est {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Est::Off => "off",
            Est::Sound => "sound",
            Est::Paper => "paper",
        })
    }
}

impl FromStr for Est {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "off" => Ok(Est::Off),
            "sound" => Ok(Est::Sound),
            "paper" => Ok(Est::Paper),
            _ => Err(format!(
                "{s}: unknown early termination (known: sound, paper, off)"
            )),
        }
    }
}

/// A scan direction on the image: rows left to right or right to left, columns top down or
/// bottom up.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Dir {
    Right,
    Left,
    Down,
    Up,
}

impl Dir {
    pub(crate) const ALL: [Dir; 4] = [Dir::Right, Dir::Left, Dir::Down, Dir::Up];

    /// Whether the scan lines are rows.
    pub(crate) fn rows(self) -> bool {
        matches!(self, Dir::Right | Dir::Left)
    }

    /// Whether the pixel coordinate grows along the scan.
    pub(crate) fn ascending(self) -> bool {
        matches!(self, Dir::Right | Dir::Down)
    }

    fn bit(self) -> u8 {
        1 << self as u8
    }

    /// The index-space direction along which a point moves, at constant depth, the way the
    /// scan moves on the image (pixel y grows downwards, against the camera's up).
    fn vector(self, right: Vec3, up: Vec3) -> Vec3 {
        match self {
            Dir::Right => right,
            Dir::Left => -right,
            Dir::Down => -up,
            Dir::Up => up,
        }
    }

    /// The scan coordinate of a pixel position: growing along the scan.
    fn along(self, p: [f64; 2]) -> f64 {
        match self {
            Dir::Right => p[0],
            Dir::Left => -p[0],
            Dir::Down => p[1],
            Dir::Up => -p[1],
        }
    }
}

/// The critical cells of one box, per direction, and the clearance its trigger rays must keep.
#[derive(Debug, Default)]
pub(crate) struct Analysis {
    /// Cells critical in some direction, with a bit per [`Dir`].
    cells: Vec<([u32; 3], u8)>,
    counts: [u32; 4],
    pub(crate) clearance: Option<Clearance>,
}

impl Analysis {
    /// The direction with the fewest critical cells.
    pub(crate) fn best(&self) -> Dir {
        let mut best = Dir::Right;
        for d in Dir::ALL {
            if self.counts[d as usize] < self.counts[best as usize] {
                best = d;
            }
        }
        best
    }
}

/// The cell corner values' gradient at corner `(i, j, k)` of the cell (the one-sided
/// differences of the three edges meeting there: the gradient of the trilinear interpolant at
/// that corner).
#[inline(always)]
fn corner_gradient(c: &[f32; 8], i: usize, j: usize, k: usize) -> Vec3 {
    Vec3::new(
        c[1 + 2 * j + 4 * k] - c[2 * j + 4 * k],
        c[i + 2 + 4 * k] - c[i + 4 * k],
        c[i + 2 * j + 4] - c[i + 2 * j],
    )
}

/// Analyses box `b` (of a macro-cell whose voxels span `range`) for rays starting in `class`.
/// `None` where early termination must not be used on this box: a NaN in it, a corner not in
/// front of the eye, or a mode that needs no analysis.
#[allow(clippy::too_many_arguments)]
pub(crate) fn analyse<T: Sample>(
    mode: Est,
    volume: &Volume<T>,
    iso: &IsoSet,
    class: Class,
    b: CellRange,
    range: Range,
    view_right: Vec3,
    view_up: Vec3,
    projection: &Projection,
) -> Option<Analysis> {
    if mode == Est::Off || !range.min.is_finite() || !range.max.is_finite() {
        return None;
    }
    // The box must lie wholly in front of the eye for its cells' projections to bound the
    // rays through them.
    let mut vertices = [[0f64; 2]; 8];
    for (v, out) in vertices.iter_mut().enumerate() {
        let p = DVec3::new(
            f64::from(if v & 1 == 0 { b.lo[0] } else { b.hi[0] }),
            f64::from(if v & 2 == 0 { b.lo[1] } else { b.hi[1] }),
            f64::from(if v & 4 == 0 { b.lo[2] } else { b.hi[2] }),
        );
        let c = projection.camera_coords(p);
        if !(c.x > 1e-6 * (1.0 + c.y.abs() + c.z.abs())) {
            return None;
        }
        let px = projection.to_pixel(c);
        *out = [px.x, px.y];
    }
    let t = iso.values();
    let upper = t.get(class as usize).copied();
    let lower = (class > 0).then(|| t[class as usize - 1]);
    let scale = 1.0
        + f64::from(range.min.abs().max(range.max.abs()))
        + t.iter().fold(0f64, |m, &v| m.max(f64::from(v.abs())));
    // The solid is drawn out by `margin`: values within it of a threshold count as beyond.
    let margin = 1e-4 * scale;
    let u = upper.map(|u| f64::from(u) - margin);
    let l = lower.map(|l| f64::from(l) + margin);
    let clearance = Clearance {
        below: l.unwrap_or(f64::NEG_INFINITY),
        above: u.unwrap_or(f64::INFINITY),
    };
    let vectors = Dir::ALL.map(|d| d.vector(view_right, view_up));
    // Per direction and axis: whether the box's low / high face is one the scan can come in
    // through from beyond the box (moving against the scan leaves the box there).
    let faces: [[(bool, bool); 3]; 4] = vectors.map(|v| {
        let eps = 1e-6 * v.abs().max_element();
        std::array::from_fn(|a| (v[a] >= -eps, v[a] <= eps))
    });
    // The paper's dangerous faces: at the box's vertex projected first along the scan, the
    // faces whose far side is processed later (seen from inside: the eye beyond their plane).
    let dangerous: [[(bool, bool); 3]; 4] = Dir::ALL.map(|d| {
        let first = (0..8)
            .min_by(|&x, &y| d.along(vertices[x]).total_cmp(&d.along(vertices[y])))
            .unwrap_or(0);
        let eye = projection_eye(projection);
        std::array::from_fn(|a| {
            if first >> a & 1 == 0 {
                (eye[a] > f64::from(b.lo[a]), false)
            } else {
                (false, eye[a] < f64::from(b.hi[a]))
            }
        })
    });
    let mut out = Analysis {
        clearance: Some(clearance),
        ..Analysis::default()
    };
    for k in b.lo[2]..b.hi[2] {
        for j in b.lo[1]..b.hi[1] {
            for i in b.lo[0]..b.hi[0] {
                let c = volume.cell_corners([i, j, k]);
                let (lo, hi) = c.iter().fold((f32::INFINITY, f32::NEG_INFINITY), |(a, z), &v| {
                    (a.min(v), z.max(v))
                });
                let (lo, hi) = (f64::from(lo), f64::from(hi));
                let on = |a: usize| {
                    let cell = [i, j, k][a];
                    (cell == b.lo[a], cell + 1 == b.hi[a])
                };
                let mask = match mode {
                    Est::Sound => sound_mask(&c, lo, hi, u, l, upper, lower, &vectors, &faces, on),
                    Est::Paper => paper_mask(&c, lo, hi, upper, lower, &vectors, &dangerous, on),
                    Est::Off => 0,
                };
                if mask != 0 {
                    out.cells.push(([i, j, k], mask));
                    for d in Dir::ALL {
                        out.counts[d as usize] += u32::from(mask & d.bit() != 0);
                    }
                }
            }
        }
    }
    Some(out)
}

fn projection_eye(p: &Projection) -> DVec3 {
    p.eye()
}

/// The sound rule. A cell is critical for a direction if the shifted solid (values at or
/// beyond `u` / `l`) could begin inside it as the scan moves on: it holds the shifted
/// threshold and the gradient into the solid has a non-negative component along the scan
/// somewhere in it (the component is multilinear in the cell, so its extremes are at the
/// corners); or it lies on a face the scan enters the box through and reaches the solid there.
#[allow(clippy::too_many_arguments)]
#[inline]
fn sound_mask(
    c: &[f32; 8],
    lo: f64,
    hi: f64,
    u: Option<f64>,
    l: Option<f64>,
    upper: Option<f32>,
    lower: Option<f32>,
    vectors: &[Vec3; 4],
    faces: &[[(bool, bool); 3]; 4],
    on: impl Fn(usize) -> (bool, bool),
) -> u8 {
    let touch_u = u.is_some_and(|u| hi >= u && lo <= f64::from(upper.unwrap_or(f32::MAX)));
    let touch_l = l.is_some_and(|l| lo <= l && hi >= f64::from(lower.unwrap_or(f32::MIN)));
    let on_face = (0..3).map(&on).any(|(a, z)| a || z);
    if !(touch_u || touch_l || on_face) {
        return 0;
    }
    let mut mask = 0u8;
    if touch_u || touch_l {
        let span = (hi - lo) as f32;
        for (d, v) in Dir::ALL.iter().zip(vectors) {
            let (mut gmin, mut gmax) = (f32::INFINITY, f32::NEG_INFINITY);
            for corner in 0..8 {
                let g = corner_gradient(c, corner & 1, corner >> 1 & 1, corner >> 2);
                let s = g.dot(*v);
                gmin = gmin.min(s);
                gmax = gmax.max(s);
            }
            let tol = 1e-4 * span * (v.x.abs() + v.y.abs() + v.z.abs());
            if (touch_u && gmax >= -tol) || (touch_l && gmin <= tol) {
                mask |= d.bit();
            }
        }
    }
    if on_face {
        for (d, f) in Dir::ALL.iter().zip(faces) {
            if mask & d.bit() != 0 {
                continue;
            }
            for (a, &(low_in, high_in)) in f.iter().enumerate() {
                let (at_lo, at_hi) = on(a);
                for (face_on, bitval) in [(at_lo && low_in, 0), (at_hi && high_in, 1)] {
                    if !face_on {
                        continue;
                    }
                    let (flo, fhi) = (0..8)
                        .filter(|corner| corner >> a & 1 == bitval)
                        .fold((f64::INFINITY, f64::NEG_INFINITY), |(x, y), corner| {
                            let v = f64::from(c[corner]);
                            (x.min(v), y.max(v))
                        });
                    if u.is_some_and(|u| fhi >= u) || l.is_some_and(|l| flo <= l) {
                        mask |= d.bit();
                    }
                }
            }
        }
    }
    mask
}

/// The paper's rule: a boundary cell is critical if its representative normal (the gradient
/// at its centre, pointing out of the solid) faces against the scan, or if it lies on a
/// dangerous face and the normal faces against the scan vector projected onto that face.
#[allow(clippy::too_many_arguments)]
#[inline]
fn paper_mask(
    c: &[f32; 8],
    lo: f64,
    hi: f64,
    upper: Option<f32>,
    lower: Option<f32>,
    vectors: &[Vec3; 4],
    dangerous: &[[(bool, bool); 3]; 4],
    on: impl Fn(usize) -> (bool, bool),
) -> u8 {
    let up = upper.is_some_and(|u| lo < f64::from(u) && hi >= f64::from(u));
    let down = lower.is_some_and(|l| lo < f64::from(l) && hi >= f64::from(l));
    if !(up || down) {
        return 0;
    }
    let mut g = Vec3::ZERO;
    for corner in 0..8 {
        g += corner_gradient(c, corner & 1, corner >> 1 & 1, corner >> 2);
    }
    let g = g / 8.0;
    let mut mask = 0u8;
    for sign in [up.then_some(1.0f32), down.then_some(-1.0)].into_iter().flatten() {
        let inward = g * sign;
        for (d, (v, dang)) in Dir::ALL.iter().zip(vectors.iter().zip(dangerous)) {
            if inward.dot(*v) > 0.0 {
                mask |= d.bit();
            }
            for (a, &(dl, dh)) in dang.iter().enumerate() {
                let (at_lo, at_hi) = on(a);
                if (dl && at_lo) || (dh && at_hi) {
                    let mut r = *v;
                    r[a] = 0.0;
                    if inward.dot(r) > 0.0 {
                        mask |= d.bit();
                    }
                }
            }
        }
    }
    mask
}

/// Marks, in `marks` (a row-major image of stamps), with `stamp` the pixels of the critical
/// region of `analysis` for `dir` within the pixel rectangle `bounds` (x0, y0, x1, y1,
/// inclusive): every pixel whose centre lies within a pixel of a critical cell's projected
/// bounding rectangle, one pixel more for rounding. Returns false (nothing usable marked) if
/// the region would cost more than `budget` marks.
pub(crate) fn mark(
    analysis: &Analysis,
    dir: Dir,
    projection: &Projection,
    bounds: [u32; 4],
    width: u32,
    marks: &mut [u32],
    stamp: u32,
    budget: u64,
) -> bool {
    let mut rects: Vec<[u32; 4]> = Vec::new();
    let mut cost = 0u64;
    for &(cell, mask) in &analysis.cells {
        if mask & dir.bit() == 0 {
            continue;
        }
        let (mut x0, mut y0, mut x1, mut y1) = (
            f64::INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NEG_INFINITY,
        );
        for v in 0..8u32 {
            let p = DVec3::new(
                f64::from(cell[0] + (v & 1)),
                f64::from(cell[1] + (v >> 1 & 1)),
                f64::from(cell[2] + (v >> 2 & 1)),
            );
            let px = projection.to_pixel(projection.camera_coords(p));
            x0 = x0.min(px.x);
            y0 = y0.min(px.y);
            x1 = x1.max(px.x);
            y1 = y1.max(px.y);
        }
        let clamp = |v: f64, lo: u32, hi: u32| -> Option<u32> {
            if v.is_nan() {
                return None;
            }
            Some(v.clamp(f64::from(lo), f64::from(hi)) as u32)
        };
        let (Some(rx0), Some(ry0), Some(rx1), Some(ry1)) = (
            clamp((x0 - 2.0).floor(), bounds[0], bounds[2]),
            clamp((y0 - 2.0).floor(), bounds[1], bounds[3]),
            clamp((x1 + 2.0).ceil(), bounds[0], bounds[2]),
            clamp((y1 + 2.0).ceil(), bounds[1], bounds[3]),
        ) else {
            return false;
        };
        // Entirely outside the bounds on some side: nothing of the scan there.
        if x1 + 2.0 < f64::from(bounds[0])
            || y1 + 2.0 < f64::from(bounds[1])
            || x0 - 2.0 > f64::from(bounds[2])
            || y0 - 2.0 > f64::from(bounds[3])
        {
            continue;
        }
        cost += u64::from(rx1 - rx0 + 1) * u64::from(ry1 - ry0 + 1);
        if cost > budget {
            return false;
        }
        rects.push([rx0, ry0, rx1, ry1]);
    }
    for [x0, y0, x1, y1] in rects {
        for y in y0..=y1 {
            let row = (y * width) as usize;
            marks[row + x0 as usize..=row + x1 as usize].fill(stamp);
        }
    }
    true
}
