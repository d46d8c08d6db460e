//! The MGH reader on files written here: malformed ones, each refused with one line naming
//! the file and the field, and odd ones read aloud. (Files nibabel wrote are checked against
//! nibabel in `real_data`.)

use crate::io::{assert_refused, values, write};
use firsthit_io::{Options, load};
use std::io::Write;

/// A header of `dims` (width, height, depth, nframes) samples of type `code`, goodRASFlag
/// `flag` over `geometry` (delta, Mdc, Pxyz_c).
fn header(dims: [i32; 4], code: i32, flag: i16, geometry: [f32; 15]) -> Vec<u8> {
    let mut b = Vec::new();
    b.extend(1i32.to_be_bytes());
    for d in dims {
        b.extend(d.to_be_bytes());
    }
    b.extend(code.to_be_bytes());
    b.extend(0i32.to_be_bytes());
    b.extend(flag.to_be_bytes());
    for g in geometry {
        b.extend(g.to_be_bytes());
    }
    b.resize(284, 0);
    b
}

/// 1 mm, axis-aligned RAS, centred at (10, 20, 30).
const RAS: [f32; 15] = [
    1.0, 1.0, 1.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 10.0, 20.0, 30.0,
];

/// 4 x 3 x 2 big-endian i16 samples, `frames` of them, valued 0, 1, 2, ...
fn body(frames: i16) -> Vec<u8> {
    (0..24 * frames).flat_map(|v| v.to_be_bytes()).collect()
}

/// A valid 4 x 3 x 2 i16 file of `frames` frames, with a footer.
fn file(frames: i16) -> Vec<u8> {
    let mut f = header([4, 3, 2, i32::from(frames)], 4, 1, RAS);
    f.extend(body(frames));
    f.extend([0u8; 20]);
    f
}

fn gzip(bytes: &[u8]) -> Vec<u8> {
    let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::default());
    e.write_all(bytes).unwrap();
    e.finish().unwrap()
}

fn with(mut bytes: Vec<u8>, at: usize, put: &[u8]) -> Vec<u8> {
    bytes[at..at + put.len()].copy_from_slice(put);
    bytes
}

#[test]
fn malformed_mgh_files_give_one_clear_error_each() {
    let nan = f32::NAN.to_be_bytes();
    let mut huge_gz = header([1000, 1000, 1000, 1], 3, 1, RAS);
    huge_gz.extend([0u8; 1000]);
    let mut cut_gz = gzip(&file(2));
    cut_gz.truncate(cut_gz.len() - 30);
    let mut bad_crc = gzip(&file(1));
    let n = bad_crc.len();
    bad_crc[n - 8] ^= 0x5a;
    let cases: Vec<(&str, Vec<u8>, &str)> = vec![
        ("empty.mgh", Vec::new(), "header the file holds 0 bytes"),
        (
            "short.mgh",
            file(1)[..200].to_vec(),
            "header the file holds 200 bytes",
        ),
        (
            "short.mgz",
            gzip(&file(1)[..100]),
            "header the file holds 100 bytes",
        ),
        (
            "little-endian.mgh",
            with(file(1), 0, &1i32.to_le_bytes()),
            "version 16777216: an MGH file's is 1 (its bytes read little-endian",
        ),
        (
            "version-2.mgh",
            with(file(1), 0, &2i32.to_be_bytes()),
            "version 2: an MGH file's is 1",
        ),
        (
            "width-0.mgh",
            with(file(1), 4, &0i32.to_be_bytes()),
            "dims width 0",
        ),
        (
            "nframes-negative.mgh",
            with(file(1), 16, &(-1i32).to_be_bytes()),
            "dims nframes -1",
        ),
        (
            "dims-overflow.mgh",
            header([i32::MAX, i32::MAX, i32::MAX, 1], 3, 1, RAS),
            "dims [2147483647, 2147483647, 2147483647] of 1 frames overflow",
        ),
        (
            "data-short.mgh",
            file(1)[..284 + 40].to_vec(),
            "data holds 324 bytes; nframes 1 of 4x3x2 i16 need 332",
        ),
        // Fewer frames than it says (found by a review: read for the frames it held).
        (
            "frames-short.mgh",
            with(file(1), 16, &3i32.to_be_bytes()),
            "data holds 352 bytes; nframes 3 of 4x3x2 i16 need 428",
        ),
        (
            "frames-short.mgz",
            gzip(&with(file(1), 16, &3i32.to_be_bytes())),
            "data holds 352 bytes; nframes 3 of 4x3x2 i16 need 428",
        ),
        (
            "frames-absurd.mgh",
            with(file(1), 16, &i32::MAX.to_be_bytes()),
            "data holds 352 bytes; nframes 2147483647 of 4x3x2 i16 need 103079215340",
        ),
        (
            "frames-absurd.mgz",
            gzip(&with(file(1), 16, &i32::MAX.to_be_bytes())),
            "dims the header needs 103079215340 bytes; a gzip stream of",
        ),
        (
            "claims-too-much.mgz",
            gzip(&huge_gz),
            "dims the header needs 4000000284 bytes; a gzip stream of",
        ),
        ("cut.mgz", cut_gz, "data"),
        ("bad-crc.mgz", bad_crc, "data gzip stream is damaged"),
        (
            "long.mgh",
            with(file(1), 20, &2i32.to_be_bytes()),
            "unsupported type 2 (MRI_LONG)",
        ),
        (
            "tensor.mgh",
            with(file(1), 20, &6i32.to_be_bytes()),
            "unsupported type 6 (MRI_TENSOR)",
        ),
        (
            "rgb.mgh",
            with(file(1), 20, &9i32.to_be_bytes()),
            "unsupported type 9 (MRI_RGB)",
        ),
        (
            "type-42.mgh",
            with(file(1), 20, &42i32.to_be_bytes()),
            "type 42 is not an MGH sample type",
        ),
        ("nan-delta.mgh", with(file(1), 34, &nan), "delta holds NaN"),
        (
            "inf-mdc.mgh",
            with(file(1), 50, &f32::INFINITY.to_be_bytes()),
            "Mdc holds inf",
        ),
        (
            "nan-centre.mgh",
            with(file(1), 86, &nan),
            "Pxyz_c holds NaN",
        ),
        (
            "zero-delta.mgh",
            with(file(1), 38, &0f32.to_be_bytes()),
            "Mdc and delta the voxel-to-RAS affine",
        ),
        (
            "flat-mdc.mgh",
            with(
                file(1),
                54,
                &[1f32.to_be_bytes(), 0f32.to_be_bytes()].concat(),
            ),
            "span no volume",
        ),
    ];
    for (name, bytes, says) in cases {
        let path = write(name, &bytes);
        let result = load(&path, &Options::default());
        let field = says.split(' ').next().unwrap();
        if let Err(e) = &result {
            assert!(e.to_string().contains(says), "{name}: {e}");
        }
        assert_refused(name, result, field);
    }
    // A frame past the last, also one whose offset would overflow.
    let path = write("two.mgh", &file(2));
    for frame in [2, usize::MAX] {
        let options = Options {
            frame,
            ..Options::default()
        };
        let e = load(&path, &options).unwrap_err().to_string();
        assert!(
            e.contains(&format!(
                "--frame {frame}: the file has 2 frames (axis 3, nframes)"
            )),
            "{e}"
        );
    }
    let path = write("one.mgz", &gzip(&file(1)));
    let options = Options {
        frame: 1,
        ..Options::default()
    };
    let e = load(&path, &options).unwrap_err().to_string();
    assert!(
        e.contains("--frame 1: the file is 3-D, a single frame"),
        "{e}"
    );
}

#[test]
fn mgh_read_whatever_its_name_says_of_gzip_and_odd_headers_aloud() {
    let plain = file(2);
    let want: Vec<f32> = (24..48).map(|v| v as f32).collect();
    let frame1 = Options {
        frame: 1,
        ..Options::default()
    };
    for (name, bytes, note) in [
        ("plain.mgh", plain.clone(), None),
        ("zipped.mgz", gzip(&plain), None),
        ("zipped.mgh.gz", gzip(&plain), None),
        ("ZIPPED.MGZ", gzip(&plain), None),
        (
            "plain-named.mgz",
            plain.clone(),
            Some("named as gzipped (.mgz, .gz) but not gzip: read as it is"),
        ),
        (
            "zipped-named.mgh",
            gzip(&plain),
            Some("gzipped though named .mgh: inflated"),
        ),
    ] {
        let loaded = load(&write(name, &bytes), &frame1).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(values(&loaded.volume), want, "{name}");
        assert_eq!(loaded.volume.dims(), [4, 3, 2]);
        let w = &loaded.info.warnings;
        assert!(
            w.iter()
                .any(|w| w == "frame 1 of 2 (along axis 3, nframes)"),
            "{name}: {w:?}"
        );
        assert_eq!(note.is_some(), w.len() == 2, "{name}: {w:?}");
        if let Some(note) = note {
            assert!(w.iter().any(|w| w == note), "{name}: {w:?}");
        }
        let gz = bytes.starts_with(&[0x1f, 0x8b]);
        assert_eq!(loaded.info.format, if gz { "MGH (gzip)" } else { "MGH" });
        // RAS centred at (10, 20, 30) at voxel (2, 1.5, 1): voxel 0 at RAS (8, 18.5, 29),
        // LPS (-8, -18.5, 29).
        let t = loaded.volume.voxel_to_world().translation;
        assert_eq!(t.to_array(), [-8.0, -18.5, 29.0], "{name}");
    }
    // A misnamed file that is broken says that it is not gzip either.
    let e = load(
        &write("broken-named.mgz", &plain[..100]),
        &Options::default(),
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("holds 100 bytes") && e.contains("not gzip, though its name says so"),
        "{e}"
    );
    // FreeSurfer 8's intent above the version: read as a volume, aloud.
    let shape = with(file(1), 0, &0x0101i32.to_be_bytes());
    let loaded = load(&write("shape.mgz", &gzip(&shape)), &Options::default())
        .unwrap_or_else(|e| panic!("{e}"));
    assert!(
        loaded.info.warnings[0].starts_with("version 257: FreeSurfer intent 1"),
        "{:?}",
        loaded.info.warnings
    );
    // Without geometry: FreeSurfer's coronal grid, aloud.
    let none = with(file(1), 28, &0i16.to_be_bytes());
    let loaded = load(&write("none.mgh", &none), &Options::default()).unwrap();
    assert!(loaded.info.warnings[0].starts_with("goodRASFlag 0: the file has no geometry"));
    assert_eq!(
        loaded.info.affine_source,
        "FreeSurfer's default, coronal (goodRASFlag 0)"
    );
}
