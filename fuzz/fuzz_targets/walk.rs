//! Any ray, any box: the walk terminates within its bound, stays in the box, and reports
//! contiguous, face-adjacent spans. Never panics.
#![no_main]

use firsthit_core::{Ray, glam::Vec3};
use firsthit_traversal::{AmanatidesWoo, CellBox, Traversal};
use libfuzzer_sys::fuzz_target;

fn f(b: &[u8], i: usize) -> f32 {
    f32::from_le_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]])
}

fuzz_target!(|data: &[u8]| {
    if data.len() < 6 * 4 + 8 + 6 {
        return;
    }
    let origin = Vec3::new(f(data, 0), f(data, 4), f(data, 8));
    let dir = Vec3::new(f(data, 12), f(data, 16), f(data, 20));
    if !origin.is_finite() || !dir.is_finite() || dir == Vec3::ZERO {
        return;
    }
    let (t0, t1) = (f(data, 24), f(data, 28));
    if t0.is_nan() || t1.is_nan() {
        return;
    }
    let lo = [data[32] as u32, data[33] as u32, data[34] as u32];
    let n = [
        1 + data[35] as u32 % 64,
        1 + data[36] as u32 % 64,
        1 + data[37] as u32 % 64,
    ];
    let b = CellBox::new(lo, [lo[0] + n[0], lo[1] + n[1], lo[2] + n[2]]);
    let limit = (n[0] + n[1] + n[2]) as usize + 3;
    let mut prev: Option<firsthit_traversal::CellSpan> = None;
    for (count, s) in AmanatidesWoo
        .walk(Ray::new(origin, dir, t0, t1), b)
        .enumerate()
    {
        assert!(count < limit, "walk longer than its box allows");
        assert!(b.contains(s.cell), "{s:?} outside {b:?}");
        assert!(s.t_enter <= s.t_exit, "{s:?}");
        if let Some(p) = prev {
            assert_eq!(p.t_exit, s.t_enter);
            let steps: u32 = (0..3).map(|a| p.cell[a].abs_diff(s.cell[a])).sum();
            assert_eq!(steps, 1, "{p:?} -> {s:?}");
        }
        prev = Some(s);
    }
});
