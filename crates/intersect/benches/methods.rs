//! Benchmark (not a test): the cost of one intersection test per method, on segments through
//! random trilinear cells whose ends lie on both sides of the threshold (the boundary cells
//! a renderer hands the intersector), as the paper's section 2.4 compares them.
//!
//!     cargo bench -p firsthit-intersect --bench methods
//!
//! Prints nanoseconds per call (median of 7 rounds) and the ratios to fast:2.

use firsthit_core::{IsoSet, glam::Vec3};
use firsthit_intersect::{Exact, Fast, Intersector, Segment, Trivial};
use std::hint::black_box;
use std::time::Instant;

fn segments(n: usize) -> Vec<Segment> {
    let mut s = 0x9E37_79B9_7F4A_7C15u64;
    let mut next = move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 40) as f32 / (1u64 << 24) as f32
    };
    let mut out = Vec::with_capacity(n);
    while out.len() < n {
        let corners = std::array::from_fn(|_| next() * 2.0 - 1.0);
        let entry = Vec3::new(next(), next(), 0.0);
        let exit = Vec3::new(next(), next(), 1.0);
        let seg = Segment {
            corners,
            entry,
            exit,
        };
        if (seg.value(0.0) < 0.0) != (seg.value(1.0) < 0.0) {
            out.push(seg);
        }
    }
    out
}

fn time<I: Intersector>(method: &I, segs: &[Segment], iso: &IsoSet) -> f64 {
    let mut rounds = Vec::new();
    for _ in 0..7 {
        let start = Instant::now();
        let mut acc = 0.0f32;
        for seg in segs {
            let class = iso.class(seg.value(0.0));
            if let Some(c) = method.first_crossing(black_box(seg), iso, class) {
                acc += c.s;
            }
        }
        black_box(acc);
        rounds.push(start.elapsed().as_secs_f64() * 1e9 / segs.len() as f64);
    }
    rounds.sort_by(f64::total_cmp);
    rounds[3]
}

fn main() {
    let segs = segments(200_000);
    let iso = IsoSet::new(&[0.0]).expect("one threshold");
    let fast2 = time(&Fast::new(2), &segs, &iso);
    println!("boundary-cell segments: {}", segs.len());
    for (name, ns) in [
        ("trivial", time(&Trivial, &segs, &iso)),
        ("fast:1", time(&Fast::new(1), &segs, &iso)),
        ("fast:2", fast2),
        ("fast:4", time(&Fast::new(4), &segs, &iso)),
        ("exact", time(&Exact, &segs, &iso)),
    ] {
        println!(
            "{name:>8}: {ns:7.1} ns per call, {:5.2}x fast:2",
            ns / fast2
        );
    }
}
