//! Any bytes as a DICOM file: a clean error or a volume. Never panics (the pixel decoders'
//! panics are contained by the loader), never allocates without bound.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(init: {
    // libfuzzer-sys aborts on every panic, even a contained one: the loader contains the
    // decoders' panics, so only other panics should count. Those still abort: the harness
    // itself treats a panic escaping the target as a crash.
    let _ = std::panic::take_hook();
    firsthit_io::quiet_decoder_panics();
}, |data: &[u8]| {
    let path = std::env::temp_dir().join(format!("firsthit-fuzz-{}.dcm", std::process::id()));
    if std::fs::write(&path, data).is_err() {
        return;
    }
    let _ = firsthit_io::load_dicom(&path, None);
});
