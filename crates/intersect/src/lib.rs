//! Ray/iso-surface intersection inside one cell.
//!
//! A renderer hands an [`Intersector`] the path a ray takes through one cell (its corner
//! values and the entry and exit points in the cell's local frame) and the class the ray is
//! in; the intersector says where, as a fraction of that path, the interpolated value first
//! leaves the class, and which threshold it crosses. It knows nothing of volumes, walks or
//! images. Methods differ in accuracy and cost (paper, section 2.4):
//!
//! * [`Fast`]: values at the entry and the exit, then `k` linear interpolations (the paper's
//!   method; `k = 2` by default). It sees a crossing only when the exit lies in another class
//!   than the entry, so a surface the ray enters and leaves inside one cell is missed, and
//!   where the interpolant crosses three times in a cell it may settle on a later crossing.
//! * [`Exact`]: the first root of the cubic the trilinear interpolant becomes along the ray
//!   (Parker et al. 1998, Marmitt et al. 2004): the cubic is split at its extrema into
//!   monotone pieces and the first piece that leaves the class is bisected. It finds
//!   surfaces the ray enters and leaves inside one cell.
//! * [`Trivial`]: the cell's centre (its nearest point on the ray) in any boundary cell, one
//!   whose corners do not all lie in the ray's class: the paper's example of visible error.

#![deny(missing_docs)]

use firsthit_core::{Class, IsoSet, glam::Vec3, trilinear};

/// The path of a ray through one cell, in the cell's local frame (`[0, 1]^3`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Segment {
    /// Corner values in [`firsthit_core::trilinear`] order.
    pub corners: [f32; 8],
    /// Where the ray enters the cell.
    pub entry: Vec3,
    /// Where it leaves the cell (or stops inside it).
    pub exit: Vec3,
}

impl Segment {
    /// The point at fraction `s` of the way from entry to exit.
    #[inline(always)]
    pub fn point(&self, s: f32) -> Vec3 {
        self.entry + (self.exit - self.entry) * s
    }
    /// The interpolated value at fraction `s`.
    #[inline(always)]
    pub fn value(&self, s: f32) -> f32 {
        trilinear(&self.corners, self.point(s))
    }
}

/// Where a ray first leaves its class inside a segment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Crossing {
    /// Fraction of the segment, in `[0, 1]`.
    pub s: f32,
    /// Index of the threshold crossed, into [`IsoSet::values`].
    pub iso: u8,
}

/// The crossing at `s = 0` when the entry value's class `entry` is not the ray's `class` (the
/// convention every method shares: the segment is crossed where it starts).
#[inline]
fn crossed_at_entry(entry: Class, iso: &IsoSet, class: Class) -> Option<Crossing> {
    (entry != class).then(|| Crossing {
        s: 0.0,
        iso: iso.boundary(class, entry) as u8,
    })
}

/// The intersection stage's seam.
pub trait Intersector {
    /// Where the interpolated value along `seg` first leaves class `class` of `iso`, if it
    /// does. A segment whose entry already lies outside `class` is crossed at `s = 0`.
    fn first_crossing(&self, seg: &Segment, iso: &IsoSet, class: Class) -> Option<Crossing>;

    /// Whether every crossing this method reports lies at a point of the segment where the
    /// interpolant really is outside the class (true of [`Fast`], which crosses only where an
    /// end's value is beyond, and [`Exact`]; not of [`Trivial`], which crosses anywhere in a
    /// boundary cell). Early scan-line termination relies on it.
    fn crosses_only_beyond(&self) -> bool {
        false
    }
}

/// The least and greatest value of the trilinear interpolant along `seg` (the cubic's values
/// at the ends and at its extrema inside), in f64.
pub fn segment_range(seg: &Segment) -> (f64, f64) {
    let c = cubic(seg);
    let (ext, n) = extrema(&c);
    let (mut lo, mut hi) = {
        let (a, b) = (eval(&c, 0.0), eval(&c, 1.0));
        (a.min(b), a.max(b))
    };
    for &s in &ext[..n] {
        let v = eval(&c, s);
        lo = lo.min(v);
        hi = hi.max(v);
    }
    (lo, hi)
}

/// The paper's fast intersection: linear interpolation between the values at the entry and
/// the exit, repeated `k` times on the bracketing sub-interval (regula falsi).
///
/// For `k <= 2` this is exactly the paper's method. From the third interpolation on, an
/// endpoint kept twice in a row has its residual halved (the Illinois rule), which leaves
/// the method a linear-interpolation refinement but stops plain regula falsi's one-sided
/// stall, so the error keeps shrinking as `k` grows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Fast {
    k: u8,
}

impl Fast {
    /// The method with `k >= 1` interpolations.
    pub fn new(k: u8) -> Self {
        assert!(
            k >= 1,
            "the fast intersection needs at least one interpolation"
        );
        Fast { k }
    }
    /// How many interpolations it performs.
    pub fn k(&self) -> u8 {
        self.k
    }
}

impl Default for Fast {
    fn default() -> Self {
        Fast::new(2)
    }
}

impl Intersector for Fast {
    fn crosses_only_beyond(&self) -> bool {
        true
    }
    #[inline]
    fn first_crossing(&self, seg: &Segment, iso: &IsoSet, class: Class) -> Option<Crossing> {
        let v0 = seg.value(0.0);
        if let Some(at_entry) = crossed_at_entry(iso.class(v0), iso, class) {
            return Some(at_entry);
        }
        let v1 = seg.value(1.0);
        let c1 = iso.class(v1);
        if c1 == class {
            return None;
        }
        let index = iso.boundary(class, c1);
        let theta = iso.values()[index];
        // g < 0 inside the class, g >= 0 beyond it, so every bracket [a, b] keeps
        // g(a) < 0 <= g(b). A value exactly on the threshold belongs to the class above: going
        // up it is beyond (g = 0), going down it is still inside (g < 0).
        let sign = if c1 > class { 1.0 } else { -1.0 };
        let g = |v: f32| {
            let d = (v - theta) * sign;
            if sign < 0.0 && d == 0.0 {
                -f32::MIN_POSITIVE
            } else {
                d
            }
        };
        let (mut a, mut ga) = (0.0f32, g(v0));
        let (mut b, mut gb) = (1.0f32, g(v1));
        // A NaN value (a masked voxel, or infinities that cancel in the interpolation) counts
        // as below every threshold (`IsoSet::class`), so an end can be NaN here: the first
        // ratio is then NaN, and the crossing is the bracket's start.
        debug_assert!(
            ga < 0.0 && gb >= 0.0 || ga.is_nan() || gb.is_nan(),
            "bracket {ga} {gb}"
        );
        let mut s = a;
        let mut kept = 0i8; // +1: `a` kept last time, -1: `b` kept
        for n in 0..self.k {
            let ratio = ga / (ga - gb);
            // In [0, 1] while the bracket holds; a residual halved to zero makes it NaN, and
            // then the bracket is as tight as f32 allows.
            if !(0.0..=1.0).contains(&ratio) {
                break;
            }
            s = (a + (b - a) * ratio).clamp(a, b);
            if n + 1 == self.k {
                break;
            }
            let gs = g(seg.value(s));
            if gs == 0.0 {
                break; // exactly on the threshold: the crossing itself
            }
            if gs < 0.0 {
                a = s;
                ga = gs;
                if kept == -1 {
                    gb *= 0.5;
                }
                kept = -1;
            } else {
                b = s;
                gb = gs;
                if kept == 1 {
                    ga *= 0.5;
                }
                kept = 1;
            }
        }
        Some(Crossing {
            s,
            iso: index as u8,
        })
    }
}

/// The paper's "trivial" intersection: in a boundary cell (a corner outside the ray's
/// class) the hit is the cell's centre, taken as the point of the segment nearest to it. A
/// segment whose entry lies outside the class is crossed at `s = 0`, as by every method.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Trivial;

impl Intersector for Trivial {
    #[inline]
    fn first_crossing(&self, seg: &Segment, iso: &IsoSet, class: Class) -> Option<Crossing> {
        if let Some(at_entry) = crossed_at_entry(iso.class(seg.value(0.0)), iso, class) {
            return Some(at_entry);
        }
        let (above, below) = seg.corners.iter().fold((false, false), |(a, b), &v| {
            let c = iso.class(v);
            (a || c > class, b || c < class)
        });
        if !(above || below) {
            return None;
        }
        let d = seg.exit - seg.entry;
        let len2 = d.length_squared();
        let s = if len2 > 0.0 {
            ((Vec3::splat(0.5) - seg.entry).dot(d) / len2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let index = if above {
            class as usize
        } else {
            class as usize - 1
        };
        Some(Crossing {
            s,
            iso: index as u8,
        })
    }
}

/// The exact intersection: the first point of the segment where the trilinear interpolant,
/// a cubic in the segment's parameter, leaves the ray's class. The cubic's coefficients are
/// formed in f64; its extrema (the roots of the derivative) split `[0, 1]` into monotone
/// pieces, and the first piece whose end lies beyond a threshold is bisected (in f64) to
/// below f32's resolution of the segment. A value on a threshold belongs to the class above (as [`IsoSet::class`] says):
/// going up, touching the threshold leaves the class; going down, only passing below it does.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Exact;

/// The cubic `c[0] + c[1] s + c[2] s^2 + c[3] s^3` the trilinear interpolant of `seg`'s
/// corners is along the segment.
fn cubic(seg: &Segment) -> [f64; 4] {
    let e = seg.entry.as_dvec3();
    let d = (seg.exit - seg.entry).as_dvec3();
    let mut out = [0.0f64; 4];
    for (i, &v) in seg.corners.iter().enumerate() {
        // The corner's weight is the product over axes of (x or 1 - x), each linear in s.
        let mut p = [f64::from(v), 0.0, 0.0, 0.0];
        for a in 0..3 {
            let (c0, c1) = if (i >> a) & 1 == 1 {
                (e[a], d[a])
            } else {
                (1.0 - e[a], -d[a])
            };
            let mut q = [0.0f64; 4];
            for k in 0..3 {
                q[k] += p[k] * c0;
                q[k + 1] += p[k] * c1;
            }
            q[3] += p[3] * c0;
            p = q;
        }
        for k in 0..4 {
            out[k] += p[k];
        }
    }
    out
}

fn eval(c: &[f64; 4], s: f64) -> f64 {
    ((c[3] * s + c[2]) * s + c[1]) * s + c[0]
}

/// The roots of the cubic's derivative inside `(0, 1)`, ascending.
fn extrema(c: &[f64; 4]) -> ([f64; 2], usize) {
    let (a, b, k) = (3.0 * c[3], 2.0 * c[2], c[1]);
    let mut r = [0.0f64; 2];
    let mut n = 0;
    let mut push = |x: f64| {
        if x > 0.0 && x < 1.0 && x.is_finite() {
            r[n] = x;
            n += 1;
        }
    };
    let scale = a.abs().max(b.abs()).max(k.abs());
    if scale == 0.0 || !scale.is_finite() {
        return (r, 0);
    }
    if a.abs() <= 1e-12 * scale {
        push(-k / b);
    } else {
        let disc = b * b - 4.0 * a * k;
        if disc >= 0.0 {
            // The stable pair of quadratic roots.
            let q = -0.5 * (b + b.signum() * disc.sqrt());
            if q != 0.0 {
                push(q / a);
                push(k / q);
            } else {
                push(0.0);
            }
        }
    }
    if n == 2 && r[0] > r[1] {
        r.swap(0, 1);
    }
    (r, n)
}

impl Intersector for Exact {
    fn crosses_only_beyond(&self) -> bool {
        true
    }
    fn first_crossing(&self, seg: &Segment, iso: &IsoSet, class: Class) -> Option<Crossing> {
        if let Some(at_entry) = crossed_at_entry(iso.class(seg.value(0.0)), iso, class) {
            return Some(at_entry);
        }
        let t = iso.values();
        let upper = t.get(class as usize).map(|&v| f64::from(v));
        let lower = (class > 0).then(|| f64::from(t[class as usize - 1]));
        let c = cubic(seg);
        let (ext, n) = extrema(&c);
        let mut knots = [0.0f64; 4];
        knots[1..=n].copy_from_slice(&ext[..n]);
        knots[n + 1] = 1.0;
        for w in knots[..n + 2].windows(2) {
            let (p, q) = (w[0], w[1]);
            let fq = eval(&c, q);
            // Monotone on [p, q], starting inside the class: it leaves at most one way.
            let (theta, up) = match (upper, lower) {
                (Some(u), _) if fq >= u => (u, true),
                (_, Some(l)) if fq < l => (l, false),
                _ => continue,
            };
            // Newton's method on the monotone piece, safeguarded by the bracket: `a` stays
            // inside the class, `b` beyond it, and a step leaving the bracket bisects
            // instead. Ends below f32's resolution of the segment parameter (the answer is an
            // f32), at the first point known to lie beyond.
            let beyond = |v: f64| if up { v >= theta } else { v < theta };
            let (mut a, mut b) = (p, q);
            let mut x = 0.5 * (a + b);
            for _ in 0..64 {
                let v = eval(&c, x);
                if beyond(v) {
                    b = x;
                } else {
                    a = x;
                }
                if b - a <= 3e-8 {
                    break;
                }
                let slope = (3.0 * c[3] * x + 2.0 * c[2]) * x + c[1];
                let step = (v - theta) / slope;
                let newton = x - step;
                if step.abs() <= 1e-9 && newton > a && newton <= b {
                    // Converged: the root lies within a hair of `newton`.
                    let past = (newton + 3e-8).min(b);
                    if beyond(eval(&c, past)) {
                        b = past;
                    }
                    break;
                }
                x = if newton > a && newton < b {
                    newton
                } else {
                    0.5 * (a + b)
                };
            }
            let index = if up {
                class as usize
            } else {
                class as usize - 1
            };
            return Some(Crossing {
                s: b as f32,
                iso: index as u8,
            });
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ramp_x() -> [f32; 8] {
        // value = x
        [0.0, 1.0, 0.0, 1.0, 0.0, 1.0, 0.0, 1.0]
    }

    #[test]
    fn segment_range_bounds_dense_samples_and_is_attained() {
        // A saddle-ish cell and a diagonal segment: the cubic has interior extrema.
        let corners = [3.0, -2.0, -1.5, 4.0, -2.5, 1.0, 5.0, -3.0];
        let seg = Segment {
            corners,
            entry: Vec3::new(0.05, 0.9, 0.1),
            exit: Vec3::new(0.95, 0.1, 0.8),
        };
        let (lo, hi) = segment_range(&seg);
        let (mut dlo, mut dhi) = (f64::INFINITY, f64::NEG_INFINITY);
        for i in 0..=10_000 {
            let v = f64::from(seg.value(i as f32 / 10_000.0));
            dlo = dlo.min(v);
            dhi = dhi.max(v);
        }
        assert!(
            lo <= dlo + 1e-5 && hi >= dhi - 1e-5,
            "{lo} {hi} vs {dlo} {dhi}"
        );
        assert!(
            dlo - lo < 1e-3 && hi - dhi < 1e-3,
            "{lo} {hi} vs {dlo} {dhi}"
        );
        // An interior extremum, not just the ends.
        let ends = [seg.value(0.0), seg.value(1.0)].map(f64::from);
        assert!(hi > ends[0].max(ends[1]) + 0.01 || lo < ends[0].min(ends[1]) - 0.01);
    }

    #[test]
    fn linear_field_is_found_exactly_with_one_step() {
        let iso = IsoSet::new(&[0.25]).unwrap();
        let seg = Segment {
            corners: ramp_x(),
            entry: Vec3::new(0.0, 0.5, 0.5),
            exit: Vec3::new(1.0, 0.5, 0.5),
        };
        let hit = Fast::new(1).first_crossing(&seg, &iso, 0).unwrap();
        assert_eq!(hit, Crossing { s: 0.25, iso: 0 });
    }

    #[test]
    fn leaving_downwards_crosses_the_lower_threshold() {
        let iso = IsoSet::new(&[0.25, 0.9]).unwrap();
        let seg = Segment {
            corners: ramp_x(),
            entry: Vec3::new(0.5, 0.0, 0.0),
            exit: Vec3::new(0.0, 1.0, 0.0),
        };
        let hit = Fast::default().first_crossing(&seg, &iso, 1).unwrap();
        assert_eq!(hit.iso, 0);
        assert!((seg.point(hit.s).x - 0.25).abs() < 1e-6);
    }

    #[test]
    fn many_interpolations_never_break_the_bracket() {
        // Regression (review): with an interpolation landing exactly on the root, Illinois
        // halving drove a residual to -0.0, the ratio to NaN, and clamp panicked.
        let iso = IsoSet::new(&[0.25]).unwrap();
        let seg = Segment {
            corners: ramp_x(),
            entry: Vec3::new(0.0, 0.5, 0.5),
            exit: Vec3::new(1.0, 0.5, 0.5),
        };
        for k in [3, 64, 160, 200, 255] {
            let hit = Fast::new(k).first_crossing(&seg, &iso, 0).unwrap();
            assert!((hit.s - 0.25).abs() < 1e-6, "k = {k}: s = {}", hit.s);
        }
        let zero = IsoSet::new(&[0.0]).unwrap();
        let tiny = Segment {
            corners: [-1e-30, 1.0, -1e-30, 1.0, -1e-30, 1.0, -1e-30, 1.0],
            ..seg
        };
        for k in [64, 255] {
            let hit = Fast::new(k).first_crossing(&tiny, &zero, 0).unwrap();
            assert!((0.0..=1e-6).contains(&hit.s), "k = {k}: s = {}", hit.s);
        }
    }

    #[test]
    fn staying_in_the_class_is_no_hit_and_starting_outside_is_a_hit_at_entry() {
        let iso = IsoSet::new(&[2.0]).unwrap();
        let seg = Segment {
            corners: ramp_x(),
            entry: Vec3::ZERO,
            exit: Vec3::ONE,
        };
        assert_eq!(Fast::default().first_crossing(&seg, &iso, 0), None);
        assert_eq!(
            Fast::default().first_crossing(&seg, &iso, 1),
            Some(Crossing { s: 0.0, iso: 0 })
        );
    }
}
