//! Any raw layout (dims, type, byte order, spacing, offset, origin) over any bytes: a clean
//! error or a volume the file holds. Never panics, never allocates beyond the file.
#![no_main]

use firsthit_io::{Endian, RawSpec, ScalarType, load_raw};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if data.len() < 40 {
        return;
    }
    let u = |i: usize| u64::from_le_bytes(data[i..i + 8].try_into().unwrap_or([0; 8]));
    let f = |i: usize| f32::from_le_bytes(data[i..i + 4].try_into().unwrap_or([0; 4])) as f64;
    let types = [ScalarType::U8, ScalarType::I8, ScalarType::U16, ScalarType::I16, ScalarType::U32, ScalarType::I32, ScalarType::F32, ScalarType::F64];
    let spec = RawSpec {
        // Mostly small volumes the bytes can hold (so the readers run), sometimes absurd ones.
        dims: [0, 8, 16].map(|i| {
            let v = u(i);
            if v & 0xF0 == 0 { (v % 70_000) as usize } else { (v % 24) as usize }
        }),
        scalar: types[data[24] as usize % types.len()],
        endian: if data[25] & 1 == 0 { Endian::Little } else { Endian::Big },
        spacing: [f(26), f(30), 1.0],
        offset: u64::from(data[34]),
        origin: [f(35), 0.0, 0.0],
    };
    let path = std::env::temp_dir().join(format!("firsthit-fuzz-raw-{}.raw", std::process::id()));
    if std::fs::write(&path, &data[39..]).is_err() {
        return;
    }
    if let Ok(loaded) = load_raw(&path, &spec) {
        let n: usize = loaded.volume.dims().iter().product();
        assert!(n <= data.len(), "{n} samples from {} bytes", data.len());
    }
});
