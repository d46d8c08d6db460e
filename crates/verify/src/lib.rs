//! Conformance checks for firsthit's stages: swap one in, run its check, and know whether the
//! renderer is still right.
//!
//! Every stage of the cell-based renderer sits behind a trait ([`Traversal`], [`Raster`],
//! [`MacroCells`], [`Intersector`]; whole renderers behind [`Renderer`]). Each function here
//! is a property test of one such contract against a brute-force oracle written
//! independently of the code under test (a slab test of every cell instead of a walk, dense
//! sampling plus bisection instead of interpolation, the pixel rays themselves instead of a
//! projected outline), over generated cases chosen to be hard: rays through cell edges and
//! corners, `-0.0` directions, eyes on box faces, sub-voxel struts, thin shells, noise,
//! integer labels with thresholds on their plateaus, sheared grids, fields of view up to 170 degrees. firsthit's own tests run these very
//! functions on its own stages (and on deliberately broken ones, which they must reject).
//!
//! | stage | check | what it holds the stage to |
//! |---|---|---|
//! | voxel walk | [`walk::cells`], [`walk::sub_box`] | the cells a slab test finds (within f32 rounding), in `t` order, contiguous; a sub-box's walk gives the same walk's spans of the whole box, bit for bit (a zero's sign aside) |
//! | rasteriser | [`raster::coverage`] | every pixel whose ray meets the box or whose centre lies within the projection's margin of its outline, and (a bound on the work, stricter than the image needs) none more than a pixel away |
//! | macro-cells | [`macro_cells::order`], [`macro_cells::active`] (and `_of`, for a stage of one [`TestSample`] type) | macro-cells that split the grid's cells (a uniform grid or any other split), each once, in the order every ray from the eye meets them; exactly the active ones, with their voxels' ranges, nothing asked about inside a node found inactive |
//! | intersection | [`intersect::bracketed`], [`intersect::exact`], [`intersect::only_beyond`], [`intersect::nan_corners`] | a crossing within a tolerance of a true one when the ends are in different classes; the first root of the cubic, and its threshold; crossings only on segments that leave the class, if the method claims so (early termination relies on it); no panic and a crossing on the segment with NaN or infinite corners |
//! | whole renderer | [`renderer::first_hits`] | every pixel hits in the first cell whose entry or exit value leaves the start class, on the threshold crossed there |
//! | stages composed | [`image::same_as_reference`], [`image::same_as_reference_with`] | your macro-cells, raster and walk (and, with the second, your intersector) in the cell-based renderer give the image of the reference renderer (walking with the same walk) to the bit, with the optimisations off and with a random set of them on |
//!
//! Each returns a [`Report`] (how many cases ran, and how many of them exercised the stage)
//! or a [`Failure`]: the shrunk counterexample, with the seed and case count that reproduce
//! it. Runs are deterministic: a fixed seed unless `FIRSTHIT_PROPTEST_SEED` gives another,
//! the given number of cases unless `FIRSTHIT_PROPTEST_CASES` gives another.
//!
//! ```no_run
//! use firsthit_raster::{Hull, Projection, Raster};
//! use firsthit_core::glam::Vec3;
//!
//! /// My rasteriser (here it hands out the hull's rows).
//! #[derive(Clone, Copy)]
//! struct Mine;
//! impl Raster for Mine {
//!     fn scan(&self, p: &Projection, lo: Vec3, hi: Vec3, row: &mut dyn FnMut(u32, u32, u32)) {
//!         Hull.scan(p, lo, hi, row)
//!     }
//! }
//!
//! # fn main() -> Result<(), firsthit_verify::Failure> {
//! firsthit_verify::raster::coverage(&Mine, 2000)?;
//! firsthit_verify::image::same_as_reference(
//!     |volume, edges| firsthit_octree::MinMaxOctree::build_with_edges(volume, edges)
//!         .map_err(|e| e.to_string()),
//!     Mine,
//!     firsthit_traversal::AmanatidesWoo,
//!     2000,
//! )?;
//! # Ok(())
//! # }
//! ```
//!
//! [`Traversal`]: firsthit_traversal::Traversal
//! [`Raster`]: firsthit_raster::Raster
//! [`MacroCells`]: firsthit_octree::MacroCells
//! [`Intersector`]: firsthit_intersect::Intersector
//! [`Renderer`]: firsthit_pipeline::Renderer

#![deny(missing_docs)]

/// The proptest the checks' strategies and per-case results are built with, for callers
/// that pin a case or write a property of their own around them.
pub use proptest;

pub mod image;
pub mod intersect;
pub mod macro_cells;
pub mod oracle;
pub mod raster;
pub mod renderer;
pub mod scene;
pub mod walk;

use proptest::strategy::Strategy;
use proptest::test_runner::{Config, RngSeed, TestCaseError, TestRunner};
use std::fmt;

/// A sample type the checks build volumes of: firsthit's four (u8, i16, u16, f32), for a
/// stage that takes one of them only (an octree of i16 CT samples, say). The checks draw
/// their values in f32 and turn them into the type by a scale and an offset, then to the
/// nearest sample (saturated at the type's ends; NaN is 0 in an integer type).
pub trait TestSample: firsthit_core::Sample {
    /// The sample nearest `v`.
    fn nearest(v: f32) -> Self;
    /// Scale and offset of the image checks' scenes (shells, struts and noise about -1 to 1,
    /// labels 0, 1 and 2, saddles up to about +-150 with thresholds from -3 to 3).
    const SCENE: (f32, f32);
    /// Scale and offset of the macro-cell checks' fields (values -1000 to 5000).
    const FIELD: (f32, f32);
}

impl TestSample for f32 {
    fn nearest(v: f32) -> Self {
        v
    }
    const SCENE: (f32, f32) = (1.0, 0.0);
    const FIELD: (f32, f32) = (1.0, 0.0);
}

impl TestSample for i16 {
    fn nearest(v: f32) -> Self {
        // `as` rounds toward zero and saturates; NaN becomes 0.
        v.round() as i16
    }
    const SCENE: (f32, f32) = (1000.0, 0.0);
    const FIELD: (f32, f32) = (5.0, 0.0);
}

impl TestSample for u16 {
    fn nearest(v: f32) -> Self {
        v.round() as u16
    }
    const SCENE: (f32, f32) = (1000.0, 30000.0);
    const FIELD: (f32, f32) = (10.0, 10000.0);
}

impl TestSample for u8 {
    fn nearest(v: f32) -> Self {
        v.round() as u8
    }
    // Labels 128, 168, 208; saddle thresholds 8 to 248 (found by a review: at 100 a label
    // of 2 and most saddle thresholds fell beyond 255, and those cases drew nothing).
    const SCENE: (f32, f32) = (40.0, 128.0);
    const FIELD: (f32, f32) = (255.0 / 6000.0, 42.5);
}

/// `v` scaled and offset by `map`; the identity map leaves it as it is, a zero's sign and
/// all (so that the f32 checks see exactly the values they drew).
fn mapped(v: f32, map: (f32, f32)) -> f32 {
    if map == (1.0, 0.0) {
        v
    } else {
        v * map.0 + map.1
    }
}

/// `volume`'s values in `T`, by `T`'s scale and offset `map` (see [`TestSample`]), on the
/// same grid.
pub fn requantised<T: TestSample>(
    volume: &firsthit_core::Volume<f32>,
    map: (f32, f32),
) -> firsthit_core::Volume<T> {
    let samples = volume
        .samples()
        .iter()
        .map(|&v| T::nearest(mapped(v, map)))
        .collect();
    firsthit_core::Volume::new(volume.dims(), samples, volume.voxel_to_world())
        .unwrap_or_else(|e| unreachable!("the same dims and affine: {e}"))
}

/// A threshold `t` of values in f32 in `T`'s values, by `map`: in an integer type, to the
/// nearest half, so that about half the thresholds fall on a sample value (where a range's
/// ends and the classes meet) and half between two.
pub fn threshold_in<T: TestSample>(t: f32, map: (f32, f32)) -> f32 {
    let v = mapped(t, map);
    if T::TYPE == firsthit_core::SampleType::F32 {
        v
    } else {
        (v * 2.0).round() / 2.0
    }
}

/// The seed every property runs with unless `FIRSTHIT_PROPTEST_SEED` says otherwise.
pub const SEED: u64 = 0xF125_7A17;

/// The seed a property runs with: `FIRSTHIT_PROPTEST_SEED` (decimal, or hexadecimal after
/// `0x`; `_` allowed), or [`SEED`].
///
/// # Panics
/// If the variable is set but not such a number: a mistyped seed must not quietly rerun the
/// default one.
pub fn seed() -> u64 {
    from_env("FIRSTHIT_PROPTEST_SEED").unwrap_or(SEED)
}

/// The variable `name` as a number (decimal, or hexadecimal after `0x`; `_` allowed), `None`
/// if it is not set; panics naming it and its value if it is set to something else.
fn from_env<T: TryFrom<u64>>(name: &str) -> Option<T> {
    let value = std::env::var(name).ok()?;
    match parse_number(&value).and_then(|n| T::try_from(n).ok()) {
        Some(n) => Some(n),
        None => panic!("{name}={value:?} is not a number this run can use"),
    }
}

fn parse_number(s: &str) -> Option<u64> {
    let s = s.trim().replace('_', "");
    match s.strip_prefix("0x").or_else(|| s.strip_prefix("0X")) {
        Some(hex) => u64::from_str_radix(hex, 16).ok(),
        None => s.parse().ok(),
    }
}

/// A proptest configuration with a fixed, printed seed and `cases` cases (overridable by
/// `FIRSTHIT_PROPTEST_CASES`). Failure files are off: a counterexample found is pinned as a
/// named regression test instead.
pub fn config(cases: u32) -> Config {
    let seed = seed();
    let cases = configured_cases(cases);
    eprintln!("FIRSTHIT_PROPTEST_SEED={seed} FIRSTHIT_PROPTEST_CASES={cases}");
    Config {
        cases,
        rng_seed: RngSeed::Fixed(seed),
        failure_persistence: None,
        ..Config::default()
    }
}

/// The number of cases a property runs: `default`, or `FIRSTHIT_PROPTEST_CASES`. Coverage
/// floors (at least so many cases with hits) are taken of this, not of the default.
///
/// # Panics
/// If the variable is set but not a number that fits a `u32`.
pub fn configured_cases(default: u32) -> u32 {
    from_env("FIRSTHIT_PROPTEST_CASES").unwrap_or(default)
}

/// What a check that passed ran.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Report {
    /// Cases run (after `FIRSTHIT_PROPTEST_CASES`).
    pub cases: u32,
    /// Of them, those that exercised the stage; each check says what that means (rays that
    /// crossed a cell, scenes with a pixel hit, ...). A stage that makes every case trivial
    /// (a walk that reports nothing) shows here.
    pub exercised: usize,
}

/// A check that failed: proptest's message (the reason and the shrunk failing input), and
/// how to rerun it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Failure {
    /// The check that failed, e.g. `walk::cells`.
    pub check: &'static str,
    /// The seed it ran with.
    pub seed: u64,
    /// The cases it was to run.
    pub cases: u32,
    /// proptest's message, `Test failed: <reason> at <file>:<line>.` and on the next lines
    /// `minimal failing input: <case>`; or why the run was aborted (too many rejected cases);
    /// or what a coverage floor found.
    pub message: String,
}

impl fmt::Display for Failure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{}\n(check {}; rerun with FIRSTHIT_PROPTEST_SEED={} FIRSTHIT_PROPTEST_CASES={})",
            self.message, self.check, self.seed, self.cases
        )
    }
}

impl std::error::Error for Failure {}

/// Runs `test` on `cases` cases drawn from `strategy` (with [`config`]); `exercised` counts
/// the cases that exercised the stage.
fn run<S: Strategy>(
    check: &'static str,
    cases: u32,
    strategy: &S,
    test: impl Fn(S::Value) -> Result<bool, TestCaseError>,
) -> Result<Report, Failure> {
    let config = config(cases);
    let cases = config.cases;
    let exercised = std::sync::atomic::AtomicUsize::new(0);
    TestRunner::new(config)
        .run(strategy, |value| {
            let used = test(value)?;
            exercised.fetch_add(usize::from(used), std::sync::atomic::Ordering::Relaxed);
            Ok(())
        })
        .map_err(|e| failure(check, cases, e.to_string()))?;
    Ok(Report {
        cases,
        exercised: exercised.into_inner(),
    })
}

fn failure(check: &'static str, cases: u32, message: String) -> Failure {
    Failure {
        check,
        seed: seed(),
        cases,
        message,
    }
}

/// A [`TestCaseError`] from anything displayable (a render or construction error).
fn fail(e: impl fmt::Display) -> TestCaseError {
    TestCaseError::fail(e.to_string())
}

#[cfg(test)]
mod tests {
    use super::parse_number;

    #[test]
    fn seeds_are_read_in_decimal_or_hexadecimal_and_nothing_else() {
        assert_eq!(parse_number("4045765143"), Some(0xF125_7A17));
        assert_eq!(parse_number("0xF125_7A17"), Some(0xF125_7A17));
        assert_eq!(parse_number(" 50_000 "), Some(50_000));
        assert_eq!(parse_number("0x"), None);
        assert_eq!(parse_number("5e4"), None);
        assert_eq!(parse_number("-1"), None);
        assert_eq!(parse_number(""), None);
    }
}
