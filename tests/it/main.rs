//! The integration and property tests of firsthit, as one test binary.
//!
//! The stage modules (walk, octree, raster, intersect, first_cell, reference) check a stage
//! through its trait against a brute-force oracle, most with the checks of `firsthit-verify`
//! (the library anyone who swaps in a stage runs), and show that each check has teeth by
//! running it against a deliberately broken implementation that it must reject. `cell_based` and `est` hold the cell-based renderer,
//! each optimisation on and off, to the reference's image (itself checked in `reference` and
//! `first_cell`), with the paper's unsound rule as the implementation that must fail. `io`,
//! `metaimage` and `mgh` load files written here, good and malformed; `real_data` compares the loaders with
//! nibabel, pydicom, pynrrd and SimpleITK on the fetched files.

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
mod metaimage;
mod mgh;
mod octree;
mod raster;
mod real_data;
mod reference;
mod walk;
