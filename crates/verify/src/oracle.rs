//! Brute-force oracles, deliberately naive and independent of the code under test: a slab
//! test of every cell instead of a walk, dense sampling plus bisection instead of
//! interpolation, the trilinear interpolant in f64.

use firsthit_core::{Ray, glam::Vec3};

/// Whether a direction component counts as parallel: zero of either sign, or so small that
/// its f32 inverse overflows (the renderer's convention).
pub fn parallel(d: f32) -> bool {
    !(1.0 / d).is_finite()
}

/// The parameter interval of `ray` inside the closed box (half-open along parallel axes), by a slab test written
/// independently of `Aabb::clip` (in f64), clipped to the ray's own interval. May be empty or
/// a point (`t0 >= t1`); `None` when the ray misses.
pub fn slab(ray: &Ray, lo: Vec3, hi: Vec3) -> Option<(f64, f64)> {
    let (mut t0, mut t1) = (f64::from(ray.t_min), f64::from(ray.t_max));
    for a in 0..3 {
        let o = f64::from(ray.origin[a]);
        let d = f64::from(ray.dir[a]);
        let (l, h) = (f64::from(lo[a]), f64::from(hi[a]));
        if parallel(ray.dir[a]) {
            if o < l || o >= h {
                return None;
            }
        } else {
            let (ta, tb) = ((l - o) / d, (h - o) / d);
            t0 = t0.max(ta.min(tb));
            t1 = t1.min(ta.max(tb));
        }
    }
    (t0 <= t1).then_some((t0, t1))
}

/// Every cell of the box `lo..hi` (cell indices) that `ray` touches, with its interval,
/// sorted by entry.
///
/// A ray lying in a cell face (a parallel direction component and an integer origin
/// coordinate) touches both cells beside the face along its whole length; the convention,
/// checked here, is that it belongs to the cell on the face's upper side only: along
/// parallel axes `slab` is half-open.
pub fn brute_force_cells(ray: &Ray, lo: [u32; 3], hi: [u32; 3]) -> Vec<([u32; 3], f64, f64)> {
    let mut out = Vec::new();
    for k in lo[2]..hi[2] {
        for j in lo[1]..hi[1] {
            for i in lo[0]..hi[0] {
                let c = Vec3::new(i as f32, j as f32, k as f32);
                if let Some((t0, t1)) = slab(ray, c, c + Vec3::ONE) {
                    out.push(([i, j, k], t0, t1));
                }
            }
        }
    }
    out.sort_by(|a, b| a.1.total_cmp(&b.1));
    out
}

/// The roots of `f` on `[a, b]`: sign changes of `f - 0` found by sampling `n` intervals, each
/// refined by 60 bisections. A root is where `f` goes from `< 0` to `>= 0` or back.
pub fn roots(f: impl Fn(f64) -> f64, a: f64, b: f64, n: usize) -> Vec<f64> {
    let mut out = Vec::new();
    let step = (b - a) / n as f64;
    let mut x0 = a;
    let mut f0 = f(a);
    for i in 1..=n {
        let x1 = if i == n { b } else { a + step * i as f64 };
        let f1 = f(x1);
        if (f0 < 0.0) != (f1 < 0.0) {
            let (mut lo, mut hi) = (x0, x1);
            let neg_lo = f0 < 0.0;
            for _ in 0..60 {
                let m = 0.5 * (lo + hi);
                if (f(m) < 0.0) == neg_lo {
                    lo = m;
                } else {
                    hi = m;
                }
            }
            out.push(0.5 * (lo + hi));
        }
        x0 = x1;
        f0 = f1;
    }
    out
}

/// The trilinear interpolant in f64, corner order as `firsthit_core::trilinear`.
pub fn trilinear64(c: &[f32; 8], p: [f64; 3]) -> f64 {
    let c = c.map(f64::from);
    let [x, y, z] = p;
    let x00 = c[0] + (c[1] - c[0]) * x;
    let x10 = c[2] + (c[3] - c[2]) * x;
    let x01 = c[4] + (c[5] - c[4]) * x;
    let x11 = c[6] + (c[7] - c[6]) * x;
    let y0 = x00 + (x10 - x00) * y;
    let y1 = x01 + (x11 - x01) * y;
    y0 + (y1 - y0) * z
}

/// Quantile `q` in `[0, 1]` of `v` (sorted in place).
pub fn quantile(v: &mut [f64], q: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    if v.is_empty() {
        return f64::NAN;
    }
    v[((v.len() - 1) as f64 * q).round() as usize]
}
