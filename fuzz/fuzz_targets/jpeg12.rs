//! Any bytes as a 12-bit (or 8-bit) sequential DCT JPEG stream: a clean error or a grey
//! image of the samples its header declares, at most those allowed. Never panics.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(image) = firsthit_io::jpeg12::decode(data, 1 << 18) {
        assert_eq!(image.samples.len(), image.width * image.height);
        let max = (1u32 << image.precision) - 1;
        assert!(image.samples.iter().all(|&v| u32::from(v) <= max));
    }
});
