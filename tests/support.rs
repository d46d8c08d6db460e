//! Shared helpers of the integration tests: the proptest configuration every property uses,
//! and the brute-force oracles the stages are checked against, both from `firsthit-verify`
//! (whose checks the stage tests run).

pub use firsthit_verify::oracle::{
    brute_force_cells, parallel, quantile, roots, slab, trilinear64,
};
pub use firsthit_verify::{SEED, config, configured_cases};
