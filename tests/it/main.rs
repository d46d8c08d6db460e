//! The integration and property tests of firsthit, as one test binary.
//!
//! Each module checks a stage through its trait against a brute-force oracle from
//! `firsthit_tests` (the `support.rs` library), and shows that the check has teeth by running
//! it against a deliberately broken implementation that it must reject.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod cell_based;
mod est;
mod first_cell;

/// The proptest configuration of the whole-image properties.
fn first_cell_config(cases: u32) -> proptest::test_runner::Config {
    firsthit_tests::config(cases)
}
mod intersect;
mod io;
mod octree;
mod raster;
mod real_data;
mod reference;
mod walk;
