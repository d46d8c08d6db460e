//! The loaders on files written here: every encoding and layout the NRRD reader claims, raw
//! volumes, and a collection of malformed inputs that must each give one clear error.

use firsthit_core::{
    AnyVolume,
    glam::{DAffine3, DMat3, DVec3},
    with_volume,
};
use firsthit_io::{Endian, Error, Options, RawSpec, ScalarType, load};
use std::io::Write;
use std::path::{Path, PathBuf};

fn dir() -> PathBuf {
    let d = std::env::temp_dir().join(format!("firsthit-io-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn write(name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir().join(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

/// 4 x 3 x 2 samples valued i + 10 j + 100 k - 50.
fn ramp() -> Vec<i16> {
    let mut v = Vec::new();
    for k in 0..2 {
        for j in 0..3 {
            for i in 0..4 {
                v.push(i + 10 * j + 100 * k - 50);
            }
        }
    }
    v
}

fn values(v: &AnyVolume) -> Vec<f32> {
    with_volume!(v, vol => vol.samples().iter().map(|s| firsthit_core::Sample::to_f32(*s)).collect())
}

fn header(extra: &str) -> String {
    format!("NRRD0004\n# written by a test\ntype: short\ndimension: 3\nsizes: 4 3 2\n{extra}")
}

fn le(v: &[i16]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

fn gzip(bytes: &[u8]) -> Vec<u8> {
    let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::default());
    e.write_all(bytes).unwrap();
    e.finish().unwrap()
}

const DIRECTIONS: &str =
    "space directions: (0.5,0,0) (0,0.75,0) (0,0,2.5)\nspace origin: (-10,20,30)\n";

fn expected_affine(flip: DVec3) -> DAffine3 {
    let m = DMat3::from_cols(
        DVec3::X * 0.5 * flip,
        DVec3::Y * 0.75 * flip,
        DVec3::Z * 2.5 * flip,
    );
    DAffine3::from_mat3_translation(m, DVec3::new(-10.0, 20.0, 30.0) * flip)
}

fn check_ramp(path: &Path, flip: DVec3) {
    let loaded = load(path, &Options::default()).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(loaded.volume.dims(), [4, 3, 2]);
    let want: Vec<f32> = ramp().iter().map(|&v| f32::from(v)).collect();
    assert_eq!(values(&loaded.volume), want, "{}", path.display());
    let a = loaded.volume.voxel_to_world();
    let e = expected_affine(flip);
    assert!(
        a.abs_diff_eq(e, 1e-12),
        "{}: affine {a:?}, expected {e:?}",
        path.display()
    );
}

#[test]
fn nrrd_raw_gzip_ascii_detached_big_endian_and_ras_all_load_the_same_volume() {
    let lps = DVec3::ONE;
    let ras = DVec3::new(-1.0, -1.0, 1.0);
    let mut raw = header(&format!(
        "endian: little\nencoding: raw\nspace: left-posterior-superior\n{DIRECTIONS}\n"
    ))
    .into_bytes();
    raw.extend(le(&ramp()));
    check_ramp(&write("raw.nrrd", &raw), lps);

    let mut gz = header(&format!(
        "endian: little\nencoding: gzip\nspace: LPS\n{DIRECTIONS}\n"
    ))
    .into_bytes();
    gz.extend(gzip(&le(&ramp())));
    check_ramp(&write("gzip.nrrd", &gz), lps);

    let mut big = header(&format!(
        "endian: big\nencoding: raw\nspace: right-anterior-superior\n{DIRECTIONS}\n"
    ))
    .into_bytes();
    big.extend(ramp().iter().flat_map(|x| x.to_be_bytes()));
    check_ramp(&write("big-ras.nrrd", &big), ras);

    let text: Vec<String> = ramp().iter().map(|v| v.to_string()).collect();
    let ascii = header(&format!(
        "encoding: ascii\nspace: LPS\n{DIRECTIONS}\n{}\n",
        text.join(" ")
    ));
    check_ramp(&write("ascii.nrrd", ascii.as_bytes()), lps);

    // Detached: a header with a data file, line skip and byte skip.
    let mut data = b"skip this line\n".to_vec();
    data.extend([0xAA; 3]);
    data.extend(le(&ramp()));
    write("ramp.raw", &data);
    let nhdr = header(&format!(
        "endian: little\nencoding: raw\nspace: LPS\n{DIRECTIONS}data file: ramp.raw\nline skip: 1\nbyte skip: 3\n"
    ));
    check_ramp(&write("detached.nhdr", nhdr.as_bytes()), lps);

    // byte skip -1: the raw data ends the file, whatever precedes it.
    let mut tail = header(&format!(
        "endian: little\nencoding: raw\nspace: LPS\n{DIRECTIONS}byte skip: -1\n\n"
    ))
    .into_bytes();
    tail.extend([1, 2, 3, 4, 5]);
    tail.extend(le(&ramp()));
    check_ramp(&write("tail.nrrd", &tail), lps);
}

#[test]
fn nrrd_spacings_without_directions_and_types_are_kept() {
    let mut b = "NRRD0005\ntype: uchar\ndimension: 3\nsizes: 2 2 2\nencoding: raw\nspacings: 0.7 0.7 1.25\n\n".as_bytes().to_vec();
    b.extend(0u8..8);
    let loaded = load(&write("u8.nrrd", &b), &Options::default()).unwrap();
    assert_eq!(loaded.volume.sample_type(), firsthit_core::SampleType::U8);
    assert_eq!(loaded.info.file_type, ScalarType::U8);
    assert!(
        loaded
            .volume
            .voxel_to_world()
            .abs_diff_eq(DAffine3::from_scale(DVec3::new(0.7, 0.7, 1.25)), 1e-12)
    );
    assert!(loaded.info.affine_source.contains("spacings"));
}

#[test]
fn raw_volumes_load_with_offset_endianness_spacing_and_origin() {
    let mut b = vec![9u8; 16];
    b.extend(ramp().iter().flat_map(|x| x.to_be_bytes()));
    let path = write("ramp-be.raw", &b);
    let spec = RawSpec {
        dims: [4, 3, 2],
        scalar: ScalarType::I16,
        endian: Endian::Big,
        spacing: [0.5, 0.75, 2.5],
        offset: 16,
        origin: [-10.0, 20.0, 30.0],
    };
    let loaded = load(&path, &Options { raw: Some(spec) }).unwrap();
    assert_eq!(
        values(&loaded.volume),
        ramp().iter().map(|&v| f32::from(v)).collect::<Vec<_>>()
    );
    assert!(
        loaded
            .volume
            .voxel_to_world()
            .abs_diff_eq(expected_affine(DVec3::ONE), 1e-12)
    );
}

/// Every malformed input gives an error naming the file and the field; none panics.
#[test]
fn malformed_inputs_give_one_clear_error_each() {
    let body = le(&ramp());
    let with_body = |h: &str| {
        let mut v = h.as_bytes().to_vec();
        v.extend(&body);
        v
    };
    let base = "endian: little\nencoding: raw\nspace: LPS\n";
    let cases: Vec<(&str, Vec<u8>, &str)> = vec![
        ("bad-magic.nrrd", b"NRRX0004\n\n".to_vec(), "magic"),
        ("empty.nrrd", Vec::new(), "magic"),
        (
            "truncated.nrrd",
            {
                let mut v = with_body(&header(&format!("{base}\n")));
                v.truncate(v.len() - 5);
                v
            },
            "sizes",
        ),
        (
            "no-type.nrrd",
            with_body("NRRD0004\ndimension: 3\nsizes: 4 3 2\nendian: little\nencoding: raw\n\n"),
            "type",
        ),
        (
            "weird-type.nrrd",
            with_body("NRRD0004\ntype: quaternion\ndimension: 3\nsizes: 4 3 2\nencoding: raw\n\n"),
            "type",
        ),
        (
            "4d.nrrd",
            with_body(
                "NRRD0004\ntype: short\ndimension: 4\nsizes: 4 3 2 1\nendian: little\nencoding: raw\n\n",
            ),
            "dimension",
        ),
        (
            "zero-size.nrrd",
            with_body(
                "NRRD0004\ntype: short\ndimension: 3\nsizes: 4 0 2\nendian: little\nencoding: raw\n\n",
            ),
            "sizes",
        ),
        (
            "absurd-size.nrrd",
            with_body(
                "NRRD0004\ntype: short\ndimension: 3\nsizes: 16000000 16000000 16000000\nendian: little\nencoding: raw\n\n",
            ),
            "sizes",
        ),
        (
            "absurd-gzip.nrrd",
            {
                let mut v = "NRRD0004\ntype: short\ndimension: 3\nsizes: 4000 4000 4000\nendian: little\nencoding: gzip\n\n".as_bytes().to_vec();
                v.extend(gzip(&body));
                v
            },
            "sizes",
        ),
        (
            "short-gzip.nrrd",
            {
                let mut v = header("endian: little\nencoding: gzip\n\n").into_bytes();
                v.extend(gzip(&body[..10]));
                v
            },
            "data",
        ),
        (
            "broken-gzip.nrrd",
            {
                let mut v = header("endian: little\nencoding: gzip\n\n").into_bytes();
                let mut g = gzip(&body);
                let n = g.len();
                g[n / 2] ^= 0xFF;
                g[n / 2 + 1] ^= 0xFF;
                v.extend(g);
                v
            },
            "data",
        ),
        (
            "no-endian.nrrd",
            with_body(&header("encoding: raw\n\n")),
            "endian",
        ),
        (
            "negative-spacing.nrrd",
            with_body(&header(&format!("{base}spacings: 1 -1 1\n\n"))),
            "spacings",
        ),
        (
            "nan-spacing.nrrd",
            with_body(&header(&format!("{base}spacings: 1 nan 1\n\n"))),
            "spacings",
        ),
        (
            "zero-direction.nrrd",
            with_body(&header(&format!(
                "{base}space directions: (1,0,0) (0,0,0) (0,0,1)\n\n"
            ))),
            "space directions",
        ),
        (
            "flat-directions.nrrd",
            with_body(&header(&format!(
                "{base}space directions: (1,0,0) (2,0,0) (0,0,1)\n\n"
            ))),
            "space directions",
        ),
        (
            "nan-origin.nrrd",
            with_body(&header(&format!("{base}space origin: (0,nan,0)\n\n"))),
            "space origin",
        ),
        (
            "garbage-line.nrrd",
            with_body(&header(&format!("{base}this is not a field\n\n"))),
            "header",
        ),
        ("no-blank-line.nrrd", header(base).into_bytes(), "header"),
        (
            "missing-data-file.nhdr",
            header(&format!("{base}data file: nowhere.raw\n")).into_bytes(),
            "nowhere.raw",
        ),
        (
            "ascii-short.nrrd",
            header("encoding: ascii\n\n1 2 3\n").into_bytes(),
            "sizes",
        ),
        (
            "ascii-junk.nrrd",
            header(&format!("encoding: ascii\n\n{}x\n", "1 ".repeat(23))).into_bytes(),
            "data",
        ),
        (
            "ascii-overflow.nrrd",
            header(&format!("encoding: ascii\n\n{}99999\n", "1 ".repeat(23))).into_bytes(),
            "data",
        ),
        (
            "skip-past-end.nrrd",
            with_body(&header(&format!("{base}byte skip: 1000\n\n"))),
            "sizes",
        ),
        (
            "bad-skip.nrrd",
            with_body(&header(&format!("{base}byte skip: -7\n\n"))),
            "byte skip",
        ),
        (
            "binary-header.nrrd",
            b"NRRD0004\ntype: short\n\xff\xfe\n\n".to_vec(),
            "header",
        ),
    ];
    for (name, bytes, field) in cases {
        let path = write(name, &bytes);
        match load(&path, &Options::default()) {
            Ok(_) => panic!("{name} loaded"),
            Err(e) => {
                let msg = e.to_string();
                assert!(
                    msg.contains(name),
                    "{name}: message {msg:?} does not name the file"
                );
                assert!(
                    msg.contains(field),
                    "{name}: message {msg:?} does not name {field:?}"
                );
                assert!(!msg.contains('\n'), "{name}: message spans lines: {msg:?}");
            }
        }
    }
}

#[test]
fn malformed_raw_specs_give_one_clear_error_each() {
    let path = write("small.raw", &[0u8; 100]);
    let spec = |dims, spacing, offset| RawSpec {
        dims,
        scalar: ScalarType::I16,
        endian: Endian::Little,
        spacing,
        offset,
        origin: [0.0; 3],
    };
    let cases = [
        (spec([10, 10, 10], [1.0; 3], 0), "--raw-dims"),
        (spec([5, 5, 2], [1.0; 3], 1), "--raw-dims"),
        (spec([usize::MAX / 2, 4, 4], [1.0; 3], 0), "--raw-dims"),
        (spec([5, 5, 2], [1.0, 0.0, 1.0], 0), "--raw-spacing"),
        (spec([5, 5, 2], [1.0, f64::NAN, 1.0], 0), "--raw-spacing"),
        (spec([0, 5, 2], [1.0; 3], 0), "--raw-dims"),
    ];
    for (s, field) in cases {
        let e = load(
            &path,
            &Options {
                raw: Some(s.clone()),
            },
        )
        .err()
        .unwrap_or_else(|| panic!("{s:?} loaded"));
        let msg = e.to_string();
        assert!(
            msg.contains("small.raw") && msg.contains(field),
            "{s:?}: {msg}"
        );
    }
    assert!(matches!(
        load(
            &dir().join("absent.raw"),
            &Options {
                raw: Some(spec([1, 1, 1], [1.0; 3], 0))
            }
        ),
        Err(Error::Io { .. })
    ));
}
