//! The centre line of a lumen, for fly-throughs that follow a vessel (`render
//! --follow-lumen`).
//!
//! The lumen is the region a ray cast from the eye starts in: the voxels of the eye's class
//! (the gap between thresholds its value falls in, as the renderer has it) connected to it
//! through their faces. [`centreline`] finds the way from the eye through the waypoints that
//! keeps farthest from the lumen's wall:
//!
//! 1. each point is moved to the nearest lumen voxel within [`SNAP_VOXELS`] voxels;
//! 2. the lumen is filled from the eye's voxel (runs of voxels along x, so the stack holds
//!    runs, not voxels);
//! 3. the distance of every lumen voxel from the nearest voxel outside it is computed over
//!    the lumen's box (the exact squared Euclidean distance transform of Felzenszwalb and
//!    Huttenlocher, three separable passes with each axis' spacing; the volume's own border
//!    is not a wall);
//! 4. a shortest path between consecutive points through the 26 neighbours of each voxel,
//!    each step costing its length in mm over the squared distance from the wall (Dijkstra),
//!    so the way keeps to the middle and cuts no corner;
//! 5. the voxel path is smoothed (eight passes of a 1-2-1 average, ends fixed); a smoothed
//!    point that leaves the lumen's class falls back to its voxel.
//!
//! Memory is about 9 bytes per voxel of the lumen's box (distance, path cost, step), at
//! most [`MAX_BOX_VOXELS`] voxels. In a sheared grid (a tilted gantry) the distances are
//! those of the unsheared grid with the same spacings, close for the small tilts of CT.

#![deny(missing_docs)]

use firsthit_core::glam::{DMat3, DVec3};
use firsthit_core::{Class, IsoSet, Sample, Volume, number};
use std::cmp::Reverse;
use std::collections::BinaryHeap;

/// How far (in voxels along each axis) a point may be moved to reach the lumen.
pub const SNAP_VOXELS: usize = 3;

/// The most voxels the lumen's box may hold (about 2.4 GB of working memory).
pub const MAX_BOX_VOXELS: usize = 1 << 28;

/// Passes of the 1-2-1 average that smooth the voxel path.
const SMOOTHING_PASSES: usize = 8;

/// Why no centre line was found.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LumenError {
    /// A point lies outside the volume's cells.
    #[error("{} {} mm is outside the volume (voxel index {})", which(*.point), xyz(*.at), xyz(*.index))]
    Outside {
        /// 0 for the eye, then the waypoints from 1.
        point: usize,
        /// Where it is, world mm.
        at: DVec3,
        /// Where it is, voxel index.
        index: DVec3,
    },
    /// No voxel near the eye is in the eye's class.
    #[error(
        "the eye {} mm is in a region of values {} thinner than a voxel: no voxel within {SNAP_VOXELS} voxels has such a value",
        xyz(*.at), .range
    )]
    NoLumen {
        /// The eye, world mm.
        at: DVec3,
        /// The values of the eye's class.
        range: String,
    },
    /// A waypoint is not in the lumen the eye is in.
    #[error(
        "{} {} mm (value {}) is not in the eye's lumen (the voxels of values {} connected to the eye's){}",
        which(*.point), xyz(*.at), number(f64::from(*.value)), .range,
        if *.separate { ": the voxels of such values near it are cut off from the eye's" } else { "" }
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
        /// Whether there are voxels of the class near it, in another region.
        separate: bool,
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

fn which(point: usize) -> String {
    if point == 0 {
        "the eye".to_string()
    } else {
        format!("waypoint {point}")
    }
}

fn xyz(v: DVec3) -> String {
    firsthit_core::xyz(v)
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
    /// in the lumen, else its nearest lumen voxel), through the lumen near each waypoint.
    pub points: Vec<DVec3>,
    /// The lumen's class.
    pub class: Class,
    /// The voxels of the lumen.
    pub lumen_voxels: usize,
    /// The least distance from the wall of the voxels the way passes, mm, and where.
    pub narrowest: (f64, DVec3),
    /// How far each point (the eye, then the waypoints) was moved to its lumen voxel, mm.
    pub moved: Vec<f64>,
}

impl Centreline {
    /// The way's length, mm.
    pub fn length(&self) -> f64 {
        self.points.windows(2).map(|p| p[0].distance(p[1])).sum()
    }
}

/// The centre line from `points[0]` (the eye) through the other points in turn, through the
/// lumen the eye is in: the voxels of the eye's class under `iso` (that of the trilinear
/// value there) connected to it. Needs at least one cell; `points` non-empty.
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
    let eye = index[0];
    let class = iso.class(volume.sample(eye.as_vec3()));
    let range = class_range(iso, class);
    let in_class = |v: [usize; 3]| iso.class(volume.value(v[0], v[1], v[2])) == class;
    let Some(start) = nearest(dims, m, eye, &in_class) else {
        return Err(LumenError::NoLumen {
            at: points[0],
            range,
        });
    };
    let lumen = Fill::from(dims, start, &in_class);
    let mut snapped = vec![start];
    for (point, &q) in index.iter().enumerate().skip(1) {
        match nearest(dims, m, q, &|v| lumen.contains(v)) {
            Some(v) => snapped.push(v),
            None => {
                return Err(LumenError::NotConnected {
                    point,
                    at: points[point],
                    value: volume.sample(q.as_vec3()),
                    range,
                    separate: nearest(dims, m, q, &in_class).is_some(),
                });
            }
        }
    }
    let boxed = Boxed::new(dims, &lumen);
    if boxed.len() > MAX_BOX_VOXELS {
        return Err(LumenError::TooLarge {
            dims: boxed.dims,
            range,
        });
    }
    let spacing = volume.spacing();
    let wall = boxed.distances(&lumen, spacing);
    let mut search = Search::new(&boxed, m, &wall);
    let mut voxels = vec![start];
    for pair in snapped.windows(2) {
        let leg = search.path(boxed.local(pair[0]), boxed.local(pair[1]));
        // Lumen voxels, all in the volume.
        voxels.extend(leg.into_iter().skip(1).filter_map(|l| boxed.global(l)));
    }
    let narrowest = voxels
        .iter()
        .map(|&v| (f64::from(wall[boxed.local(v)]).sqrt(), v))
        .min_by(|a, b| a.0.total_cmp(&b.0))
        .map(|(d, v)| (d, volume.voxel_to_world().transform_point3(as_dvec(v))))
        .unwrap_or((0.0, points[0]));

    // Smoothed in index space (an affine map commutes with averaging), then checked.
    let raw: Vec<DVec3> = voxels.iter().map(|&v| as_dvec(v)).collect();
    let mut smooth = raw.clone();
    if let Some(first) = smooth.first_mut() {
        *first = eye;
    }
    let last = index[index.len() - 1];
    let last_in = iso.class(volume.sample(last.as_vec3())) == class;
    let ends = smooth.len();
    if last_in && ends > 1 {
        smooth[ends - 1] = last;
    }
    for _ in 0..SMOOTHING_PASSES {
        let prev = smooth.clone();
        for i in 1..ends.saturating_sub(1) {
            smooth[i] = (prev[i - 1] + prev[i] * 2.0 + prev[i + 1]) * 0.25;
        }
    }
    for (s, r) in smooth.iter_mut().zip(&raw).skip(1) {
        if iso.class(volume.sample(s.as_vec3())) != class {
            *s = *r;
        }
    }
    if ends == 1 && last_in && last != eye {
        smooth.push(last);
    }
    let to_world = volume.voxel_to_world();
    let moved = index
        .iter()
        .zip(&snapped)
        .map(|(&q, &v)| (m * (as_dvec(v) - q)).length())
        .collect();
    let mut way: Vec<DVec3> = smooth
        .iter()
        .map(|&p| to_world.transform_point3(p))
        .collect();
    // The given ends exactly, not through the affine and back.
    way[0] = points[0];
    if last_in && way.len() > 1 {
        let n = way.len();
        way[n - 1] = points[points.len() - 1];
    }
    Ok(Centreline {
        points: way,
        class,
        lumen_voxels: lumen.count,
        narrowest,
        moved,
    })
}

fn as_dvec(v: [usize; 3]) -> DVec3 {
    DVec3::new(v[0] as f64, v[1] as f64, v[2] as f64)
}

/// The voxel nearest (in mm) to index point `q` within [`SNAP_VOXELS`] along each axis for
/// which `keep` holds.
fn nearest(
    dims: [usize; 3],
    m: DMat3,
    q: DVec3,
    keep: &dyn Fn([usize; 3]) -> bool,
) -> Option<[usize; 3]> {
    let r = SNAP_VOXELS as f64;
    let span = |a: usize| {
        let lo = (q[a] - r).ceil().max(0.0) as usize;
        let hi = ((q[a] + r).floor() as usize).min(dims[a] - 1);
        lo..=hi
    };
    let mut best: Option<(f64, [usize; 3])> = None;
    for k in span(2) {
        for j in span(1) {
            for i in span(0) {
                let v = [i, j, k];
                let d = (m * (as_dvec(v) - q)).length_squared();
                if best.is_none_or(|b| d < b.0) && keep(v) {
                    best = Some((d, v));
                }
            }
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

/// Shortest ways through the lumen's box, each step into a voxel costing its length over
/// the voxel's squared distance from the wall.
struct Search<'a> {
    /// Per box voxel: its squared distance from the wall (0 outside the lumen: not entered).
    wall: &'a [f32],
    /// The squared distance taken for a lumen with no wall in its box (the whole volume): a
    /// box's diagonal, so that the way is the shortest.
    far: f32,
    /// The 26 steps: the offset in the box, and their length in mm.
    steps: Vec<(isize, f32)>,
    cost: Vec<f32>,
    from: Vec<u8>,
}

impl<'a> Search<'a> {
    fn new(boxed: &Boxed, m: DMat3, wall: &'a [f32]) -> Search<'a> {
        let [nx, ny, _] = boxed.dims.map(|n| n as isize);
        let mut steps = Vec::new();
        for dz in -1isize..=1 {
            for dy in -1isize..=1 {
                for dx in -1isize..=1 {
                    if (dx, dy, dz) != (0, 0, 0) {
                        let mm = (m * DVec3::new(dx as f64, dy as f64, dz as f64)).length();
                        steps.push((dx + nx * (dy + ny * dz), mm as f32));
                    }
                }
            }
        }
        Search {
            wall,
            far: (m * as_dvec(boxed.dims)).length_squared().max(1e-12) as f32,
            steps,
            cost: vec![f32::INFINITY; wall.len()],
            from: vec![u8::MAX; wall.len()],
        }
    }

    /// The cost of a mm in box voxel `l` of the lumen.
    fn weight(&self, l: usize) -> f32 {
        1.0 / self.wall[l].min(self.far)
    }

    /// The cheapest way from box voxel `a` to `b` (both in the lumen), `a` first.
    fn path(&mut self, a: usize, b: usize) -> Vec<usize> {
        self.cost.fill(f32::INFINITY);
        self.from.fill(u8::MAX);
        let mut heap = BinaryHeap::new();
        self.cost[a] = 0.0;
        // Box indices fit in a u32 (at most MAX_BOX_VOXELS).
        heap.push(Reverse((0u32, a as u32)));
        while let Some(Reverse((bits, l))) = heap.pop() {
            let (c, l) = (f32::from_bits(bits), l as usize);
            if c > self.cost[l] {
                continue;
            }
            if l == b {
                break;
            }
            let here = self.weight(l);
            for (s, &(off, mm)) in self.steps.iter().enumerate() {
                // A lumen voxel's neighbours are all in the box (it has a margin).
                let n = l.wrapping_add_signed(off);
                if self.wall[n] == 0.0 {
                    continue;
                }
                let step = c + mm * 0.5 * (here + self.weight(n));
                if step < self.cost[n] {
                    self.cost[n] = step;
                    self.from[n] = s as u8;
                    // Non-negative floats order as their bits.
                    heap.push(Reverse((step.to_bits(), n as u32)));
                }
            }
        }
        let mut way = vec![b];
        let mut l = b;
        while l != a {
            let s = self.from[l];
            debug_assert_ne!(s, u8::MAX, "the lumen is connected");
            if s == u8::MAX {
                break;
            }
            l = l.wrapping_add_signed(-self.steps[usize::from(s)].0);
            way.push(l);
        }
        way.reverse();
        way
    }
}

#[cfg(test)]
mod tests;
