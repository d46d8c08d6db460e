//! The voxel walk: which cells a ray crosses inside a box of cells, in the order it crosses
//! them, with the parameter interval it spends in each.
//!
//! This is the innermost loop of every renderer, so the trait is small and the iterator is a
//! plain value the compiler can inline. The walk knows nothing of sample values or
//! thresholds; deciding what a cell means is the intersection stage's job.
//!
//! **Invariant the renderers rely on.** Every plane crossing is computed afresh as
//! `(plane - origin) * (1 / dir)`, never accumulated, and the start cell is chosen by the
//! same crossings, so the interval reported for a cell is a function of the ray and the cell
//! alone. A walk started at a macro-cell's entry therefore yields, bit for bit, the spans of
//! positive length that a walk of the whole volume yields inside that macro-cell, which is
//! what lets the cell-based renderer reproduce the reference image exactly.

#![deny(missing_docs)]

use firsthit_core::{Aabb, Ray, floor_i32, glam::Vec3};

/// A box of cells `lo..hi` (half-open per axis) in index space. Cell `c` spans the points
/// `c..=c + 1`, so the box covers the points `lo..=hi`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CellBox {
    /// First cell per axis.
    pub lo: [u32; 3],
    /// One past the last cell per axis.
    pub hi: [u32; 3],
}

impl CellBox {
    /// Cells `lo..hi`; every axis must be non-empty.
    pub fn new(lo: [u32; 3], hi: [u32; 3]) -> Self {
        assert!(
            (0..3).all(|a| lo[a] < hi[a]),
            "empty cell box {lo:?}..{hi:?}"
        );
        assert!(
            hi.iter().all(|&h| h <= 1 << 24),
            "cell box {hi:?} beyond exact f32 range"
        );
        CellBox { lo, hi }
    }

    /// All cells of a volume with `dims` voxels per axis (each at least 2).
    pub fn of_volume(dims: [usize; 3]) -> Self {
        CellBox::new(
            [0; 3],
            [dims[0] as u32 - 1, dims[1] as u32 - 1, dims[2] as u32 - 1],
        )
    }

    /// The box in index space.
    pub fn aabb(&self) -> Aabb {
        let f = |v: [u32; 3]| Vec3::new(v[0] as f32, v[1] as f32, v[2] as f32);
        Aabb::new(f(self.lo), f(self.hi))
    }

    /// Whether cell `c` is in the box.
    pub fn contains(&self, c: [u32; 3]) -> bool {
        (0..3).all(|a| self.lo[a] <= c[a] && c[a] < self.hi[a])
    }
}

/// One cell of a walk and the ray parameters at which the ray enters and leaves it
/// (`t_enter <= t_exit`; equal when the ray only touches an edge or a corner).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CellSpan {
    /// The cell (its lowest corner voxel).
    pub cell: [u32; 3],
    /// Parameter at entry.
    pub t_enter: f32,
    /// Parameter at exit.
    pub t_exit: f32,
}

/// A voxel walk: the traversal stage's seam.
pub trait Traversal {
    /// The iterator a walk returns.
    type Walk: Iterator<Item = CellSpan>;

    /// The cells of `cells` that `ray` crosses within its interval, front to back, as
    /// contiguous spans: the first starts where the ray enters the box (or at `ray.t_min`
    /// inside it), each starts where the previous ends, the last ends where the ray leaves.
    ///
    /// A ray lying in a cell face (zero direction component, integer coordinate) belongs to
    /// the cell on the face's upper side; lying in the box's upper face, it misses the box
    /// (the slab test is half-open there), so boxes that tile space agree on every face.
    /// Consecutive spans are face neighbours: where a ray passes through an edge or a corner
    /// the walk steps one axis at a time, the cells between reported as zero-length spans
    /// (the renderer passes them by); other cells the ray merely touches it may report so
    /// or leave out (`firsthit_verify::walk::cells` checks exactly this).
    fn walk(&self, ray: Ray, cells: CellBox) -> Self::Walk;
}

/// The fast voxel traversal of Amanatides and Woo (1987).
#[derive(Debug, Clone, Copy, Default)]
pub struct AmanatidesWoo;

impl Traversal for AmanatidesWoo {
    type Walk = Walk;
    #[inline]
    fn walk(&self, ray: Ray, cells: CellBox) -> Walk {
        Walk::new(ray, cells)
    }
}

/// The iterator of [`AmanatidesWoo`].
#[derive(Debug, Clone)]
pub struct Walk {
    origin: [f32; 3],
    inv_dir: [f32; 3],
    step: [i32; 3],
    cell: [i32; 3],
    lo: [i32; 3],
    hi: [i32; 3],
    t: f32,
    t_end: f32,
    t_next: [f32; 3],
    done: bool,
}

impl Walk {
    /// Starts a walk of `ray` through `cells`.
    ///
    /// The slab test is [`Aabb::clip_with_inverse`]'s, written out over arrays: the same
    /// operations in the same order, so the same interval, but with every axis a constant
    /// index (a `Vec3` indexed by a run-time axis is a branch per access, and this runs once
    /// per local ray).
    pub fn new(ray: Ray, cells: CellBox) -> Self {
        let lo = cells.lo.map(|v| v as i32);
        let hi = cells.hi.map(|v| v as i32);
        let origin = ray.origin.to_array();
        let dir = ray.dir.to_array();
        let mut walk = Walk {
            origin,
            inv_dir: [0.0; 3],
            step: [0; 3],
            cell: lo,
            lo,
            hi,
            t: 0.0,
            t_end: 0.0,
            t_next: [f32::INFINITY; 3],
            done: true,
        };
        // One set of inverses for the slab test and the walk: the same values either way.
        let inv_dir = dir.map(|d| 1.0 / d);
        let (mut t0, mut t1) = (ray.t_min, ray.t_max);
        // Each axis by a call with a constant index (a loop over the axes compiles to array
        // accesses by a run-time index, kept in memory).
        let box_lo = cells.lo.map(|v| v as f32);
        let box_hi = cells.hi.map(|v| v as f32);
        if !slab_axis(
            origin[0], inv_dir[0], box_lo[0], box_hi[0], &mut t0, &mut t1,
        ) || !slab_axis(
            origin[1], inv_dir[1], box_lo[1], box_hi[1], &mut t0, &mut t1,
        ) || !slab_axis(
            origin[2], inv_dir[2], box_lo[2], box_hi[2], &mut t0, &mut t1,
        ) {
            return walk;
        }
        // Also false for a NaN bound, as the slab test's `t0 < t1`.
        #[allow(clippy::neg_cmp_op_on_partial_ord)]
        if !(t0 < t1) {
            return walk;
        }
        let p = ray.at(t0).to_array();
        let axis = |a: usize, walk: &mut Walk| {
            let d = dir[a];
            let inv = inv_dir[a];
            // Zero of either sign, or so small its inverse overflows: parallel, as in the
            // slab test.
            let step = if !inv.is_finite() {
                0
            } else if d > 0.0 {
                1
            } else {
                -1
            };
            walk.step[a] = step;
            walk.inv_dir[a] = if step == 0 { 0.0 } else { inv };
            let guess = floor_i32(p[a]).clamp(lo[a], hi[a] - 1);
            (walk.cell[a], walk.t_next[a]) =
                start_axis(origin[a], inv, step, guess, (lo[a], hi[a] - 1), t0);
        };
        axis(0, &mut walk);
        axis(1, &mut walk);
        axis(2, &mut walk);
        walk.t = t0;
        walk.t_end = t1;
        walk.done = false;
        walk
    }

    /// The parameter at which the ray leaves the current cell through its face on axis `a`.
    #[inline(always)]
    fn crossing(&self, a: usize) -> f32 {
        exit_crossing(self.cell[a], self.step[a], self.origin[a], self.inv_dir[a])
    }
}

/// One axis of the slab test of [`Walk::new`], narrowing `[t0, t1]` to the slab
/// `min..=max`: false when the ray, parallel to the axis (a zero of either sign, or an inverse
/// that overflows), lies outside it (half-open, as in `Aabb::clip_with_inverse`).
#[inline(always)]
fn slab_axis(o: f32, inv: f32, min: f32, max: f32, t0: &mut f32, t1: &mut f32) -> bool {
    if !inv.is_finite() {
        // Not `o >= min && o < max`: a NaN origin is not outside, as there.
        return !(o < min || o >= max);
    }
    let ta = (min - o) * inv;
    let tb = (max - o) * inv;
    let (near, far) = if ta <= tb { (ta, tb) } else { (tb, ta) };
    if near > *t0 {
        *t0 = near;
    }
    if far < *t1 {
        *t1 = far;
    }
    true
}

/// The parameter at which a ray (origin `o`, inverse direction `inv` on one axis, stepping
/// `step`) leaves cell `cell` on that axis: the one expression every crossing of a walk is
/// computed by, so that walks of nested boxes agree to the bit.
#[inline(always)]
fn exit_crossing(cell: i32, step: i32, o: f32, inv: f32) -> f32 {
    match step {
        0 => f32::INFINITY,
        s => ((cell + i32::from(s > 0)) as f32 - o) * inv,
    }
}

/// The start cell on one axis (of `cells`, inclusive) and the parameter at which the ray
/// leaves it, from a `guess` by `floor(ray.at(t0))`: the cell whose exit crossing is the first
/// one after `t0`, decided by the same plane crossings the walk steps by
/// ([`exit_crossing`]). The guess alone can be a cell off when the origin is far away,
/// which would make a walk started here differ from the walk of an enclosing box.
#[inline(always)]
fn start_axis(o: f32, inv: f32, step: i32, guess: i32, cells: (i32, i32), t0: f32) -> (i32, f32) {
    if step == 0 {
        return (guess, f32::INFINITY);
    }
    let (lo, hi) = cells;
    let cross = |c: i32| exit_crossing(c, step, o, inv);
    let mut cell = guess;
    // Step back while the previous cell is still left only after t0 ...
    loop {
        let prev = cell - step;
        if prev < lo || prev > hi || cross(prev) <= t0 {
            break;
        }
        cell = prev;
    }
    // ... and forward while the current cell is already left by t0.
    let mut t_next = cross(cell);
    while t_next <= t0 {
        let next = cell + step;
        if next < lo || next > hi {
            break;
        }
        cell = next;
        t_next = cross(cell);
    }
    (cell, t_next)
}

impl Iterator for Walk {
    type Item = CellSpan;

    #[inline]
    fn next(&mut self) -> Option<CellSpan> {
        if self.done {
            return None;
        }
        // The face crossed first; ties go to the lowest axis (an edge or corner crossing then
        // yields zero-length spans for the cells merely touched).
        let [tx, ty, tz] = self.t_next;
        let a = if tx <= ty && tx <= tz {
            0
        } else if ty <= tz {
            1
        } else {
            2
        };
        let cell = self.cell.map(|c| c as u32);
        let t_enter = self.t;
        let t_cross = self.t_next[a];
        if t_cross >= self.t_end {
            self.done = true;
            return Some(CellSpan {
                cell,
                t_enter,
                t_exit: self.t_end.max(t_enter),
            });
        }
        let t_exit = t_cross.max(t_enter);
        self.t = t_exit;
        self.cell[a] += self.step[a];
        if self.cell[a] < self.lo[a] || self.cell[a] >= self.hi[a] {
            // Rounding put the box exit a hair after the last plane: the walk is over.
            self.done = true;
        } else {
            self.t_next[a] = self.crossing(a);
        }
        Some(CellSpan {
            cell,
            t_enter,
            t_exit,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cells(ray: Ray, b: CellBox) -> Vec<[u32; 3]> {
        AmanatidesWoo.walk(ray, b).map(|s| s.cell).collect()
    }

    #[test]
    fn axis_parallel_ray_visits_a_row() {
        let b = CellBox::new([0; 3], [4, 2, 2]);
        let r = Ray::from_origin(Vec3::new(-1.0, 0.5, 1.5), Vec3::new(1.0, -0.0, 0.0));
        assert_eq!(
            cells(r, b),
            vec![[0, 0, 1], [1, 0, 1], [2, 0, 1], [3, 0, 1]]
        );
        let back = Ray::from_origin(Vec3::new(9.0, 0.5, 1.5), Vec3::new(-2.0, 0.0, -0.0));
        assert_eq!(
            cells(back, b),
            vec![[3, 0, 1], [2, 0, 1], [1, 0, 1], [0, 0, 1]]
        );
    }

    #[test]
    fn starting_inside_on_a_plane_moving_down() {
        let b = CellBox::new([0; 3], [4, 4, 4]);
        let r = Ray::from_origin(Vec3::new(2.0, 0.5, 0.5), Vec3::new(-1.0, 0.0, 0.0));
        let spans: Vec<_> = AmanatidesWoo.walk(r, b).collect();
        assert_eq!(
            spans[0],
            CellSpan {
                cell: [1, 0, 0],
                t_enter: 0.0,
                t_exit: 1.0
            }
        );
        assert_eq!(spans.len(), 2);
    }

    #[test]
    fn missing_the_box_yields_nothing() {
        let b = CellBox::new([0; 3], [2, 2, 2]);
        let r = Ray::from_origin(Vec3::new(-1.0, 5.0, 0.5), Vec3::X);
        assert!(cells(r, b).is_empty());
    }

    #[test]
    fn the_walk_starts_where_the_boxs_slab_test_does_to_the_bit() {
        // `Walk::new` writes the slab test out; it must stay `Aabb::clip_with_inverse`'s:
        // empty exactly when that misses, else the first span starting at its `t0`. Rays from
        // a hashed stream, their components drawn from values that stress the test: zeros of
        // both signs, subnormals, inverses that overflow, origins on the box's planes.
        let special = [
            0.0, -0.0, 1e-45, -1e-45, 1e-39, -1e-39, 1.0, -1.0, 0.5, 3.0, 7.0, -2.5, 1e7, -1e30,
        ];
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        let next = |state: &mut u64| {
            *state ^= *state << 13;
            *state ^= *state >> 7;
            *state ^= *state << 17;
            *state
        };
        let value = |state: &mut u64, scale: f32| {
            let r = next(state);
            if r % 3 == 0 {
                special[(r >> 8) as usize % special.len()]
            } else {
                ((r >> 16) as u32 as f32 / u32::MAX as f32 - 0.3) * scale
            }
        };
        let (mut walked, mut missed) = (0, 0);
        for _ in 0..200_000 {
            let lo = [1, 0, 2];
            let b = CellBox::new(lo, [4, 3, 9]);
            let origin = Vec3::new(
                value(&mut state, 12.0),
                value(&mut state, 12.0),
                value(&mut state, 12.0),
            );
            let dir = Vec3::new(
                value(&mut state, 2.0),
                value(&mut state, 2.0),
                value(&mut state, 2.0),
            );
            let (t_min, t_max) = match next(&mut state) % 4 {
                0 => (0.0, f32::INFINITY),
                1 => (value(&mut state, 5.0), f32::INFINITY),
                2 => (f32::NEG_INFINITY, value(&mut state, 20.0)),
                _ => (value(&mut state, 3.0), value(&mut state, 30.0)),
            };
            let ray = Ray::new(origin, dir, t_min, t_max);
            let want = b.aabb().clip_with_inverse(&ray, Vec3::ONE / dir);
            let first = Walk::new(ray, b).next();
            match (want, first) {
                (None, None) => missed += 1,
                (Some((t0, _, _)), Some(s)) => {
                    assert_eq!(s.t_enter.to_bits(), t0.to_bits(), "{ray:?}");
                    walked += 1;
                }
                (w, f) => panic!("{ray:?}: slab test {w:?}, walk {f:?}"),
            }
        }
        assert!(walked > 10_000 && missed > 10_000, "{walked} {missed}");
    }
}
