//! The fast intersection against the true crossing of the trilinear interpolant, found by
//! dense sampling and bisection.

use firsthit_core::{IsoSet, glam::Vec3};
use firsthit_intersect::{Crossing, Exact, Fast, Intersector, Segment, Trivial};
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
    let cases = firsthit_tests::configured_cases(4000);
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

/// A segment through a random trilinear cell and one or two thresholds drawn from the values
/// the segment passes (so that many segments cross a threshold and come back, entering and
/// leaving on the same side).
fn any_case() -> impl Strategy<Value = (Segment, Vec<f32>)> {
    (
        prop::array::uniform8(-1.0f32..1.0),
        cell_point(),
        cell_point(),
        prop::collection::vec(0.0f32..1.0, 1..=2),
        0u8..3,
    )
        .prop_filter_map(
            "a segment and thresholds",
            |(corners, entry, exit, u, mode)| {
                let seg = Segment {
                    corners,
                    entry,
                    exit,
                };
                if (entry - exit).length() <= 1e-3 {
                    return None;
                }
                let vs: Vec<f32> = (0..=32).map(|i| seg.value(i as f32 / 32.0)).collect();
                let lo = vs.iter().copied().fold(f32::INFINITY, f32::min);
                let hi = vs.iter().copied().fold(f32::NEG_INFINITY, f32::max);
                // Mode 1 and 2: thresholds beyond both ends' values, towards the segment's
                // largest or smallest value, so the ray crosses and comes back.
                let (v0, v1) = (vs[0], vs[32]);
                let (a, b) = match mode {
                    1 if hi > v0.max(v1) + 1e-3 => (v0.max(v1), hi),
                    2 if lo < v0.min(v1) - 1e-3 => (lo, v0.min(v1)),
                    _ => (lo, hi),
                };
                let iso: Vec<f32> = u.iter().map(|t| a + (b - a) * t).collect();
                IsoSet::new(&iso).ok()?;
                Some((seg, iso))
            },
        )
}

/// The first point where the f64 interpolant leaves the entry's class, by dense sampling and
/// bisection; `None` if it never does.
fn first_exit(seg: &Segment, iso: &IsoSet) -> Option<f64> {
    let class = iso.class(seg.value(0.0)) as usize;
    let (e, x) = (seg.entry.as_dvec3(), seg.exit.as_dvec3());
    let f = |s: f64| trilinear64(&seg.corners, (e + (x - e) * s).to_array());
    let t = iso.values();
    let up = t.get(class).and_then(|&u| {
        roots(|s| f(s) - f64::from(u), 0.0, 1.0, 4000)
            .first()
            .copied()
    });
    let down = (class > 0)
        .then(|| {
            roots(|s| f64::from(t[class - 1]) - f(s), 0.0, 1.0, 4000)
                .first()
                .copied()
        })
        .flatten();
    match (up, down) {
        (Some(a), Some(b)) => Some(a.min(b)),
        (a, b) => a.or(b),
    }
}

/// Checks a method that claims to be exact: its crossing within 1e-4 cell of the oracle's
/// first one, or, where the oracle's sampling saw none, a point on a threshold (a grazing
/// touch between two samples). Returns whether the segment left its class and came back.
fn check_exact<I: Intersector>(
    method: &I,
    seg: &Segment,
    iso: &[f32],
) -> Result<bool, TestCaseError> {
    let iso = IsoSet::new(iso).map_err(|e| TestCaseError::fail(e.to_string()))?;
    let class = iso.class(seg.value(0.0));
    let got = method.first_crossing(seg, &iso, class);
    let want = first_exit(seg, &iso);
    let len = f64::from((seg.exit - seg.entry).length());
    let same_side = iso.class(seg.value(1.0)) == class && want.is_some();
    match (got, want) {
        (Some(c), Some(w)) => {
            let err = (f64::from(c.s) - w).abs() * len;
            prop_assert!(
                err < 1e-4,
                "crossing at s {} but the first is at {w}: {err} cell",
                c.s
            );
        }
        (None, Some(w)) => prop_assert!(
            false,
            "no crossing, but the value leaves the class at s {w}"
        ),
        (Some(c), None) => {
            let v = f64::from(seg.value(c.s));
            let near = iso
                .values()
                .iter()
                .any(|&t| (v - f64::from(t)).abs() < 1e-4);
            prop_assert!(
                near,
                "crossing at s {} (value {v}) where the value never leaves",
                c.s
            );
        }
        (None, None) => {}
    }
    Ok(same_side)
}

fn run_exact<I: Intersector>(method: &I, cases: u32) -> Result<usize, String> {
    let mut runner = TestRunner::new(config(cases));
    let same_side = std::sync::atomic::AtomicUsize::new(0);
    runner
        .run(&any_case(), |(seg, iso)| {
            let s = check_exact(method, &seg, &iso)?;
            same_side.fetch_add(usize::from(s), std::sync::atomic::Ordering::Relaxed);
            Ok(())
        })
        .map_err(|e| e.to_string())?;
    Ok(same_side.into_inner())
}

#[test]
fn exact_intersection_finds_the_first_crossing_within_a_ten_thousandth_of_a_cell() {
    let cases = firsthit_tests::configured_cases(4000);
    let same_side = run_exact(&Exact, cases).unwrap_or_else(|e| panic!("{e}"));
    eprintln!(
        "exact: {cases} segments, {same_side} of them leave the class and come back inside the cell"
    );
    assert!(
        same_side > cases as usize / 10,
        "only {same_side} same-side cases"
    );
}

/// Finds the last crossing instead of the first: the exact method on the reversed segment.
struct LastCrossing;
impl Intersector for LastCrossing {
    fn first_crossing(&self, seg: &Segment, iso: &IsoSet, class: u8) -> Option<Crossing> {
        let c0 = iso.class(seg.value(0.0));
        if c0 != class {
            return Exact.first_crossing(seg, iso, class);
        }
        let back = Segment {
            entry: seg.exit,
            exit: seg.entry,
            ..*seg
        };
        let c1 = iso.class(seg.value(1.0));
        Exact
            .first_crossing(&back, iso, c1)
            .filter(|_| c1 != class)
            .map(|c| Crossing { s: 1.0 - c.s, ..c })
            .or_else(|| Exact.first_crossing(seg, iso, class))
    }
}

#[test]
fn the_exact_property_rejects_planted_bugs() {
    // The fast method sees only the ends' classes: it misses same-side crossings.
    assert!(
        run_exact(&Fast::new(64), 2000).is_err(),
        "an end-only method passed"
    );
    assert!(
        run_exact(&LastCrossing, 2000).is_err(),
        "a last-crossing method passed"
    );
}

#[test]
fn trivial_intersection_takes_the_cell_centre_in_boundary_cells() {
    let ramp = [0.0, 1.0, 0.0, 1.0, 0.0, 1.0, 0.0, 1.0]; // value = x
    let iso = IsoSet::new(&[0.9]).unwrap_or_else(|e| panic!("{e}"));
    let seg = Segment {
        corners: ramp,
        entry: Vec3::new(0.0, 0.5, 0.0),
        exit: Vec3::new(0.0, 0.5, 1.0),
    };
    // The segment stays at x = 0 (value 0, below 0.9), but the cell is a boundary cell.
    let hit = Trivial
        .first_crossing(&seg, &iso, 0)
        .unwrap_or_else(|| panic!("no hit"));
    assert_eq!(hit, Crossing { s: 0.5, iso: 0 });
    assert_eq!(Exact.first_crossing(&seg, &iso, 0), None);
    let flat = Segment {
        corners: [0.0; 8],
        ..seg
    };
    assert_eq!(Trivial.first_crossing(&flat, &iso, 0), None);
}
