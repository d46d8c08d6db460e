//! Ray/iso-surface intersection ([`Intersector`]) against the true crossings of the
//! trilinear interpolant along the segment, found in f64 by dense sampling and bisection.

use crate::oracle::{roots, trilinear64};
use crate::{Failure, Report, fail, run};
use firsthit_core::{IsoSet, glam::Vec3};
use firsthit_intersect::{Intersector, Segment};
use proptest::prelude::*;
use proptest::test_runner::TestCaseError;

/// On segments whose ends lie in different classes ([`bracketed_case`]), the method reports
/// a crossing of the threshold the exit lies beyond, on the segment, within `tolerance`
/// cells of a true crossing (not necessarily the first: a method that sees only the ends, as
/// the paper's fast one, may converge to a later one). `exercised`: the segments that cross
/// more than once.
pub fn bracketed<I: Intersector>(
    method: &I,
    tolerance: f64,
    cases: u32,
) -> Result<Report, Failure> {
    run("intersect::bracketed", cases, &bracketed_case(), |case| {
        let (err, _, count) = error(method, &case)?;
        prop_assert!(
            err < tolerance,
            "error {} cell (tolerance {})",
            err,
            tolerance
        );
        Ok(count > 1)
    })
}

/// A method that claims to be exact finds, on any segment through a random trilinear cell
/// with one or two thresholds ([`any_case`]: many leave the class and come back inside the
/// cell), the first point where the value leaves the entry's class, within 1e-4 cell, with
/// the threshold crossed there, and none where it never leaves; and, handed a ray whose class
/// is not the entry's, a crossing at the entry. `exercised`: the segments that leave and come back.
pub fn exact<I: Intersector>(method: &I, cases: u32) -> Result<Report, Failure> {
    // One case in eight hands the method a ray whose class is not the entry's.
    let strategy = (any_case(), other_class());
    run(
        "intersect::exact",
        cases,
        &strategy,
        |((seg, iso), other)| check_exact(method, &seg, &iso, other),
    )
}

/// Whether a case hands the method a ray whose class is not the entry's (one in eight), and
/// which: see [`ray_class`].
fn other_class() -> impl Strategy<Value = Option<u8>> {
    prop_oneof![7 => Just(None), 1 => any::<u8>().prop_map(Some)]
}

/// The ray's class for a segment entering in class `entry`: the entry's, or with `other`
/// any other of the `1 + len` classes of `iso`.
fn ray_class(iso: &IsoSet, entry: u8, other: Option<u8>) -> u8 {
    let n = iso.values().len() as u8;
    match other {
        Some(k) => (entry + 1 + k % n) % (n + 1),
        None => entry,
    }
}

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
pub struct Case {
    /// The segment.
    pub seg: Segment,
    /// The thresholds, one or two.
    pub iso: Vec<f32>,
    /// The threshold the exit lies beyond.
    pub theta: f32,
}

/// Segments whose ends lie in different classes: thresholds strictly between the end
/// values, exactly on the entry or the exit value, or with a second threshold on the entry's
/// far side; ends inside the cell or on its faces.
pub fn bracketed_case() -> impl Strategy<Value = Case> {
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
pub fn error<I: Intersector>(method: &I, case: &Case) -> Result<(f64, f64, usize), TestCaseError> {
    let seg = &case.seg;
    let iso = IsoSet::new(&case.iso).map_err(fail)?;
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

/// A segment through a random trilinear cell and one or two thresholds drawn from the values
/// the segment passes (so that many segments cross a threshold and come back, entering and
/// leaving on the same side).
pub fn any_case() -> impl Strategy<Value = (Segment, Vec<f32>)> {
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

/// The first point where the f64 interpolant leaves class `class`, by dense sampling and
/// bisection, and the index of the threshold crossed there; `None` if it never does. When
/// the ray leaves through both of the class' thresholds within `1e-9` of each other, either
/// index is right: the second is `Some` then.
fn first_exit(seg: &Segment, iso: &IsoSet, class: usize) -> Option<(f64, usize, Option<usize>)> {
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
        (Some(a), Some(b)) if (a - b).abs() < 1e-9 => Some((a.min(b), class, Some(class - 1))),
        (Some(a), Some(b)) if b < a => Some((b, class - 1, None)),
        (Some(a), _) => Some((a, class, None)),
        (None, Some(b)) => Some((b, class - 1, None)),
        (None, None) => None,
    }
}

/// Checks a method that claims to be exact: its crossing within 1e-4 cell of the oracle's
/// first one, of the threshold crossed there, or, where the oracle's sampling saw none, a
/// point on the threshold it names (a grazing touch between two samples). The ray's class is
/// the entry's, or with `other` another class (a segment whose entry already lies outside
/// the ray's class, crossed at `s = 0`). Returns whether the segment left its class and came
/// back.
pub fn check_exact<I: Intersector>(
    method: &I,
    seg: &Segment,
    iso: &[f32],
    other: Option<u8>,
) -> Result<bool, TestCaseError> {
    let iso = IsoSet::new(iso).map_err(fail)?;
    let entry = iso.class(seg.value(0.0));
    let class = ray_class(&iso, entry, other);
    let got = method.first_crossing(seg, &iso, class);
    if class != entry {
        let want = iso.boundary(class, entry);
        let c = got.ok_or_else(|| {
            TestCaseError::fail(format!(
                "no crossing, but the entry is in class {entry}, not the ray's {class}"
            ))
        })?;
        prop_assert!(
            c.s == 0.0 && usize::from(c.iso) == want,
            "entry outside the ray's class {class} (in {entry}): crossing at s {} of \
             threshold {}, not at 0 of threshold {want}",
            c.s,
            c.iso
        );
        return Ok(false);
    }
    let want = first_exit(seg, &iso, usize::from(class));
    let len = f64::from((seg.exit - seg.entry).length());
    let same_side = iso.class(seg.value(1.0)) == class && want.is_some();
    match (got, want) {
        (Some(c), Some((w, index, tie))) => {
            let err = (f64::from(c.s) - w).abs() * len;
            prop_assert!(
                err < 1e-4,
                "crossing at s {} but the first is at {w}: {err} cell",
                c.s
            );
            let named = usize::from(c.iso);
            prop_assert!(
                named == index || Some(named) == tie,
                "crossing at s {} of threshold {named}, but the value leaves the class \
                 through threshold {index}",
                c.s
            );
        }
        (None, Some((w, _, _))) => prop_assert!(
            false,
            "no crossing, but the value leaves the class at s {w}"
        ),
        (Some(c), None) => {
            let v = f64::from(seg.value(c.s));
            let t = iso.values().get(usize::from(c.iso)).copied();
            prop_assert!(
                t.is_some_and(|t| (v - f64::from(t)).abs() < 1e-4),
                "crossing at s {} (value {v}) of threshold {} where the value never leaves",
                c.s,
                c.iso
            );
        }
        (None, None) => {}
    }
    Ok(same_side)
}

/// A method that claims [`Intersector::crosses_only_beyond`] (early termination relies on
/// the claim) reports a crossing only on a segment that does leave the class: on [`any_case`]
/// segments, and on segments through cells whose corners (not necessarily the segment)
/// straddle a threshold, some point of a crossed one lies at or beyond one of the class's thresholds
/// drawn in by early termination's margin (`1e-4 (1 + |corners| + |thresholds|)`), by dense
/// sampling of the f64 interpolant; a segment whose entry lies outside the ray's class (one
/// case in eight) is beyond at its entry. A method that does not claim it has nothing to
/// hold to: the report says 0 cases. `exercised`: the segments crossed.
pub fn only_beyond<I: Intersector>(method: &I, cases: u32) -> Result<Report, Failure> {
    if !method.crosses_only_beyond() {
        return Ok(Report {
            cases: 0,
            exercised: 0,
        });
    }
    let strategy = (prop_oneof![any_case(), corner_case()], other_class());
    run(
        "intersect::only_beyond",
        cases,
        &strategy,
        |((seg, iso), other)| check_only_beyond(method, &seg, &iso, other),
    )
}

/// A segment through a random trilinear cell and one or two thresholds drawn from the
/// range of the cell's corners, not of the segment's values: many segments pass a cell the
/// thresholds cut without leaving their class.
fn corner_case() -> impl Strategy<Value = (Segment, Vec<f32>)> {
    (
        prop::array::uniform8(-1.0f32..1.0),
        cell_point(),
        cell_point(),
        prop::collection::vec(0.0f32..1.0, 1..=2),
    )
        .prop_filter_map("a segment and thresholds", |(corners, entry, exit, u)| {
            let lo = corners.iter().copied().fold(f32::INFINITY, f32::min);
            let hi = corners.iter().copied().fold(f32::NEG_INFINITY, f32::max);
            let iso: Vec<f32> = u.iter().map(|t| lo + (hi - lo) * t).collect();
            IsoSet::new(&iso).ok()?;
            Some((
                Segment {
                    corners,
                    entry,
                    exit,
                },
                iso,
            ))
        })
}

/// One case of [`only_beyond`] (the ray's class chosen as in [`check_exact`]); `Ok(true)` if
/// the method reported a crossing.
pub fn check_only_beyond<I: Intersector>(
    method: &I,
    seg: &Segment,
    iso: &[f32],
    other: Option<u8>,
) -> Result<bool, TestCaseError> {
    let set = IsoSet::new(iso).map_err(fail)?;
    let entry = set.class(seg.value(0.0));
    let class = ray_class(&set, entry, other);
    let Some(c) = method.first_crossing(seg, &set, class) else {
        return Ok(false);
    };
    prop_assert!((0.0..=1.0).contains(&c.s), "s = {} is off the segment", c.s);
    if class != entry {
        return Ok(true);
    }
    let t = set.values();
    let scale = 1.0
        + seg
            .corners
            .iter()
            .fold(0f64, |m, &v| m.max(f64::from(v.abs())))
        + t.iter().fold(0f64, |m, &v| m.max(f64::from(v.abs())));
    let margin = 1e-4 * scale;
    let upper = t.get(usize::from(class)).map(|&u| f64::from(u) - margin);
    let lower = (class > 0).then(|| f64::from(t[usize::from(class) - 1]) + margin);
    let (e, x) = (seg.entry.as_dvec3(), seg.exit.as_dvec3());
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for i in 0..=4000 {
        let v = trilinear64(
            &seg.corners,
            (e + (x - e) * (f64::from(i) / 4000.0)).to_array(),
        );
        lo = lo.min(v);
        hi = hi.max(v);
    }
    let beyond = upper.is_some_and(|u| hi >= u) || lower.is_some_and(|l| lo <= l);
    prop_assert!(
        beyond,
        "crossing at s {} of threshold {}, but the value stays in class {class} (between \
         {lower:?} and {upper:?}, margins drawn in) along the whole segment: it runs from {lo} \
         to {hi}",
        c.s,
        c.iso
    );
    Ok(true)
}

/// On cells with NaN corners (masked float volumes hold them), infinities and huge values
/// beside ordinary ones, the method returns, without panicking, no crossing or one on the
/// segment (`s` in `[0, 1]`) naming one of the thresholds; the ray's class is any of the
/// classes. `exercised`: the cases with a crossing.
pub fn nan_corners<I: Intersector>(method: &I, cases: u32) -> Result<Report, Failure> {
    let corner = prop_oneof![
        4 => -1.0f32..1.0,
        2 => Just(f32::NAN),
        1 => Just(f32::INFINITY),
        1 => Just(f32::NEG_INFINITY),
        1 => Just(f32::MAX),
        1 => Just(-f32::MAX),
    ];
    let strategy = (
        prop::array::uniform8(corner),
        cell_point(),
        cell_point(),
        prop::collection::vec(-1.0f32..1.0, 1..=2),
        any::<u8>(),
    );
    run(
        "intersect::nan_corners",
        cases,
        &strategy,
        |(corners, entry, exit, iso, k)| {
            let Ok(set) = IsoSet::new(&iso) else {
                return Ok(false);
            };
            let seg = Segment {
                corners,
                entry,
                exit,
            };
            let class = k % (set.values().len() as u8 + 1);
            let Some(c) = method.first_crossing(&seg, &set, class) else {
                return Ok(false);
            };
            prop_assert!(
                (0.0..=1.0).contains(&c.s) && usize::from(c.iso) < set.values().len(),
                "crossing at s {} of threshold {} (of {})",
                c.s,
                c.iso,
                set.values().len()
            );
            Ok(true)
        },
    )
}
