//! The centre line of a lumen, for fly-throughs that follow a vessel (`render
//! --follow-lumen`).
//!
//! The lumen is the region a ray cast from the eye starts in: the voxels of the eye's class
//! (the gap between thresholds its value falls in, as the renderer has it) connected to it
//! through their faces. [`centreline`] finds a way from the eye through the waypoints that
//! keeps to the middle of the lumen:
//!
//! 1. the lumen is filled from the eye's nearest voxel of its class (runs of voxels along x,
//!    so the stack holds runs, not voxels); each waypoint in it stays where it is, one near
//!    it ([`SNAP_SPACINGS`]) is moved to its nearest lumen voxel, and one whose own cell
//!    holds voxels of the class none of which are the lumen's (another vessel behind a thin
//!    wall) is refused;
//! 2. the distance of every lumen voxel from the nearest volume voxel outside it is computed
//!    over the lumen's box (the exact squared Euclidean distance transform of Felzenszwalb
//!    and Huttenlocher, three separable passes with each axis' spacing; the volume's own
//!    border is not a wall: beyond it lies what the scan did not reach);
//! 3. between consecutive points, the cheapest way through the lumen's voxels (A* over the
//!    26 neighbours, its queue a radix heap, steps costing their length over the squared distance from the wall, at
//!    most [`CLEARANCE_CAP`], so that clearance is bought with length; a step along an edge
//!    or a diagonal only where every voxel of the 2x2 or 2x2x2 block it crosses is in the
//!    lumen, so that no wall is jumped and every segment of the voxel path lies in cells
//!    wholly of the class);
//! 4. the path is smoothed (eight passes of a 1-2-1 average, the ends and the waypoints
//!    fixed: the way passes through each waypoint, or its voxel); a point falls back to its
//!    voxel unless its segments to its neighbours lie in cells wholly of the lumen's class
//!    (every cell of their boxes), so that no segment leaves the class.
//!
//! Memory is about 9 bytes per voxel of the lumen's box (cost of a mm, path cost, step),
//! at most [`MAX_BOX_VOXELS`] voxels, and up to 12 more per voxel a search reaches (the
//! list of what it touched, its heap). In a sheared grid (a tilted gantry) the distances are
//! those of the unsheared grid with the same spacings, close for the small tilts of CT.

#![deny(missing_docs)]

use firsthit_core::glam::{DMat3, DVec3};
use firsthit_core::{Class, IsoSet, Sample, Volume, number, xyz};

/// How far a point may be moved into the lumen, in the volume's finest voxel spacings (the
/// corners of its own cell are always near enough).
pub const SNAP_SPACINGS: f64 = 3.0;

/// The most voxels the lumen's box may hold (about 1.2 GB of working memory).
pub const MAX_BOX_VOXELS: usize = 1 << 27;

/// The clearance beyond which a way gains nothing by keeping farther from the wall, mm: a
/// vessel's middle is nearer its wall than this (an aorta's radius is 12 to 20 mm), and in
/// wide open space (air outside the body) the way goes straight, not out to the corners.
pub const CLEARANCE_CAP: f64 = 25.0;

/// Passes of the 1-2-1 average that smooth the voxel path.
const SMOOTHING_PASSES: usize = 8;

/// Why no centre line was found.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LumenError {
    /// A point lies outside the volume's cells.
    #[error("{} {} mm is outside the volume (voxel index {})", point_name(*.point), xyz(*.at), xyz(*.index))]
    Outside {
        /// 0 for the eye, then the waypoints from 1.
        point: usize,
        /// Where it is, world mm.
        at: DVec3,
        /// Where it is, voxel index.
        index: DVec3,
    },
    /// The value at the eye is NaN: it is in no vessel.
    #[error("the value at the eye {} mm is not a number: no lumen to follow", xyz(*.at))]
    NotANumber {
        /// The eye, world mm.
        at: DVec3,
    },
    /// No voxel near the eye is in the eye's class.
    #[error(
        "the eye {} mm is in a region of values {} thinner than a voxel: no voxel of its cell or within {} mm has such a value",
        xyz(*.at), .range, number(*.reach)
    )]
    NoLumen {
        /// The eye, world mm.
        at: DVec3,
        /// The values of the eye's class.
        range: String,
        /// How far a point may be moved, mm.
        reach: f64,
    },
    /// A waypoint is not in the lumen the eye is in.
    #[error(
        "{} {} mm (value {}) is not in the eye's lumen (the voxels of values {} connected to the eye's){}",
        point_name(*.point), xyz(*.at), number(f64::from(*.value)), .range,
        match (*.separate, *.reach) {
            (true, _) => ": it is in another region of such values, cut off from the eye's".to_string(),
            (false, r) => format!(", nor within {} mm of it", number(r)),
        }
    )]
    NotConnected {
        /// The waypoint's number, from 1.
        point: usize,
        /// Where it is, world mm.
        at: DVec3,
        /// The volume's value there.
        value: f32,
        /// The values of the eye's class.
        range: String,
        /// Whether it is in (or near) another region of the class.
        separate: bool,
        /// How far a point may be moved, mm.
        reach: f64,
    },
    /// Every point lies at one place of the lumen.
    #[error(
        "every waypoint lies at the eye's voxel of the lumen, {} mm: the way has no length",
        xyz(*.at)
    )]
    NoLength {
        /// The voxel, world mm.
        at: DVec3,
    },
    /// The lumen's box is too large to search.
    #[error(
        "the eye's lumen (the voxels of values {range} connected to it) spans a box of {dims:?} voxels, over the {MAX_BOX_VOXELS} a path is searched in: crop the volume to the vessel, or choose thresholds that close it"
    )]
    TooLarge {
        /// The box's voxels per axis.
        dims: [usize; 3],
        /// The values of the eye's class.
        range: String,
    },
}

/// How errors and notes name point `point` of [`centreline`]'s: "the eye" (0), "waypoint 2".
pub fn point_name(point: usize) -> String {
    if point == 0 {
        "the eye".to_string()
    } else {
        format!("waypoint {point}")
    }
}

/// The values of class `c` of `iso`, in words: "below 150", "150 to 1100", "1100 and above".
pub fn class_range(iso: &IsoSet, c: Class) -> String {
    let t = iso.values();
    let c = usize::from(c);
    let n = |v: f32| number(f64::from(v));
    match (c.checked_sub(1).and_then(|i| t.get(i)), t.get(c)) {
        (None, Some(&hi)) => format!("below {}", n(hi)),
        (Some(&lo), Some(&hi)) => format!("{} to {}", n(lo), n(hi)),
        (Some(&lo), None) => format!("{} and above", n(lo)),
        (None, None) => "of any value".to_string(),
    }
}

/// A centre line found by [`centreline`].
#[derive(Debug, Clone, PartialEq)]
pub struct Centreline {
    /// The way, world mm: from the eye (exactly) to the last waypoint (exactly where it is
    /// in the lumen, else its nearest lumen voxel), through the lumen at or near each
    /// waypoint.
    pub points: Vec<DVec3>,
    /// The lumen's class.
    pub class: Class,
    /// The voxels of the lumen.
    pub lumen_voxels: usize,
    /// The least distance from the wall of the voxels the way passes, mm, and where; `None`
    /// if the lumen has no wall in the volume.
    pub narrowest: Option<(f64, DVec3)>,
    /// How far each point (the eye, then the waypoints) was moved into the lumen, mm: 0 for
    /// one in it.
    pub moved: Vec<f64>,
}

impl Centreline {
    /// The way's length, mm.
    pub fn length(&self) -> f64 {
        self.points
            .windows(2)
            .fold(0.0, |sum, p| sum + p[0].distance(p[1]))
    }
}

/// The centre line from `points[0]` (the eye) through the other points in turn, through the
/// lumen the eye is in: the voxels of the eye's class under `iso` (that of the trilinear
/// value there) connected to it. `points` non-empty.
pub fn centreline<T: Sample>(
    volume: &Volume<T>,
    iso: &IsoSet,
    points: &[DVec3],
) -> Result<Centreline, LumenError> {
    let dims = volume.dims();
    let to_index = volume.world_to_voxel();
    let m = volume.voxel_to_world().matrix3;
    let index: Vec<DVec3> = points
        .iter()
        .map(|&p| to_index.transform_point3(p))
        .collect();
    for (point, (&at, &q)) in points.iter().zip(&index).enumerate() {
        let inside = q.is_finite()
            && (0..3).all(|a| q[a] >= 0.0 && q[a] <= (dims[a].saturating_sub(1)) as f64);
        if !inside || !volume.has_cells() {
            return Err(LumenError::Outside {
                point,
                at,
                index: q,
            });
        }
    }
    let spacing = volume.spacing();
    let finest = spacing.min_element();
    let reach = SNAP_SPACINGS * finest;
    let sample = |q: DVec3| volume.sample(q.as_vec3());
    let eye = index[0];
    if sample(eye).is_nan() {
        return Err(LumenError::NotANumber { at: points[0] });
    }
    let class = iso.class(sample(eye));
    let range = class_range(iso, class);
    let in_class = |v: [usize; 3]| iso.class(volume.value(v[0], v[1], v[2])) == class;
    let Some(start) = nearest(dims, m, eye, reach, &in_class) else {
        return Err(LumenError::NoLumen {
            at: points[0],
            range,
            reach,
        });
    };
    let lumen = Fill::from(dims, start, &in_class);
    // Whether a point is in the lumen: of its class, and the voxels of its class at its
    // cell's corners all the lumen's (a cell astride a thin wall between two vessels is in
    // neither); `None` for a point in another region of the class.
    let status = |q: DVec3| -> Option<bool> {
        let ours: Vec<bool> = corners(dims, q)
            .filter(|&v| in_class(v))
            .map(|v| lumen.contains(v))
            .collect();
        if !ours.is_empty() && ours.iter().all(|&o| !o) {
            return None;
        }
        Some(iso.class(sample(q)) == class && !ours.is_empty() && ours.iter().all(|&o| o))
    };
    let mut snapped = vec![start];
    let mut moved = vec![if status(eye) == Some(true) {
        0.0
    } else {
        (m * (as_dvec(start) - eye)).length()
    }];
    for (point, &q) in index.iter().enumerate().skip(1) {
        let found = match status(q) {
            None => None,
            Some(_) => nearest(dims, m, q, reach, &|v| lumen.contains(v)),
        };
        let Some(v) = found else {
            return Err(LumenError::NotConnected {
                point,
                at: points[point],
                value: sample(q),
                range,
                separate: status(q).is_none() || nearest(dims, m, q, reach, &in_class).is_some(),
                reach,
            });
        };
        snapped.push(v);
        moved.push(if status(q) == Some(true) {
            0.0
        } else {
            (m * (as_dvec(v) - q)).length()
        });
    }
    let boxed = Boxed::new(dims, &lumen);
    if boxed.len() > MAX_BOX_VOXELS {
        return Err(LumenError::TooLarge {
            dims: boxed.dims,
            range,
        });
    }
    // In units of the finest spacing, so that squared distances stay well within f32.
    let wall = boxed.distances(&lumen, spacing / finest);
    let cap = (CLEARANCE_CAP / finest).powi(2) as f32;
    let mut search = Search::new(&boxed, m / finest, wall, cap);
    let mut voxels = vec![start];
    // Where in `voxels` each waypoint's voxel is.
    let mut stops = Vec::new();
    for pair in snapped.windows(2) {
        let leg = search.path(boxed.local(pair[0]), boxed.local(pair[1]));
        // Lumen voxels, all in the volume.
        voxels.extend(leg.into_iter().skip(1).filter_map(|l| boxed.global(l)));
        stops.push(voxels.len() - 1);
    }
    let to_world = volume.voxel_to_world();
    let narrowest = voxels
        .iter()
        .filter_map(|&v| search.clearance(boxed.local(v)).map(|d| (d * finest, v)))
        .min_by(|a, b| a.0.total_cmp(&b.0))
        .map(|(d, v)| (d, to_world.transform_point3(as_dvec(v))));

    // The eye, the voxels, the last point if it is in the lumen: each where it is, where it
    // falls back to, and whether smoothing leaves it (the ends, and the waypoints: a
    // waypoint in the lumen where it is, else at its voxel). Smoothed in index space (an
    // affine map commutes with averaging), then checked.
    let last = index[index.len() - 1];
    let last_in = index.len() > 1 && status(last) == Some(true);
    let mut way: Vec<(DVec3, DVec3, bool)> = vec![(eye, eye, true)];
    for (i, &v) in voxels.iter().enumerate() {
        let voxel = as_dvec(v);
        let stop = stops.iter().position(|&s| s == i);
        let entry = match stop {
            Some(k) if k + 1 < stops.len() && status(index[k + 1]) == Some(true) => {
                (index[k + 1], voxel, true)
            }
            Some(_) => (voxel, voxel, true),
            None => (voxel, voxel, false),
        };
        match way.last_mut() {
            // The same place twice (a voxel under the eye, a waypoint on the last): one.
            Some(prev) if prev.0 == entry.0 => prev.2 |= entry.2,
            _ => way.push(entry),
        }
    }
    if last_in {
        match way.last_mut() {
            Some(prev) if prev.0 == last => {}
            _ => way.push((last, last, true)),
        }
    }
    if way.len() < 2 {
        return Err(LumenError::NoLength {
            at: to_world.transform_point3(as_dvec(start)),
        });
    }
    let n = way.len();
    let mut smooth: Vec<DVec3> = way.iter().map(|w| w.0).collect();
    for _ in 0..SMOOTHING_PASSES {
        let prev = smooth.clone();
        for i in 1..n - 1 {
            if !way[i].2 {
                smooth[i] = (prev[i - 1] + prev[i] * 2.0 + prev[i + 1]) * 0.25;
            }
        }
    }
    // Whether a segment surely stays in the class: every cell of its box has all its
    // corners in the class (the trilinear value within such a cell cannot leave it).
    let segment_in = |a: DVec3, b: DVec3| {
        let cell = |v: f64, a: usize| (v.floor().max(0.0) as usize).min(dims[a] - 2);
        let (lo, hi) = (a.min(b), a.max(b));
        let range = |a: usize| cell(lo[a], a)..=cell(hi[a], a);
        range(2).all(|k| {
            range(1).all(|j| {
                range(0).all(|i| {
                    (0..8).all(|n| in_class([i + (n & 1), j + (n >> 1 & 1), k + (n >> 2 & 1)]))
                })
            })
        })
    };
    loop {
        let mut changed = false;
        for i in 1..n - 1 {
            let fallback = way[i].1;
            if smooth[i] != fallback
                && !(segment_in(smooth[i - 1], smooth[i]) && segment_in(smooth[i], smooth[i + 1]))
            {
                smooth[i] = fallback;
                changed = true;
            }
        }
        if !changed {
            break;
        }
    }
    let mut world: Vec<DVec3> = smooth
        .iter()
        .map(|&p| to_world.transform_point3(p))
        .collect();
    // The given points exactly, not through the affine and back.
    world[0] = points[0];
    for (w, p) in world.iter_mut().zip(&smooth).skip(1) {
        if let Some(k) = index.iter().position(|q| q == p) {
            *w = points[k];
        }
    }
    Ok(Centreline {
        points: world,
        class,
        lumen_voxels: lumen.count,
        narrowest,
        moved,
    })
}

fn as_dvec(v: [usize; 3]) -> DVec3 {
    DVec3::new(v[0] as f64, v[1] as f64, v[2] as f64)
}

/// The voxels around index point `q` (within the volume): the corners of its cell, those
/// of the face, edge or voxel it lies on where a coordinate is whole (so that a point on a
/// voxel plane looks to neither side of it).
fn corners(dims: [usize; 3], q: DVec3) -> impl Iterator<Item = [usize; 3]> {
    let side = |a: usize| {
        let lo = (q[a].floor().max(0.0) as usize).min(dims[a] - 1);
        let hi = (q[a].ceil().max(0.0) as usize).min(dims[a] - 1);
        lo..=hi
    };
    let (xs, ys, zs) = (side(0), side(1), side(2));
    zs.flat_map(move |k| {
        let xs = xs.clone();
        ys.clone()
            .flat_map(move |j| xs.clone().map(move |i| [i, j, k]))
    })
}

/// The voxel nearest (in mm) to index point `q` for which `keep` holds, among the corners of
/// its cell and the voxels within `reach` mm.
fn nearest(
    dims: [usize; 3],
    m: DMat3,
    q: DVec3,
    reach: f64,
    keep: &dyn Fn([usize; 3]) -> bool,
) -> Option<[usize; 3]> {
    let own: Vec<[usize; 3]> = corners(dims, q).collect();
    // A ball of `reach` mm lies within reach / (the least singular value of `m`) voxels
    // along each axis, and that value is at least |det| / (the sum of the squared column
    // lengths), the product of the two larger ones being at most that sum.
    let columns = [m.x_axis, m.y_axis, m.z_axis];
    let squares: f64 = columns.iter().map(|c| c.length_squared()).sum();
    let r = (reach * squares / m.determinant().abs()).min(1e6);
    let span = |a: usize| {
        let lo = (q[a] - r).ceil().max(0.0) as usize;
        let hi = ((q[a] + r).floor().max(0.0) as usize).min(dims[a] - 1);
        lo..=hi
    };
    let mut best: Option<(f64, [usize; 3])> = None;
    let candidates = own.iter().copied().chain(
        span(2).flat_map(move |k| span(1).flat_map(move |j| span(0).map(move |i| [i, j, k]))),
    );
    for v in candidates {
        let d = (m * (as_dvec(v) - q)).length_squared();
        let near = d <= reach * reach || own.contains(&v);
        if near && best.is_none_or(|b| d < b.0) && keep(v) {
            best = Some((d, v));
        }
    }
    best.map(|b| b.1)
}

/// The voxels connected through their faces to a start voxel that pass a test: a bit per
/// voxel of the volume, and their box.
struct Fill {
    dims: [usize; 3],
    bits: Vec<u64>,
    count: usize,
    lo: [usize; 3],
    hi: [usize; 3],
}

impl Fill {
    /// Filled run by run along x: the stack holds one seed per run found next to a filled
    /// run, not a voxel per voxel.
    fn from(dims: [usize; 3], start: [usize; 3], keep: &dyn Fn([usize; 3]) -> bool) -> Fill {
        let n = dims[0] * dims[1] * dims[2];
        let mut fill = Fill {
            dims,
            bits: vec![0; n.div_ceil(64)],
            count: 0,
            lo: start,
            hi: start,
        };
        let mut seeds = vec![start];
        while let Some([i, j, k]) = seeds.pop() {
            if fill.contains([i, j, k]) || !keep([i, j, k]) {
                continue;
            }
            let (mut a, mut b) = (i, i);
            while a > 0 && !fill.contains([a - 1, j, k]) && keep([a - 1, j, k]) {
                a -= 1;
            }
            while b + 1 < dims[0] && !fill.contains([b + 1, j, k]) && keep([b + 1, j, k]) {
                b += 1;
            }
            for x in a..=b {
                fill.set([x, j, k]);
            }
            fill.count += b - a + 1;
            fill.lo = [fill.lo[0].min(a), fill.lo[1].min(j), fill.lo[2].min(k)];
            fill.hi = [fill.hi[0].max(b), fill.hi[1].max(j), fill.hi[2].max(k)];
            let rows = [
                (j > 0).then(|| (j - 1, k)),
                (j + 1 < dims[1]).then_some((j + 1, k)),
                (k > 0).then(|| (j, k - 1)),
                (k + 1 < dims[2]).then_some((j, k + 1)),
            ];
            for (y, z) in rows.into_iter().flatten() {
                // One seed at the start of each run of unfilled passing voxels.
                let mut open = false;
                for x in a..=b {
                    let fresh = !fill.contains([x, y, z]) && keep([x, y, z]);
                    if fresh && !open {
                        seeds.push([x, y, z]);
                    }
                    open = fresh;
                }
            }
        }
        fill
    }

    fn bit(&self, v: [usize; 3]) -> usize {
        v[0] + self.dims[0] * (v[1] + self.dims[1] * v[2])
    }

    fn contains(&self, v: [usize; 3]) -> bool {
        let b = self.bit(v);
        self.bits[b / 64] >> (b % 64) & 1 == 1
    }

    fn set(&mut self, v: [usize; 3]) {
        let b = self.bit(v);
        self.bits[b / 64] |= 1 << (b % 64);
    }
}

/// The lumen's box grown by a voxel on every side (beyond the volume's border where it
/// touches it), so that every lumen voxel's 26 neighbours are in it.
struct Boxed {
    /// The volume's voxels per axis.
    volume: [usize; 3],
    /// The box's first voxel (-1 beyond the volume's border).
    lo: [i64; 3],
    dims: [usize; 3],
}

impl Boxed {
    fn new(volume: [usize; 3], fill: &Fill) -> Boxed {
        Boxed {
            volume,
            lo: fill.lo.map(|c| c as i64 - 1),
            dims: std::array::from_fn(|a| fill.hi[a] - fill.lo[a] + 3),
        }
    }

    fn len(&self) -> usize {
        self.dims.iter().product()
    }

    fn local(&self, v: [usize; 3]) -> usize {
        let [x, y, z] = std::array::from_fn(|a| (v[a] as i64 - self.lo[a]) as usize);
        x + self.dims[0] * (y + self.dims[1] * z)
    }

    /// The volume voxel of box voxel `l`, if it is in the volume.
    fn global(&self, l: usize) -> Option<[usize; 3]> {
        let (x, rest) = (l % self.dims[0], l / self.dims[0]);
        let (y, z) = (rest % self.dims[1], rest / self.dims[1]);
        let c = [x, y, z];
        let mut v = [0; 3];
        for a in 0..3 {
            let g = c[a] as i64 + self.lo[a];
            if g < 0 || g >= self.volume[a] as i64 {
                return None;
            }
            v[a] = g as usize;
        }
        Some(v)
    }

    /// The squared distance (mm²) of each lumen voxel of the box from the nearest volume
    /// voxel outside the lumen (infinite if the box holds none); 0 for every other voxel.
    fn distances(&self, fill: &Fill, spacing: DVec3) -> Vec<f32> {
        let [nx, ny, nz] = self.dims;
        // Beyond the volume: no wall, but no lumen either (set to 0 once the wall is found).
        let lumen = |l: usize| self.global(l).map(|v| fill.contains(v));
        let mut d: Vec<f32> = (0..self.len())
            .map(|l| match lumen(l) {
                Some(false) => 0.0,
                _ => f32::INFINITY,
            })
            .collect();
        let mut line = Vec::new();
        let mut out = Vec::new();
        // Each axis: the first voxel of each of its lines, and its stride.
        let passes: [(Vec<usize>, usize); 3] = [
            ((0..ny * nz).map(|r| r * nx).collect(), 1),
            (
                (0..nz)
                    .flat_map(|z| (0..nx).map(move |x| x + nx * ny * z))
                    .collect(),
                nx,
            ),
            ((0..nx * ny).collect(), nx * ny),
        ];
        for (axis, (starts, stride)) in passes.iter().enumerate() {
            let n = self.dims[axis];
            for &s in starts {
                line.clear();
                line.extend((0..n).map(|i| f64::from(d[s + i * stride])));
                out.resize(n, 0.0);
                distance_1d(&line, spacing[axis], &mut out);
                for (i, &v) in out.iter().enumerate() {
                    d[s + i * stride] = v as f32;
                }
            }
        }
        for (l, v) in d.iter_mut().enumerate() {
            if lumen(l) != Some(true) {
                *v = 0.0;
            }
        }
        d
    }
}

/// The 1-D squared distance transform of Felzenszwalb and Huttenlocher: `out[p]` is the
/// least `(s (p - q))² + f[q]` over `q` (infinite where every `f` is).
fn distance_1d(f: &[f64], s: f64, out: &mut [f64]) {
    let s2 = s * s;
    let Some(first) = f.iter().position(|v| v.is_finite()) else {
        out.fill(f64::INFINITY);
        return;
    };
    // The lower envelope: parabola roots `v` and the boundaries `z` between them.
    let mut v = vec![first];
    let mut z = vec![f64::NEG_INFINITY];
    let height = |q: usize| f[q] + s2 * (q * q) as f64;
    for (q, fq) in f.iter().enumerate().skip(first + 1) {
        if !fq.is_finite() {
            continue;
        }
        loop {
            let p = v[v.len() - 1];
            let cross = (height(q) - height(p)) / (2.0 * s2 * (q - p) as f64);
            if cross <= z[z.len() - 1] && v.len() > 1 {
                v.pop();
                z.pop();
            } else {
                v.push(q);
                z.push(cross);
                break;
            }
        }
    }
    let mut k = 0;
    for (p, o) in out.iter_mut().enumerate() {
        while k + 1 < v.len() && z[k + 1] < p as f64 {
            k += 1;
        }
        let d = p as f64 - v[k] as f64;
        *o = s2 * d * d + f[v[k]];
    }
}

/// Cheapest ways through the lumen's box, each step costing its length over the squared
/// distance from the wall (the mean of its ends').
struct Search {
    /// Per box voxel: the cost of a unit of length there (0 outside the lumen: not entered).
    weight: Vec<f32>,
    /// The least weight of the lumen, for the A* estimate.
    least: f32,
    /// Whether the lumen has no wall in its box (every weight that of `far`).
    open: bool,
    /// The box's voxels per axis.
    dims: [usize; 3],
    /// Voxel index to the units of length (the finest spacing).
    m: DMat3,
    /// The 26 steps: the offset in the box, their length, and the offsets of the other
    /// voxels of the block an edge or diagonal step crosses.
    steps: Vec<(isize, f32, Vec<isize>)>,
    cost: Vec<f32>,
    /// The step that reached each voxel; `CLOSED` added once it is done.
    from: Vec<u8>,
    /// The voxels whose cost or step a search set, to reset.
    touched: Vec<u32>,
}

const UNSEEN: u8 = 0x7f;
const START: u8 = 26;
const CLOSED: u8 = 0x80;

impl Search {
    /// From the squared distances `wall` (in units of length; 0 outside the lumen), those
    /// beyond `cap` counting as `cap`.
    fn new(boxed: &Boxed, m: DMat3, wall: Vec<f32>, cap: f32) -> Search {
        let [nx, ny, _] = boxed.dims.map(|n| n as isize);
        let mut steps = Vec::new();
        for dz in -1isize..=1 {
            for dy in -1isize..=1 {
                for dx in -1isize..=1 {
                    if (dx, dy, dz) == (0, 0, 0) {
                        continue;
                    }
                    let length = (m * DVec3::new(dx as f64, dy as f64, dz as f64)).length();
                    let offset = |x: isize, y: isize, z: isize| x + nx * (y + ny * z);
                    let mut block = Vec::new();
                    for n in 1..7 {
                        let (x, y, z) = (dx * (n & 1), dy * (n >> 1 & 1), dz * (n >> 2 & 1));
                        let o = offset(x, y, z);
                        if o != 0 && o != offset(dx, dy, dz) && !block.contains(&o) {
                            block.push(o);
                        }
                    }
                    steps.push((offset(dx, dy, dz), length as f32, block));
                }
            }
        }
        // No wall in the box (the lumen is the whole volume): every distance infinite.
        let open = wall.iter().all(|&d| d == 0.0 || d.is_infinite());
        let cap = cap.max(1.0);
        let weight: Vec<f32> = wall
            .into_iter()
            .map(|d2| if d2 > 0.0 { 1.0 / d2.min(cap) } else { 0.0 })
            .collect();
        let least = 1.0 / cap;
        let least = weight
            .iter()
            .copied()
            .filter(|&w| w > 0.0)
            .fold(f32::INFINITY, f32::min)
            .max(least);
        let n = weight.len();
        Search {
            weight,
            least,
            open,
            dims: boxed.dims,
            m,
            steps,
            cost: vec![f32::INFINITY; n],
            from: vec![UNSEEN; n],
            touched: Vec::new(),
        }
    }

    /// The distance from the wall of lumen voxel `l`, in units of length, at most the cap's;
    /// `None` if the lumen has no wall.
    fn clearance(&self, l: usize) -> Option<f64> {
        (!self.open && self.weight[l] > 0.0).then(|| 1.0 / f64::from(self.weight[l]).sqrt())
    }

    fn position(&self, l: usize) -> DVec3 {
        let d = self.dims;
        self.m * as_dvec([l % d[0], l / d[0] % d[1], l / (d[0] * d[1])])
    }

    /// The cheapest way from box voxel `a` to `b` (both in the lumen), `a` first; in a lumen
    /// with no wall, straight.
    fn path(&mut self, a: usize, b: usize) -> Vec<usize> {
        if self.open || a == b {
            return if a == b { vec![a] } else { vec![a, b] };
        }
        for &t in &self.touched {
            self.cost[t as usize] = f32::INFINITY;
            self.from[t as usize] = UNSEEN;
        }
        self.touched.clear();
        // A*: the estimate, the length left at the least weight, is never more than the cost
        // left (a step costs at least its length times the least weight), and changes along
        // a step by at most the step's cost, so a voxel is done when first taken.
        let goal = self.position(b);
        let estimate = |s: &Search, l: usize| (s.position(l).distance(goal) as f32) * s.least;
        let mut heap = RadixHeap::default();
        self.cost[a] = 0.0;
        self.from[a] = START;
        self.touched.push(a as u32);
        // Box indices fit in a u32 (at most MAX_BOX_VOXELS); non-negative floats order as
        // their bits.
        heap.push(estimate(self, a).to_bits(), a as u32);
        let mut reached = false;
        while let Some(l) = heap.pop() {
            let l = l as usize;
            if self.from[l] & CLOSED != 0 {
                continue;
            }
            self.from[l] |= CLOSED;
            if l == b {
                reached = true;
                break;
            }
            let (c, here) = (self.cost[l], self.weight[l]);
            for s in 0..self.steps.len() {
                let (off, length) = (self.steps[s].0, self.steps[s].1);
                // A lumen voxel's neighbours are all in the box (it has a margin).
                let n = l.wrapping_add_signed(off);
                let w = self.weight[n];
                if w == 0.0
                    || self.from[n] & CLOSED != 0
                    || self.steps[s]
                        .2
                        .iter()
                        .any(|&o| self.weight[l.wrapping_add_signed(o)] == 0.0)
                {
                    continue;
                }
                let step = c + length * 0.5 * (here + w);
                if step < self.cost[n] {
                    if self.from[n] == UNSEEN {
                        self.touched.push(n as u32);
                    }
                    self.cost[n] = step;
                    self.from[n] = s as u8;
                    heap.push((step + estimate(self, n)).to_bits(), n as u32);
                }
            }
        }
        // The lumen is face-connected and face steps cross no block: `b` is reached.
        debug_assert!(reached, "the lumen is connected");
        let mut way = vec![b];
        let mut l = b;
        while reached && l != a {
            let s = usize::from(self.from[l] & !CLOSED);
            l = l.wrapping_add_signed(-self.steps[s].0);
            way.push(l);
        }
        if !reached {
            way.push(a);
        }
        way.reverse();
        way
    }
}

/// A monotone priority queue of `u32` keys (a radix heap): each key pushed must be at least
/// the last popped (a push below it counts as it); a pop costs at most the key's bits in
/// moves, amortised. Keys are A* estimates as f32 bits (non-negative floats order as their
/// bits), monotone but for rounding.
struct RadixHeap {
    /// Bucket `i` holds the keys whose highest bit differing from `last` is bit `i - 1`
    /// (bucket 0: equal to it).
    buckets: [Vec<(u32, u32)>; 33],
    last: u32,
    len: usize,
}

impl Default for RadixHeap {
    fn default() -> RadixHeap {
        RadixHeap {
            buckets: std::array::from_fn(|_| Vec::new()),
            last: 0,
            len: 0,
        }
    }
}

impl RadixHeap {
    fn bucket(&self, key: u32) -> usize {
        (32 - (key ^ self.last).leading_zeros()) as usize
    }

    fn push(&mut self, key: u32, value: u32) {
        let key = key.max(self.last);
        let b = self.bucket(key);
        self.buckets[b].push((key, value));
        self.len += 1;
    }

    fn pop(&mut self) -> Option<u32> {
        if self.len == 0 {
            return None;
        }
        if self.buckets[0].is_empty() {
            // The first bucket with keys: its least key is the next `last`, and its keys
            // all go to lower buckets.
            let i = self.buckets.iter().position(|b| !b.is_empty())?;
            let items = std::mem::take(&mut self.buckets[i]);
            self.last = items.iter().map(|e| e.0).min()?;
            for (key, value) in items {
                let b = self.bucket(key);
                self.buckets[b].push((key, value));
            }
        }
        self.len -= 1;
        self.buckets[0].pop().map(|e| e.1)
    }
}

#[cfg(test)]
mod tests;
