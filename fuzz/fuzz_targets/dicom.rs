//! Any bytes as a DICOM file: a clean error or a volume. Never panics (the pixel decoders'
//! panics are contained by the loader), never allocates without bound.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let path = std::env::temp_dir().join(format!("firsthit-fuzz-{}.dcm", std::process::id()));
    if std::fs::write(&path, data).is_err() {
        return;
    }
    let _ = firsthit_io::load_dicom(&path, None);
});
