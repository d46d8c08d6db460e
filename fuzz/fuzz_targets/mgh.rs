//! Any bytes as a FreeSurfer MGH file (plain or gzipped): a clean error or a volume whose size
//! the input justifies. Never panics, never allocates without bound.
#![no_main]

use libfuzzer_sys::fuzz_target;
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    // The first byte picks the frame of a 4-D file.
    let Some((&frame, data)) = data.split_first() else {
        return;
    };
    if let Ok(loaded) = firsthit_io::load_mgh_bytes(Path::new("fuzz.mgz"), data.to_vec(), usize::from(frame % 4)) {
        let n: usize = loaded.volume.dims().iter().product();
        // Plain data holds at least a byte per sample; gzip at most 1032 bytes per byte.
        assert!(n as u64 <= (data.len() as u64).saturating_mul(1032), "{n} samples from {} bytes", data.len());
    }
});
