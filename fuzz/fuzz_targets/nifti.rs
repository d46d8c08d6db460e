//! Any bytes as a NIfTI-1/2 file (gzipped or not), and as an Analyze 7.5 header: a clean
//! error or a volume the input justifies. Never panics, never allocates without bound.
#![no_main]

use libfuzzer_sys::fuzz_target;
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    // The same bytes as an Analyze 7.5 header (its image is a file beside it, not fuzzed).
    let _ = firsthit_io::parse_analyze_header(Path::new("fuzz.hdr"), data);
    let name = if data.starts_with(&[0x1f, 0x8b]) { "fuzz.nii.gz" } else { "fuzz.nii" };
    if let Ok(loaded) = firsthit_io::load_nifti_bytes(Path::new(name), data.to_vec(), 0) {
        let n: usize = loaded.volume.dims().iter().product();
        assert!(n as u64 <= (data.len() as u64).saturating_mul(1032), "{n} samples from {} bytes", data.len());
    }
});
