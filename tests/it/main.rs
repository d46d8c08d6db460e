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

/// Macro-cell edges for a case's size `n` (4..=16): cubic for even `n`; for odd `n` fewer
/// cells along y and z (1 to 4 along z), as thick-slice volumes get.
fn edges(n: u32) -> [u32; 3] {
    if n % 2 == 0 {
        [n; 3]
    } else {
        [n, n.div_ceil(2), (n / 4).max(1)]
    }
}
mod intersect;
mod io;
mod octree;
mod raster;
mod real_data;
mod reference;
mod walk;
