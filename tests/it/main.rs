//! The integration and property tests of firsthit, as one test binary.
//!
//! Each module checks a stage through its trait against a brute-force oracle from
//! `firsthit_tests` (the `support.rs` library), and shows that the check has teeth by running
//! it against a deliberately broken implementation that it must reject.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod first_cell;
mod intersect;
mod io;
mod octree;
mod real_data;
mod reference;
mod walk;
