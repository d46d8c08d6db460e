//! Shared helpers of the integration tests: the proptest configuration every property uses,
//! and the brute-force oracles the stages are checked against, both from `firsthit-verify`
//! (whose checks the stage tests run).

pub use firsthit_verify::oracle::{
    brute_force_cells, parallel, quantile, roots, slab, trilinear64,
};
pub use firsthit_verify::{SEED, config, configured_cases};

thread_local! {
    /// The running test's scratch folder (tests run one to a thread): its own, whatever
    /// else runs, and removed when the test's thread ends, passed or failed.
    static SCRATCH: tempfile::TempDir = tempfile::Builder::new()
        .prefix("firsthit-test-")
        .tempdir()
        .unwrap_or_else(|e| panic!("a scratch folder in {}: {e}", std::env::temp_dir().display()));
}

/// The running test's scratch folder: unique to it (not named by the process id, which a
/// later run may be given again, files and all) and removed when the test ends.
pub fn scratch_dir() -> std::path::PathBuf {
    SCRATCH.with(|d| d.path().to_path_buf())
}

/// A new empty folder `tag` in the running test's [`scratch_dir`].
pub fn fresh_dir(tag: &str) -> std::path::PathBuf {
    let dir = scratch_dir().join(tag);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap_or_else(|e| panic!("creating {}: {e}", dir.display()));
    dir
}
