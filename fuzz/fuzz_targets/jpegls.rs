//! Any bytes as a JPEG-LS stream: a clean error or an image of at most the samples allowed.
//! Never panics, never loops without end.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(image) = firsthit_io::jpegls::decode(data, 1 << 16) {
        assert_eq!(
            image.samples.len(),
            image.width * image.height * image.components
        );
    }
});
