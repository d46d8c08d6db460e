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
#[derive(Debug)]
pub(crate) struct Analysis {
    /// Boxes (index-space low corner, edge) critical in some direction, with a bit per
    /// [`Dir`]: whole cells, or the sub-cells of [`SUB`] per axis the interior rule finds.
    boxes: Vec<([f32; 3], f32, u8)>,
    /// Per direction, the critical volume (in cells).
    counts: [f32; 4],
    pub(crate) clearance: Clearance,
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
        let near = 1e-6 * (1.0 + c.y.abs() + c.z.abs());
        if c.x.is_nan() || c.x <= near {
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
    let right_up = [view_right, view_up];
    // Per direction and axis: whether the box's low / high face is one the scan can come in
    // through from beyond the box (moving against the scan leaves the box there).
    let faces: [[(bool, bool); 3]; 4] = vectors.map(|v| {
        let eps = 1e-6 * v.abs().max_element();
        std::array::from_fn(|a| (v[a] >= -eps, v[a] <= eps))
    });
    let eye = projection.eye();
    let kinds = face_kinds(b, eye);
    // The paper's dangerous faces: at the box's vertex projected first along the scan, the
    // faces whose far side is processed later (seen from inside: the eye beyond their plane).
    let dangerous: [[(bool, bool); 3]; 4] = Dir::ALL.map(|d| {
        let first = (0..8)
            .min_by(|&x, &y| d.along(vertices[x]).total_cmp(&d.along(vertices[y])))
            .unwrap_or(0);
        std::array::from_fn(|a| {
            if first >> a & 1 == 0 {
                (eye[a] > f64::from(b.lo[a]), false)
            } else {
                (false, eye[a] < f64::from(b.hi[a]))
            }
        })
    });
    let mut out = Analysis {
        boxes: Vec::new(),
        counts: [0.0; 4],
        clearance,
    };
    for k in b.lo[2]..b.hi[2] {
        for j in b.lo[1]..b.hi[1] {
            for i in b.lo[0]..b.hi[0] {
                let c = volume.cell_corners([i, j, k]);
                let (lo, hi) = c
                    .iter()
                    .fold((f32::INFINITY, f32::NEG_INFINITY), |(a, z), &v| {
                        (a.min(v), z.max(v))
                    });
                let (lo, hi) = (f64::from(lo), f64::from(hi));
                let on = |a: usize| {
                    let cell = [i, j, k][a];
                    (cell == b.lo[a], cell + 1 == b.hi[a])
                };
                let mask = match mode {
                    Est::Sound => face_mask(&c, u, l, &faces, &kinds, [i, j, k], eye, on),
                    Est::Paper => paper_mask(&c, lo, hi, upper, lower, &vectors, &dangerous, on),
                    Est::Off => 0,
                };
                let base = [i as f32, j as f32, k as f32];
                let mut push = |origin: [f32; 3], edge: f32, mask: u8| {
                    if mask != 0 {
                        out.boxes.push((origin, edge, mask));
                        for d in Dir::ALL {
                            if mask & d.bit() != 0 {
                                out.counts[d as usize] += edge * edge * edge;
                            }
                        }
                    }
                };
                push(base, 1.0, mask);
                if mode == Est::Sound {
                    let edge = 1.0 / SUB as f32;
                    let sub = interior_masks(&c, u, l, right_up, scale);
                    for (n, &m) in sub.iter().enumerate() {
                        // Directions the whole cell is critical for already are marked.
                        let m = m & !mask;
                        let (si, sj, sk) = (n % SUB, n / SUB % SUB, n / (SUB * SUB));
                        let origin = [
                            base[0] + si as f32 * edge,
                            base[1] + sj as f32 * edge,
                            base[2] + sk as f32 * edge,
                        ];
                        push(origin, edge, m);
                    }
                }
            }
        }
    }
    Some(out)
}

/// Sub-cells per axis of the interior rule.
pub(crate) const SUB: usize = 2;

/// The sound rule inside a cell, per sub-cell (of [`SUB`]^3, x fastest): a bit per [`Dir`]
/// for which the shifted solid (values at or beyond `u` / `l`) could begin in it as the scan
/// moves on: the sub-cell holds the shifted threshold and the gradient into the solid has a
/// non-negative component along the scan somewhere in it. The interpolant restricted to a
/// sub-cell is trilinear (its range is its corners'), and a gradient component is multilinear
/// (its extremes are at the sub-cell's corners), so both tests are exact bounds.
#[inline]
fn interior_masks(
    c: &[f32; 8],
    u: Option<f64>,
    l: Option<f64>,
    right_up: [Vec3; 2],
    scale: f64,
) -> [u8; SUB * SUB * SUB] {
    let mut out = [0u8; SUB * SUB * SUB];
    let (lo, hi) = c
        .iter()
        .fold((f32::INFINITY, f32::NEG_INFINITY), |(a, z), &v| {
            (a.min(v), z.max(v))
        });
    let eps = 1e-6 * scale;
    let holds = |t: Option<f64>, lo: f32, hi: f32| {
        t.is_some_and(|t| f64::from(lo) <= t + eps && f64::from(hi) >= t - eps)
    };
    if !(holds(u, lo, hi) || holds(l, lo, hi)) {
        return out;
    }
    const P: usize = SUB + 1;
    let ex = [[c[1] - c[0], c[5] - c[4]], [c[3] - c[2], c[7] - c[6]]]; // [y][z]
    let ey = [[c[2] - c[0], c[6] - c[4]], [c[3] - c[1], c[7] - c[5]]]; // [x][z]
    let ez = [[c[4] - c[0], c[6] - c[2]], [c[5] - c[1], c[7] - c[3]]]; // [x][y]
    let bilerp = |e: &[[f32; 2]; 2], a: f32, b: f32| {
        (e[0][0] * (1.0 - b) + e[0][1] * b) * (1.0 - a) + (e[1][0] * (1.0 - b) + e[1][1] * b) * a
    };
    let mut value = [0f32; P * P * P];
    let mut g = [[0f32; 2]; P * P * P];
    for k in 0..P {
        for j in 0..P {
            for i in 0..P {
                let (x, y, z) = (
                    i as f32 / SUB as f32,
                    j as f32 / SUB as f32,
                    k as f32 / SUB as f32,
                );
                let n = i + P * (j + P * k);
                value[n] = firsthit_core::trilinear(c, Vec3::new(x, y, z));
                let grad = Vec3::new(bilerp(&ex, y, z), bilerp(&ey, x, z), bilerp(&ez, x, y));
                g[n] = [grad.dot(right_up[0]), grad.dot(right_up[1])];
            }
        }
    }
    let span = hi - lo;
    let tol = right_up.map(|v| 1e-4 * span * (v.x.abs() + v.y.abs() + v.z.abs()));
    for sk in 0..SUB {
        for sj in 0..SUB {
            for si in 0..SUB {
                let (mut vlo, mut vhi) = (f32::INFINITY, f32::NEG_INFINITY);
                let mut gmin = [f32::INFINITY; 2];
                let mut gmax = [f32::NEG_INFINITY; 2];
                for corner in 0..8 {
                    let n = (si + (corner & 1))
                        + P * ((sj + (corner >> 1 & 1)) + P * (sk + (corner >> 2)));
                    vlo = vlo.min(value[n]);
                    vhi = vhi.max(value[n]);
                    for a in 0..2 {
                        gmin[a] = gmin[a].min(g[n][a]);
                        gmax[a] = gmax[a].max(g[n][a]);
                    }
                }
                let (tu, tl) = (holds(u, vlo, vhi), holds(l, vlo, vhi));
                if !(tu || tl) {
                    continue;
                }
                // Along +v the component into the solid is g.v above and -g.v below.
                let toward = |a: usize, sign: f32| {
                    let (mx, mn) = if sign > 0.0 {
                        (gmax[a], gmin[a])
                    } else {
                        (-gmin[a], -gmax[a])
                    };
                    (tu && mx >= -tol[a]) || (tl && mn <= tol[a])
                };
                let mut m = 0u8;
                for (d, a, sign) in [
                    (Dir::Right, 0, 1.0),
                    (Dir::Left, 0, -1.0),
                    (Dir::Down, 1, -1.0),
                    (Dir::Up, 1, 1.0),
                ] {
                    if toward(a, sign) {
                        m |= d.bit();
                    }
                }
                out[si + SUB * (sj + SUB * sk)] = m;
            }
        }
    }
    out
}

/// Where rays meet a face of the box being scanned.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    /// Rays enter the box through it (the eye lies beyond its plane).
    Entering,
    /// Rays leave the box through it.
    Exiting,
    /// Its plane (nearly) holds the eye.
    EdgeOn,
}

/// Per axis, how rays meet the low and high face of box `b` seen from `eye` (index space):
/// they enter there (the eye beyond its plane by more than 1e-3 of a cell), leave there, or
/// the plane holds the eye (seen edge-on).
fn face_kinds(b: CellRange, eye: DVec3) -> [[Kind; 2]; 3] {
    std::array::from_fn(|a| {
        let (lo, hi) = (f64::from(b.lo[a]), f64::from(b.hi[a]));
        let kind = |beyond: f64| {
            if beyond > 1e-3 {
                Kind::Entering
            } else if beyond < -1e-3 {
                Kind::Exiting
            } else {
                Kind::EdgeOn
            }
        };
        [kind(lo - eye[a]), kind(eye[a] - hi)]
    })
}

/// The sound rule on the box's faces and edges: a bit per [`Dir`] for which the solid could
/// begin, as the scan moves on, at a point of this cell (at `cell`) on the box's boundary
/// where moving against the scan leaves the box (see `docs/early-termination.md`, rules 2 and
/// 3). There a first point of the solid `q` has the value `u` (or `l`) and, along the ray
/// through it, the value does not rise (fall) into the box where rays enter through every
/// box face holding `q`, nor fall (rise) out of it where they all leave; elsewhere (faces of
/// both kinds, or one seen edge-on) any point reaching the solid is kept.
#[allow(clippy::too_many_arguments)]
#[inline]
fn face_mask(
    c: &[f32; 8],
    u: Option<f64>,
    l: Option<f64>,
    faces: &[[(bool, bool); 3]; 4],
    kinds: &[[Kind; 2]; 3],
    cell: [u32; 3],
    eye: DVec3,
    on: impl Fn(usize) -> (bool, bool),
) -> u8 {
    // The cell's faces on the box's faces: (axis, side).
    let mut sides = [(0usize, 0usize); 6];
    let mut count = 0;
    for a in 0..3 {
        let (at_lo, at_hi) = on(a);
        for (at, side) in [(at_lo, 0), (at_hi, 1)] {
            if at {
                sides[count] = (a, side);
                count += 1;
            }
        }
    }
    let sides = &sides[..count];
    if sides.is_empty() {
        return 0;
    }
    let v = c.map(f64::from);
    // Nothing here reaches the solid: no rule can mark the cell.
    let (lo, hi) = v
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, z), &x| {
            (a.min(x), z.max(x))
        });
    if !(u.is_some_and(|u| hi >= u) || l.is_some_and(|l| lo <= l)) {
        return 0;
    }
    // The part of the cell on each (axis, side) of `part`: its values' range, and the range
    // of the gradient's component along the ray, g . (p - eye), over it (interval products:
    // each gradient component is multilinear, its extremes at the part's corners, where it is
    // the corner's one-sided differences, and p - eye is bounded by the part's extent).
    let part = |part: &[(usize, usize)]| {
        let on_part = |corner: usize| part.iter().all(|&(a, side)| corner >> a & 1 == side);
        let (mut flo, mut fhi) = (f64::INFINITY, f64::NEG_INFINITY);
        let mut g_lo = [f64::INFINITY; 3];
        let mut g_hi = [f64::NEG_INFINITY; 3];
        for corner in (0..8).filter(|&n| on_part(n)) {
            flo = flo.min(v[corner]);
            fhi = fhi.max(v[corner]);
            let (i, j, k) = (corner & 1, corner >> 1 & 1, corner >> 2);
            let g = [
                v[1 + 2 * j + 4 * k] - v[2 * j + 4 * k],
                v[i + 2 + 4 * k] - v[i + 4 * k],
                v[i + 2 * j + 4] - v[i + 2 * j],
            ];
            for a in 0..3 {
                g_lo[a] = g_lo[a].min(g[a]);
                g_hi[a] = g_hi[a].max(g[a]);
            }
        }
        let (mut rlo, mut rhi, mut size) = (0.0f64, 0.0f64, 0.0f64);
        for a in 0..3 {
            let base = f64::from(cell[a]) - eye[a];
            let (p_lo, p_hi) = match part.iter().find(|&&(b, _)| b == a) {
                Some(&(_, side)) => (base + side as f64, base + side as f64),
                None => (base, base + 1.0),
            };
            let products = [
                g_lo[a] * p_lo,
                g_lo[a] * p_hi,
                g_hi[a] * p_lo,
                g_hi[a] * p_hi,
            ];
            rlo += products.iter().copied().fold(f64::INFINITY, f64::min);
            rhi += products.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            size += g_lo[a].abs().max(g_hi[a].abs()) * p_lo.abs().max(p_hi.abs());
        }
        // The rounding of the sums (the differences of f32 values are exact in f64).
        let tol = 1e-9 * size;
        (flo, fhi, rlo - tol, rhi + tol)
    };
    let reaches = |(flo, fhi, _, _): (f64, f64, f64, f64)| {
        u.is_some_and(|u| fhi >= u) || l.is_some_and(|l| flo <= l)
    };
    let holds = |t: Option<f64>, flo: f64, fhi: f64| t.is_some_and(|t| flo <= t && t <= fhi);
    // At a point where every box face holding it is one rays enter by (all leave by), the
    // solid can begin only if the value along the ray can stop rising (falling) into the
    // solid there.
    let along_ray = |(flo, fhi, rlo, rhi): (f64, f64, f64, f64), entering: bool| {
        let (rises, falls) = (rhi >= 0.0, rlo <= 0.0);
        if entering {
            (holds(u, flo, fhi) && falls) || (holds(l, flo, fhi) && rises)
        } else {
            (holds(u, flo, fhi) && rises) || (holds(l, flo, fhi) && falls)
        }
    };
    let kind = |(a, side): (usize, usize)| kinds[a][side];
    let critical = |part_sides: &[(usize, usize)], holding: &[Kind]| match holding.first() {
        Some(&first) if first != Kind::EdgeOn && holding.iter().all(|&k| k == first) => {
            along_ray(part(part_sides), first == Kind::Entering)
        }
        _ => reaches(part(part_sides)),
    };
    // Per face and per edge of the box the cell lies on, computed once, used per direction.
    let mut face_critical = [false; 6];
    for (n, &f) in sides.iter().enumerate() {
        face_critical[n] = critical(&[f], &[kind(f)]);
    }
    let mut edge_critical = [[false; 6]; 6];
    for (i, &f1) in sides.iter().enumerate() {
        for (j, &f2) in sides.iter().enumerate().skip(i + 1) {
            if f1.0 == f2.0 {
                continue;
            }
            // The box faces holding points of this edge: its two, and at its ends those
            // across the third axis the cell lies on.
            let third = 3 - f1.0 - f2.0;
            let mut holding = [Kind::EdgeOn; 4];
            let mut n = 0;
            for f in [f1, f2]
                .into_iter()
                .chain(sides.iter().copied().filter(|&(a, _)| a == third))
            {
                holding[n] = kind(f);
                n += 1;
            }
            edge_critical[i][j] = critical(&[f1, f2], &holding[..n]);
        }
    }
    let mut mask = 0u8;
    for (d, f) in Dir::ALL.iter().zip(faces) {
        let left = |(a, side): (usize, usize)| if side == 0 { f[a].0 } else { f[a].1 };
        let mut hit = false;
        for (i, &f1) in sides.iter().enumerate() {
            if left(f1) && face_critical[i] {
                hit = true;
            }
            for (j, &f2) in sides.iter().enumerate().skip(i + 1) {
                if f1.0 != f2.0 && (left(f1) || left(f2)) && edge_critical[i][j] {
                    hit = true;
                }
            }
        }
        if hit {
            mask |= d.bit();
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
    for sign in [up.then_some(1.0f32), down.then_some(-1.0)]
        .into_iter()
        .flatten()
    {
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

/// The critical region of the box being scanned: a row-major image of stamps, a pixel marked
/// if its stamp is the current one (so nothing is cleared between boxes).
#[derive(Debug)]
pub(crate) struct Marks {
    buf: Vec<u32>,
    width: u32,
    top: u32,
    stamp: u32,
}

impl Marks {
    /// No pixel marked, for `height` rows of `width` pixels from row `top` (empty if
    /// `width * height` is 0).
    pub(crate) fn new(width: u32, height: u32, top: u32) -> Self {
        Marks {
            buf: vec![0; (width * height) as usize],
            width,
            top,
            stamp: 0,
        }
    }

    /// Whether pixel `(x, y)` (a row of these marks) is in the current critical region.
    #[inline]
    pub(crate) fn marked(&self, x: u32, y: u32) -> bool {
        self.buf[((y - self.top) * self.width + x) as usize] == self.stamp
    }
}

/// Marks, in `marks`, under a new stamp, the pixels of the critical region of `analysis` for
/// `dir` within the pixel rectangle `bounds` (x0, y0, x1, y1, inclusive, within the rows of
/// `marks`): every pixel whose centre lies within a pixel of a critical cell's projected
/// bounding rectangle, one pixel more for rounding. Returns false (nothing usable marked) if
/// the region would cost more than `budget` marks.
pub(crate) fn mark(
    analysis: &Analysis,
    dir: Dir,
    projection: &Projection,
    bounds: [u32; 4],
    marks: &mut Marks,
    budget: u64,
) -> bool {
    marks.stamp += 1;
    let (width, stamp) = (marks.width, marks.stamp);
    let mut rects: Vec<[u32; 4]> = Vec::new();
    let mut cost = 0u64;
    // Camera coordinates are affine in index space: a box's are its centre's, give or take
    // the absolute linear part times its half edge; its pixels, the ratios' intervals (the box
    // lies in front of the eye). Wider than the corners' projection, never narrower.
    let zero = projection.camera_coords(DVec3::ZERO);
    let axes = [DVec3::X, DVec3::Y, DVec3::Z].map(|e| projection.camera_coords(e) - zero);
    for &(origin, edge, mask) in &analysis.boxes {
        if mask & dir.bit() == 0 {
            continue;
        }
        let half = f64::from(edge) * 0.5;
        let centre = DVec3::new(
            f64::from(origin[0]) + half,
            f64::from(origin[1]) + half,
            f64::from(origin[2]) + half,
        );
        let c = projection.camera_coords(centre);
        let r = (axes[0].abs() + axes[1].abs() + axes[2].abs()) * half;
        let (d0, d1) = (c.x - r.x, c.x + r.x);
        if d0.is_nan() || d0 <= 0.0 {
            return false;
        }
        let ratio = |lo: f64, hi: f64| {
            let v = [lo / d0, lo / d1, hi / d0, hi / d1];
            (
                v.iter().copied().fold(f64::INFINITY, f64::min),
                v.iter().copied().fold(f64::NEG_INFINITY, f64::max),
            )
        };
        let (ry0, ry1) = ratio(c.y - r.y, c.y + r.y);
        let (rz0, rz1) = ratio(c.z - r.z, c.z + r.z);
        let a = projection.to_pixel(DVec3::new(1.0, ry0, rz1));
        let b = projection.to_pixel(DVec3::new(1.0, ry1, rz0));
        let (x0, y0, x1, y1) = (a.x.min(b.x), a.y.min(b.y), a.x.max(b.x), a.y.max(b.y));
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
            let row = ((y - marks.top) * width) as usize;
            marks.buf[row + x0 as usize..=row + x1 as usize].fill(stamp);
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Corner values of `f(x, y, z) = a . (x, y, z) + b` on the cell at `cell`.
    fn linear(cell: [u32; 3], a: [f32; 3], b: f32) -> [f32; 8] {
        std::array::from_fn(|n| {
            let p = [0, 1, 2].map(|i| (cell[i] + (n >> i & 1) as u32) as f32);
            a[0] * p[0] + a[1] * p[1] + a[2] * p[2] + b
        })
    }

    /// Every face left for every direction: only the face and edge tests decide.
    const ALL_LEFT: [[(bool, bool); 3]; 4] = [[(true, true); 3]; 4];

    /// The box the cells of these tests lie in.
    const BOX: CellRange = CellRange {
        lo: [0, 0, 0],
        hi: [4, 4, 4],
    };

    #[test]
    fn an_entered_face_where_the_value_rises_along_the_rays_is_not_critical() {
        // The box [0, 4]^3 seen from below (the eye at z = -10): rays enter by its low z face.
        // Cell (1, 1, 0) lies on that face only; the threshold 3 crosses the face, and the
        // value rises along every ray into the box.
        let eye = DVec3::new(1.5, 1.5, -10.0);
        let kinds = face_kinds(BOX, eye);
        let on = |a: usize| (a == 2, false);
        let rising = linear([1, 1, 0], [2.0, 0.0, 10.0], 0.0);
        let mask =
            |c: &[f32; 8]| face_mask(c, Some(3.0), None, &ALL_LEFT, &kinds, [1, 1, 0], eye, on);
        assert_eq!(mask(&rising), 0);
        // Falling along the rays (a solid the rays come out of): the solid can begin there.
        let falling = linear([1, 1, 0], [2.0, 0.0, -10.0], 0.0);
        assert_eq!(mask(&falling), 0b1111);
        // Left by the rays instead (seen from above, the rays going down), a value rising
        // along them as they leave is the critical one, falling it is not.
        let eye_above = DVec3::new(1.5, 1.5, 10.0);
        let kinds_above = face_kinds(BOX, eye_above);
        let above = |c: &[f32; 8]| {
            face_mask(
                c,
                Some(3.0),
                None,
                &ALL_LEFT,
                &kinds_above,
                [1, 1, 0],
                eye_above,
                on,
            )
        };
        assert_eq!(above(&falling), 0b1111);
        assert_eq!(above(&rising), 0);
    }

    #[test]
    fn faces_are_entered_left_or_seen_edge_on() {
        use Kind::{EdgeOn, Entering, Exiting};
        let b = BOX;
        // Below the box in z, level with its middle in x and y.
        let kinds = face_kinds(b, DVec3::new(2.0, 2.0, -10.0));
        assert_eq!(kinds, [[Exiting; 2], [Exiting; 2], [Entering, Exiting]]);
        // In the plane of its low x face (within 1e-3 of a cell), or of its high y face.
        let kinds = face_kinds(b, DVec3::new(5e-4, 4.0, -10.0));
        assert_eq!(kinds[0], [EdgeOn, Exiting]);
        assert_eq!(kinds[1], [Exiting, EdgeOn]);
        // A hair further out, entered.
        assert_eq!(
            face_kinds(b, DVec3::new(-2e-3, 2.0, 2.0))[0],
            [Entering, Exiting]
        );
        // An edge-on face keeps a cell whose face reaches the solid; entered, the same face
        // is not critical, the value rising along the rays into the box.
        let c = linear([0, 1, 1], [10.0, 2.0, 0.0], 2.0);
        let on = |a: usize| (a == 0, false);
        let mask = |eye: DVec3| {
            face_mask(
                &c,
                Some(5.0),
                None,
                &ALL_LEFT,
                &face_kinds(b, eye),
                [0, 1, 1],
                eye,
                on,
            )
        };
        assert_eq!(mask(DVec3::new(0.0, 1.5, 1.5)), 0b1111);
        assert_eq!(mask(DVec3::new(-10.0, 1.5, 1.5)), 0);
    }

    #[test]
    fn a_silhouette_edge_keeps_every_cell_reaching_the_solid() {
        // Cell (0, 1, 0) on the box's low x and low z faces; the eye at x = 2, z = -10 enters
        // by the low z face and leaves by the low x face: that edge is on the box's silhouette,
        // where the first ray to touch the box may meet the solid. The value rises along the
        // rays and the low z face alone would not be critical.
        let eye = DVec3::new(2.0, 1.5, -10.0);
        let kinds = face_kinds(BOX, eye);
        let c = linear([0, 1, 0], [2.0, 0.0, 10.0], 1.0);
        let mask_on = |on: &dyn Fn(usize) -> (bool, bool)| {
            face_mask(&c, Some(2.0), None, &ALL_LEFT, &kinds, [0, 1, 0], eye, on)
        };
        // On the low z face alone; on the silhouette edge of the low x and low z faces.
        assert_eq!(mask_on(&|a| (a == 2, false)), 0);
        assert_eq!(mask_on(&|a| (a == 0 || a == 2, false)), 0b1111);
    }
}
