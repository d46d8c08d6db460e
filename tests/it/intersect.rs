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

/// A segment through a random trilinear cell, the thresholds, and the one the ray must
/// cross: the segment's ends lie in different classes, so the fast method must bracket.
#[derive(Debug, Clone)]
struct Case {
    seg: Segment,
    iso: Vec<f32>,
    /// The threshold the exit lies beyond.
    theta: f32,
}

fn bracketed_case() -> impl Strategy<Value = Case> {
    // How the thresholds sit: 0 strictly between the end values; 1 exactly on the entry
    // value; 2 exactly on the exit value; 3 a second threshold on the entry's far side.
    (
        prop::array::uniform8(-1.0f32..1.0),
        cell_point(),
        cell_point(),
        0.02f32..0.98,
        0u8..4,
        0.1f32..3.0,
    )
        .prop_filter_map(
            "ends in different classes",
            |(corners, entry, exit, u, mode, w)| {
                let seg = Segment {
                    corners,
                    entry,
                    exit,
                };
                let (v0, v1) = (seg.value(0.0), seg.value(1.0));
                if (v1 - v0).abs() <= 1e-3 || (entry - exit).length() <= 1e-3 {
                    return None;
                }
                let between = v0 + (v1 - v0) * u;
                let (theta, iso) = match mode {
                    // On the entry value, the entry is in the class above: only a fall leaves it.
                    1 if v1 < v0 => (v0, vec![v0]),
                    // On the exit value, the exit is in the class above: only a rise reaches it.
                    2 if v1 > v0 => (v1, vec![v1]),
                    3 => (between, vec![between, v0 - (between - v0) * w]),
                    _ => (between, vec![between]),
                };
                let set = IsoSet::new(&iso).ok()?;
                (set.class(v0) != set.class(v1)).then_some(Case { seg, iso, theta })
            },
        )
}

/// How far (in cells) the method's answer is from the true crossings of the threshold it
/// must cross: (to the nearest, to the first, how many there are).
fn error<I: Intersector>(method: &I, case: &Case) -> Result<(f64, f64, usize), TestCaseError> {
    let seg = &case.seg;
    let iso = IsoSet::new(&case.iso).map_err(|e| TestCaseError::fail(e.to_string()))?;
    let class = iso.class(seg.value(0.0));
    let hit = method.first_crossing(seg, &iso, class).ok_or_else(|| {
        TestCaseError::fail("no crossing although the ends are in different classes")
    })?;
    prop_assert!(
        (0.0..=1.0).contains(&hit.s),
        "s = {} is off the segment",
        hit.s
    );
    let index = iso
        .values()
        .iter()
        .position(|&t| t == case.theta)
        .ok_or_else(|| TestCaseError::fail("theta"))?;
    prop_assert_eq!(usize::from(hit.iso), index, "crossed the wrong threshold");
    let (e, x) = (seg.entry.as_dvec3(), seg.exit.as_dvec3());
    let theta = f64::from(case.theta);
    // f >= 0 beyond the threshold (the class above holds the threshold itself).
    let f = |s: f64| trilinear64(&seg.corners, (e + (x - e) * s).to_array()) - theta;
    let rs = roots(f, 0.0, 1.0, 4000);
    // A threshold placed on an end value (in f32) crosses there: the f64 oracle may see it a
    // rounding error to either side, so an end within 1e-6 of the threshold is a crossing.
    let mut rs = rs;
    if f(0.0).abs() < 1e-6 {
        rs.insert(0, 0.0);
    }
    if f(1.0).abs() < 1e-6 {
        rs.push(1.0);
    }
    prop_assert!(!rs.is_empty(), "the oracle found no crossing");
    let len = (x - e).length();
    let s = f64::from(hit.s);
    let nearest = rs
        .iter()
        .map(|r| (r - s).abs())
        .fold(f64::INFINITY, f64::min);
    Ok((nearest * len, (rs[0] - s).abs() * len, rs.len()))
}

/// The k-interpolation answer must be within this many cells of a true crossing.
const LARGE_K: u8 = 32;
const LARGE_K_TOLERANCE: f64 = 1e-3;

#[derive(Default)]
struct Tally {
    /// Errors to the nearest crossing for k = 1, 2, 4.
    by_k: [Vec<f64>; 3],
    /// Segments with more than one crossing, and how many of those the large-k answer
    /// converged to a later one than the first.
    multiple: usize,
    not_first: usize,
}

fn run<I: Intersector>(large: &I, cases: u32, tally: Option<&Mutex<Tally>>) -> Result<(), String> {
    let mut runner = TestRunner::new(config(cases));
    runner
        .run(&bracketed_case(), |case| {
            let (err, to_first, count) = error(large, &case)?;
            prop_assert!(
                err < LARGE_K_TOLERANCE,
                "error {err} cell with the large-k method"
            );
            // No number of interpolations breaks the bracket.
            let (err255, _, _) = error(&Fast::new(255), &case)?;
            prop_assert!(
                err255 < LARGE_K_TOLERANCE,
                "error {err255} cell with k = 255"
            );
            if let Some(tally) = tally {
                let mut t = tally.lock().map_err(|_| TestCaseError::fail("poisoned"))?;
                for (slot, k) in t.by_k.iter_mut().zip([1, 2, 4]) {
                    slot.push(error(&Fast::new(k), &case)?.0);
                }
                if count > 1 {
                    t.multiple += 1;
                    t.not_first += usize::from(to_first > LARGE_K_TOLERANCE);
                }
            }
            Ok(())
        })
        .map_err(|e| e.to_string())
}

#[test]
fn fast_intersection_error_shrinks_with_k_and_reaches_a_thousandth_of_a_cell() {
    let cases = 4000;
    let tally = Mutex::new(Tally::default());
    if let Err(e) = run(&Fast::new(LARGE_K), cases, Some(&tally)) {
        panic!("{e}");
    }
    let mut tally = tally.into_inner().unwrap_or_else(|e| e.into_inner());
    let mut rows = Vec::new();
    for (k, e) in [1, 2, 4].iter().zip(tally.by_k.iter_mut()) {
        let (median, p99, max) = (quantile(e, 0.5), quantile(e, 0.99), quantile(e, 1.0));
        eprintln!(
            "fast k={k}: error median {median:.2e}, p99 {p99:.2e}, max {max:.2e} cell over {} segments",
            e.len()
        );
        rows.push((median, p99));
    }
    eprintln!(
        "fast k={LARGE_K}: every error < {LARGE_K_TOLERANCE} cell; {} of {cases} segments cross more than once, in {} of them the answer is a later crossing than the first",
        tally.multiple, tally.not_first
    );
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

/// Answers whichever end of the segment lies closer in value to the threshold.
struct NearestEnd;
impl Intersector for NearestEnd {
    fn first_crossing(&self, seg: &Segment, iso: &IsoSet, class: u8) -> Option<Crossing> {
        let c = Fast::default().first_crossing(seg, iso, class)?;
        let theta = iso.values()[usize::from(c.iso)];
        let s = if (seg.value(0.0) - theta).abs() < (seg.value(1.0) - theta).abs() {
            0.0
        } else {
            1.0
        };
        Some(Crossing { s, ..c })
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
        run(&NearestEnd, 1000, None).is_err(),
        "a method answering the nearer end passed"
    );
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
