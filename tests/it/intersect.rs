//! The fast intersection against the true crossing of the trilinear interpolant, found by
//! dense sampling and bisection.

use firsthit_core::{IsoSet, glam::Vec3};
use firsthit_intersect::{Crossing, Fast, Intersector, Segment};
use firsthit_tests::{config, quantile, roots, trilinear64};
use proptest::prelude::*;
use proptest::test_runner::{TestCaseError, TestRunner};
use std::sync::Mutex;

/// A point of the unit cell: inside it, or on one of its faces (where walks enter and leave).
fn cell_point() -> impl Strategy<Value = Vec3> {
    let inside = prop::array::uniform3(0.0f32..=1.0).prop_map(Vec3::from);
    let on_face = (
        prop::array::uniform3(0.0f32..=1.0),
        0usize..3,
        any::<bool>(),
    )
        .prop_map(|(p, axis, top)| {
            let mut p = Vec3::from(p);
            p[axis] = if top { 1.0 } else { 0.0 };
            p
        });
    prop_oneof![inside, on_face]
}

/// A segment through a random trilinear cell and a threshold strictly between the values at
/// its ends, so the fast method is asked to bracket a crossing.
fn bracketed_case() -> impl Strategy<Value = (Segment, f32)> {
    (
        prop::array::uniform8(-1.0f32..1.0),
        cell_point(),
        cell_point(),
        0.02f32..0.98,
    )
        .prop_filter_map("ends in different classes", |(corners, entry, exit, u)| {
            let seg = Segment {
                corners,
                entry,
                exit,
            };
            let (v0, v1) = (seg.value(0.0), seg.value(1.0));
            ((v1 - v0).abs() > 1e-3 && (entry - exit).length() > 1e-3)
                .then_some((seg, v0 + (v1 - v0) * u))
        })
}

/// Distance (in cells) from the fast method's answer to the nearest true crossing inside
/// the segment, and the answer.
fn error<I: Intersector>(
    method: &I,
    seg: &Segment,
    theta: f32,
) -> Result<(f64, Crossing), TestCaseError> {
    let iso = IsoSet::new(&[theta]).map_err(|e| TestCaseError::fail(e.to_string()))?;
    let class = iso.class(seg.value(0.0));
    let hit = method.first_crossing(seg, &iso, class).ok_or_else(|| {
        TestCaseError::fail("no crossing although the ends are in different classes")
    })?;
    prop_assert!(
        (0.0..=1.0).contains(&hit.s),
        "s = {} is off the segment",
        hit.s
    );
    prop_assert_eq!(hit.iso, 0);
    let (e, x) = (seg.entry.as_dvec3(), seg.exit.as_dvec3());
    let f = |s: f64| trilinear64(&seg.corners, (e + (x - e) * s).to_array()) - f64::from(theta);
    let rs = roots(f, 0.0, 1.0, 4000);
    prop_assert!(!rs.is_empty(), "the oracle found no crossing");
    let len = (x - e).length();
    let nearest = rs
        .iter()
        .map(|r| (r - f64::from(hit.s)).abs())
        .fold(f64::INFINITY, f64::min);
    Ok((nearest * len, hit))
}

/// The k-interpolation answer must be within this many cells of a true crossing.
const LARGE_K: u8 = 32;
const LARGE_K_TOLERANCE: f64 = 1e-3;

fn run<I: Intersector>(
    large: &I,
    cases: u32,
    errors: Option<&Mutex<[Vec<f64>; 3]>>,
) -> Result<(), String> {
    let mut runner = TestRunner::new(config(cases));
    runner
        .run(&bracketed_case(), |(seg, theta)| {
            let (err, _) = error(large, &seg, theta)?;
            prop_assert!(
                err < LARGE_K_TOLERANCE,
                "error {err} cell with the large-k method"
            );
            if let Some(errors) = errors {
                let mut e = errors.lock().map_err(|_| TestCaseError::fail("poisoned"))?;
                for (slot, k) in e.iter_mut().zip([1, 2, 4]) {
                    slot.push(error(&Fast::new(k), &seg, theta)?.0);
                }
            }
            Ok(())
        })
        .map_err(|e| e.to_string())
}

#[test]
fn fast_intersection_error_shrinks_with_k_and_reaches_a_thousandth_of_a_cell() {
    let errors = Mutex::new([Vec::new(), Vec::new(), Vec::new()]);
    if let Err(e) = run(&Fast::new(LARGE_K), 4000, Some(&errors)) {
        panic!("{e}");
    }
    let mut errors = errors.into_inner().unwrap_or_else(|e| e.into_inner());
    let mut rows = Vec::new();
    for (k, e) in [1, 2, 4].iter().zip(errors.iter_mut()) {
        let (median, p99, max) = (quantile(e, 0.5), quantile(e, 0.99), quantile(e, 1.0));
        eprintln!(
            "fast k={k}: error median {median:.2e}, p99 {p99:.2e}, max {max:.2e} cell over {} segments",
            e.len()
        );
        rows.push((median, p99));
    }
    for w in rows.windows(2) {
        assert!(
            w[1].0 < w[0].0 && w[1].1 < w[0].1,
            "error does not shrink with k: {rows:?}"
        );
    }
}

/// Claims to refine but stops after the first interpolation.
struct NeverRefines;
impl Intersector for NeverRefines {
    fn first_crossing(&self, seg: &Segment, iso: &IsoSet, class: u8) -> Option<Crossing> {
        Fast::new(1).first_crossing(seg, iso, class)
    }
}

/// Measures the fraction from the wrong end of the segment.
struct FromTheExit;
impl Intersector for FromTheExit {
    fn first_crossing(&self, seg: &Segment, iso: &IsoSet, class: u8) -> Option<Crossing> {
        Fast::new(LARGE_K)
            .first_crossing(seg, iso, class)
            .map(|c| Crossing { s: 1.0 - c.s, ..c })
    }
}

#[test]
fn the_intersection_property_rejects_planted_bugs() {
    assert!(
        run(&NeverRefines, 1000, None).is_err(),
        "an unrefined method passed"
    );
    assert!(
        run(&FromTheExit, 1000, None).is_err(),
        "a mirrored method passed"
    );
}

#[test]
fn two_thresholds_cross_the_nearer_bound_of_the_start_class() {
    // value = x along a ray from x = 0.9 to x = 0.1, start class between 0.25 and 0.75.
    let ramp = [0.0, 1.0, 0.0, 1.0, 0.0, 1.0, 0.0, 1.0];
    let iso = IsoSet::new(&[0.75, 0.25]).unwrap_or_else(|e| panic!("{e}"));
    let seg = Segment {
        corners: ramp,
        entry: Vec3::new(0.6, 0.5, 0.5),
        exit: Vec3::new(0.1, 0.5, 0.5),
    };
    let hit = Fast::default()
        .first_crossing(&seg, &iso, 1)
        .unwrap_or_else(|| panic!("no hit"));
    assert_eq!(hit.iso, 0);
    assert!((seg.point(hit.s).x - 0.25).abs() < 1e-6);
}
