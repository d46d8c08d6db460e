//! Any bytes as a DICOM RLE fragment of a small frame: a clean error or exactly the frame's
//! bytes. Never panics.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    // The first two bytes pick the frame: 1..=64 pixels of 1..=3 samples of 1..=4 bytes.
    let [a, b, fragment @ ..] = data else {
        return;
    };
    let pixels = usize::from(a & 63) + 1;
    let samples = usize::from(b % 3) + 1;
    let bytes = usize::from((b >> 2) & 3) + 1;
    if let Ok(out) = firsthit_io::rle::decode(fragment, pixels, samples, bytes) {
        assert_eq!(out.len(), pixels * samples * bytes);
    }
});
