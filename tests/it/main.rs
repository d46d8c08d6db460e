//! The integration and property tests of firsthit, as one test binary.
//!
//! The stage modules (walk, octree, raster, intersect, first_cell, reference) check a stage
//! through its trait against a brute-force oracle from `firsthit_tests` (the `support.rs`
//! library), and show that the check has teeth by running it against a deliberately broken
//! implementation that it must reject. `cell_based` and `est` hold the cell-based renderer,
//! each optimisation on and off, to the reference's image (itself checked in `reference` and
//! `first_cell`), with the paper's unsound rule as the implementation that must fail. `io`
//! loads files written here, good and malformed; `real_data` compares the loaders with
//! nibabel and pydicom on the fetched files.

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
