//! The fast intersection against the true crossing of the trilinear interpolant, found by
//! dense sampling and bisection.

use firsthit_core::{IsoSet, glam::Vec3};
use firsthit_intersect::{Crossing, Exact, Fast, Intersector, Segment, Trivial};
use firsthit_tests::{config, quantile};
use firsthit_verify::intersect::{bracketed_case, error};
use proptest::prelude::*;
use proptest::test_runner::{TestCaseError, TestRunner};
use std::sync::Mutex;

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
    use firsthit_verify::intersect::bracketed;
    for (name, result) in [
        (
            "answering the nearer end",
            bracketed(&NearestEnd, LARGE_K_TOLERANCE, 1000),
        ),
        (
            "unrefined",
            bracketed(&NeverRefines, LARGE_K_TOLERANCE, 1000),
        ),
        ("mirrored", bracketed(&FromTheExit, LARGE_K_TOLERANCE, 1000)),
    ] {
        let e = result.expect_err(name);
        assert!(e.message.starts_with("Test failed:"), "{name}: {e}");
    }
    // The same check passes the method the test above measures.
    bracketed(&Fast::new(LARGE_K), LARGE_K_TOLERANCE, 1000).unwrap_or_else(|e| panic!("{e}"));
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

fn run_exact<I: Intersector>(method: &I, cases: u32) -> Result<usize, String> {
    firsthit_verify::intersect::exact(method, cases)
        .map(|r| r.exercised)
        .map_err(|e| e.to_string())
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
    let e = run_exact(&Fast::new(64), 2000).expect_err("an end-only method passed");
    assert!(e.starts_with("Test failed:"), "{e}");
    let e = run_exact(&LastCrossing, 2000).expect_err("a last-crossing method passed");
    assert!(e.starts_with("Test failed:"), "{e}");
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

/// Claims to cross only beyond, but crosses in every boundary cell as the trivial method does.
struct ClaimsBeyond;
impl Intersector for ClaimsBeyond {
    fn first_crossing(&self, seg: &Segment, iso: &IsoSet, class: u8) -> Option<Crossing> {
        Trivial.first_crossing(seg, iso, class)
    }
    fn crosses_only_beyond(&self) -> bool {
        true
    }
}

#[test]
fn only_methods_that_cross_where_the_value_leaves_may_claim_it() {
    use firsthit_verify::intersect::only_beyond;
    for (name, report) in [
        ("fast", only_beyond(&Fast::default(), 2000)),
        ("fast 1", only_beyond(&Fast::new(1), 2000)),
        ("exact", only_beyond(&Exact, 2000)),
    ] {
        let r = report.unwrap_or_else(|e| panic!("{name}: {e}"));
        assert!(r.exercised > 500, "{name}: {r:?}");
    }
    // The trivial method makes no claim, so there is nothing to check.
    let r = only_beyond(&Trivial, 2000).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!((r.cases, r.exercised), (0, 0));
    let e = only_beyond(&ClaimsBeyond, 2000).expect_err("a false claim passed");
    assert!(e.message.contains("stays in class"), "{e}");
}

/// Loops on a NaN corner's value as a method bisecting on comparisons might: here it panics,
/// what the check must report (a loop would hang the run instead).
struct PanicsOnNan;
impl Intersector for PanicsOnNan {
    fn first_crossing(&self, seg: &Segment, iso: &IsoSet, class: u8) -> Option<Crossing> {
        assert!(seg.corners.iter().all(|v| !v.is_nan()), "a NaN corner");
        Exact.first_crossing(seg, iso, class)
    }
}

#[test]
fn every_method_takes_nan_and_infinite_corners() {
    use firsthit_verify::intersect::nan_corners;
    for (name, report) in [
        ("fast", nan_corners(&Fast::default(), 3000)),
        ("fast 5", nan_corners(&Fast::new(5), 3000)),
        ("exact", nan_corners(&Exact, 3000)),
        ("trivial", nan_corners(&Trivial, 3000)),
    ] {
        let r = report.unwrap_or_else(|e| panic!("{name}: {e}"));
        assert!(r.exercised > 300, "{name}: {r:?}");
    }
    let e = nan_corners(&PanicsOnNan, 500).expect_err("a panic passed");
    assert!(e.message.contains("a NaN corner"), "{e}");
}

/// Found by `intersect::nan_corners` (a bug in the code, debug builds only): a ray in the
/// class above the threshold entering where the value is infinite and leaving where an
/// infinite corner times a zero weight makes it NaN (below every threshold, as
/// `IsoSet::class` counts it) tripped the fast method's bracket assertion; release builds
/// crossed at the entry, as they still do. The shrunk case, as printed.
#[test]
fn regression_fast_intersection_from_an_infinite_entry_to_a_nan_exit() {
    let seg = Segment {
        corners: [0.0, 0.0, 0.0, 0.0, f32::MAX, 0.0, 0.0, f32::INFINITY],
        entry: Vec3::new(0.86378294, 0.726109, 0.7056272),
        exit: Vec3::ZERO,
    };
    let iso = IsoSet::new(&[0.0]).unwrap_or_else(|e| panic!("{e}"));
    assert!(seg.value(0.0) == f32::INFINITY && seg.value(1.0).is_nan());
    for k in [1, 2, 5] {
        let c = Fast::new(k).first_crossing(&seg, &iso, 1);
        assert_eq!(c, Some(Crossing { s: 0.0, iso: 0 }), "fast:{k}");
    }
}
