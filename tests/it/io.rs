//! The loaders on files written here: every encoding and layout the NRRD reader claims, raw
//! volumes, and a collection of malformed inputs that must each give one clear error.

use firsthit_core::{
    AnyVolume, Volume,
    glam::{DAffine3, DMat3, DVec3},
    with_volume,
};
use firsthit_io::jpegls::DecodeError;
use firsthit_io::{Endian, Error, Options, RawSpec, ScalarType, load};
use std::io::Write;
use std::path::{Path, PathBuf};

/// The running test's scratch folder, its own and removed when the test ends.
fn dir() -> PathBuf {
    firsthit_tests::scratch_dir()
}

pub(crate) fn write(name: &str, bytes: &[u8]) -> PathBuf {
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

pub(crate) fn values(v: &AnyVolume) -> Vec<f32> {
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

    // Hex: two digits a byte, either case, whitespace anywhere between them.
    let digits: String = le(&ramp()).iter().map(|b| format!("{b:02X}")).collect();
    let spaced: Vec<String> = digits
        .as_bytes()
        .chunks(7)
        .map(|c| String::from_utf8_lossy(c).to_lowercase())
        .collect();
    let hex = header(&format!(
        "endian: little\nencoding: hex\nspace: LPS\n{DIRECTIONS}\n{}\n",
        spaced.join("\n ")
    ));
    check_ramp(&write("hex.nrrd", hex.as_bytes()), lps);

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

/// `Options::crop` keeps a box of voxels where they lay: the ramp's i 1..3, j 1.., k 0..2
/// holds i + 10 j + 100 k - 50 there, its affine moved to voxel (1, 1, 0), `Info` saying so.
#[test]
fn a_crop_keeps_its_voxels_where_they_lay() {
    let path = write(
        "crop.nrrd",
        &[
            header(&format!(
                "endian: little\nencoding: raw\nspace: LPS\n{DIRECTIONS}\n"
            ))
            .into_bytes(),
            le(&ramp()),
        ]
        .concat(),
    );
    let options = Options {
        crop: Some(firsthit_io::Crop([(1, Some(3)), (1, None), (0, Some(2))])),
        ..Options::default()
    };
    let loaded = load(&path, &options).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(loaded.volume.dims(), [2, 2, 2]);
    let mut want = Vec::new();
    for k in 0..2 {
        for j in 1..3 {
            for i in 1..3 {
                want.push((i + 10 * j + 100 * k - 50) as f32);
            }
        }
    }
    assert_eq!(values(&loaded.volume), want);
    let e = expected_affine(DVec3::ONE);
    let moved = DAffine3 {
        translation: e.transform_point3(DVec3::new(1.0, 1.0, 0.0)),
        ..e
    };
    assert!(loaded.volume.voxel_to_world().abs_diff_eq(moved, 1e-12));
    assert_eq!(loaded.info.voxel_to_world, loaded.volume.voxel_to_world());
    assert!(
        loaded
            .info
            .warnings
            .iter()
            .any(|w| w == "cropped to voxels i 1..3, j 1..3, k 0..2 of 4x3x2 (--crop 1:3,1:,0:2)"),
        "{:?}",
        loaded.info.warnings
    );
    let beyond = Options {
        crop: Some(firsthit_io::Crop([(0, None), (2, None), (0, None)])),
        ..Options::default()
    };
    assert_refused("crop.nrrd", load(&path, &beyond), "--crop");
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

/// Units are millimetres whatever a header writes: `space units` scale the directions and the
/// origin, `units` the spacings; units not known are taken as mm aloud. A header with both
/// spacings and space directions is refused (the format gives an axis one or the other), and
/// directions without a space are taken as LPS aloud. (cm and m were once read as mm.)
#[test]
fn nrrd_units_are_converted_and_conflicting_geometry_refused() {
    let load_header = |name: &str, fields: &str| {
        let mut b = header(&format!("endian: little\nencoding: raw\n{fields}\n")).into_bytes();
        b.extend(le(&ramp()));
        load(&write(name, &b), &Options::default())
    };
    let cm = load_header(
        "space-cm.nrrd",
        "space: LPS\nspace directions: (0.05,0,0) (0,0.075,0) (0,0,0.25)\nspace origin: (-1,2,3)\nspace units: \"cm\" \"cm\" \"cm\"\n",
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let a = cm.volume.voxel_to_world();
    assert!(a.abs_diff_eq(expected_affine(DVec3::ONE), 1e-12), "{a:?}");
    assert!(cm.info.warnings.is_empty(), "{:?}", cm.info.warnings);

    let m = load_header(
        "spacings-m.nrrd",
        "spacings: 0.0005 0.00075 0.0025\nunits: m m m\n",
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let want = DAffine3::from_scale(DVec3::new(0.5, 0.75, 2.5));
    assert!(m.volume.voxel_to_world().abs_diff_eq(want, 1e-12));

    let furlongs = load_header(
        "furlongs.nrrd",
        "spacings: 1 1 1\nunits: furlong furlong furlong\n",
    )
    .unwrap_or_else(|e| panic!("{e}"));
    assert!(
        furlongs
            .info
            .warnings
            .iter()
            .any(|w| w.contains("units furlong furlong furlong taken as mm")),
        "{:?}",
        furlongs.info.warnings
    );

    let both = load_header(
        "both.nrrd",
        &format!("space: LPS\n{DIRECTIONS}spacings: 5 5 5\n"),
    );
    let Err(e) = both else {
        panic!("spacings beside space directions loaded")
    };
    let msg = e.to_string();
    assert!(
        msg.contains("both.nrrd: spacings \"5 5 5\" is given beside space directions"),
        "{msg}"
    );
    // NaN spacings say "none": allowed beside directions.
    load_header(
        "nan.nrrd",
        &format!("space: LPS\n{DIRECTIONS}spacings: nan nan nan\n"),
    )
    .unwrap_or_else(|e| panic!("{e}"));

    // A direction of no length is named by its axis.
    let flat = load_header(
        "flat.nrrd",
        "space: LPS\nspace directions: (1,0,0) (0,0,0) (0,0,1)\n",
    );
    let Err(e) = flat else {
        panic!("a direction of no length loaded")
    };
    let msg = e.to_string();
    assert!(
        msg.contains("axis 1's direction [0.0, 0.0, 0.0] has no length"),
        "{msg}"
    );

    let spaceless = load_header("spaceless.nrrd", DIRECTIONS).unwrap_or_else(|e| panic!("{e}"));
    assert!(
        spaceless
            .volume
            .voxel_to_world()
            .abs_diff_eq(expected_affine(DVec3::ONE), 1e-12)
    );
    assert!(
        spaceless.info.warnings.iter().any(|w| w.contains(
            "space directions without a space: the orientation is unknown; taken as LPS"
        )),
        "{:?}",
        spaceless.info.warnings
    );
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
    let loaded = load(
        &path,
        &Options {
            raw: Some(spec),
            frame: 0,
            series: None,
            crop: None,
        },
    )
    .unwrap();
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

/// Every `--raw-type` in both byte orders, at an odd offset with bytes after the volume, and
/// a volume larger than one read block (the reader fills blocks in parallel).
#[test]
fn raw_every_type_and_byte_order_reads_the_same_values() {
    // (type, bytes of value i in (little, big) order, the value the volume holds)
    type Case = (ScalarType, fn(i64) -> (Vec<u8>, Vec<u8>), fn(i64) -> f32);
    macro_rules! case {
        ($scalar:ident, $t:ty, $value:expr) => {
            (
                ScalarType::$scalar,
                |i| {
                    let v = $value(i) as $t;
                    (v.to_le_bytes().to_vec(), v.to_be_bytes().to_vec())
                },
                |i| ($value(i) as $t) as f32,
            )
        };
    }
    let cases: [Case; 8] = [
        case!(I8, i8, |i: i64| i % 200 - 100),
        case!(U8, u8, |i: i64| i % 256),
        case!(I16, i16, |i: i64| i % 60000 - 30000),
        case!(U16, u16, |i: i64| i % 65536),
        case!(I32, i32, |i: i64| i * 7 - 50000),
        case!(U32, u32, |i: i64| i * 13),
        case!(F32, f32, |i: i64| i as f64 * 0.25 - 7.5),
        case!(F64, f64, |i: i64| i as f64 * 0.5 - 3.0),
    ];
    for (scalar, bytes_of, value_of) in cases {
        for (endian, big) in [(Endian::Little, false), (Endian::Big, true)] {
            for dims in [[5, 4, 3], [1024, 1024, 5]] {
                let n: usize = dims.iter().product();
                // A small volume for the slow types; the large one for the kept types.
                if n > 100 && scalar.size() != 2 {
                    continue;
                }
                let mut file = vec![0xA5u8; 3];
                for i in 0..n as i64 {
                    let (le, be) = bytes_of(i);
                    file.extend(if big { be } else { le });
                }
                file.extend([1, 2, 3, 4, 5]);
                let name = format!("every-{}-{big}-{n}.raw", scalar.name());
                let spec = RawSpec {
                    dims,
                    scalar,
                    endian,
                    spacing: [1.0; 3],
                    offset: 3,
                    origin: [0.0; 3],
                };
                let loaded = load(
                    &write(&name, &file),
                    &Options {
                        raw: Some(spec),
                        ..Options::default()
                    },
                )
                .unwrap_or_else(|e| panic!("{e}"));
                let got = values(&loaded.volume);
                let bad = (0..n).find(|&i| got[i] != value_of(i as i64));
                assert_eq!(bad, None, "{name}: first wrong sample");
                assert!(
                    loaded
                        .info
                        .warnings
                        .iter()
                        .any(|w| w.contains("5 bytes after")),
                    "{name}: {:?}",
                    loaded.info.warnings
                );
            }
        }
    }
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
            "long-gzip.nrrd",
            {
                let mut v = header("endian: little\nencoding: gzip\n\n").into_bytes();
                let mut more = body.clone();
                more.extend([0u8; 6]);
                v.extend(gzip(&more));
                v
            },
            "holds 49 bytes or more, sizes need 48",
        ),
        (
            "bad-crc.nrrd",
            {
                let mut v = header("endian: little\nencoding: gzip\n\n").into_bytes();
                let mut g = gzip(&body);
                let n = g.len();
                g[n - 8] ^= 0x5a;
                v.extend(g);
                v
            },
            "gzip stream is damaged",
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
            "huge-spacing.nrrd",
            with_body(&header(&format!("{base}spacings: 1e308 1e308 1e308\n\n"))),
            "spacings make an affine that has axes too long",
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
        (
            // The header's lines after it name the data files: the first is not there.
            "list.nrrd",
            header(&format!("{base}data file: LIST\na.raw\nb.raw\n")).into_bytes(),
            "a.raw: No such file",
        ),
        (
            "endless-header.nrrd",
            header(&format!("{base}{}", "# a comment\n".repeat(100_000))).into_bytes(),
            "no blank line ending it within 1048576 bytes",
        ),
        (
            // Readers differ in which of two they take.
            "twice.nrrd",
            with_body(&header(&format!("{base}sizes: 4 3 2\n\n"))),
            "sizes is given twice",
        ),
        (
            // Two spellings of one field.
            "twice-spelt.nrrd",
            with_body(&header(&format!("{base}byte skip: 0\nbyteskip: 2\n\n"))),
            "byte skip is given twice",
        ),
        (
            "5d.nrrd",
            with_body(
                "NRRD0004\ntype: short\ndimension: 5\nsizes: 4 3 2 1 1\nendian: little\nencoding: raw\n\n",
            ),
            "dimension",
        ),
        (
            "4d-three-sizes.nrrd",
            with_body(
                "NRRD0004\ntype: short\ndimension: 4\nsizes: 4 3 2\nkinds: list domain domain domain\nendian: little\nencoding: raw\n\n",
            ),
            "sizes",
        ),
        (
            // Two axes that are not in space: which holds the frames?
            "4d-two-lists.nrrd",
            with_body(
                "NRRD0004\ntype: short\ndimension: 4\nsizes: 4 3 2 1\nkinds: list list domain domain\nendian: little\nencoding: raw\n\n",
            ),
            "kinds",
        ),
        (
            "4d-two-nones.nrrd",
            with_body(
                "NRRD0004\ntype: short\ndimension: 4\nsizes: 4 3 2 1\nspace: LPS\nspace directions: none none (1,0,0) (0,1,0)\nendian: little\nencoding: raw\n\n",
            ),
            "space directions",
        ),
        (
            // The frames along the last axis, the stream cut in the second of two: the wanted
            // first frame is whole, but the file is not.
            "4d-gzip-cut.nrrd",
            {
                let mut v = "NRRD0004\ntype: short\ndimension: 4\nsizes: 4 3 2 2\nkinds: domain domain domain list\nendian: little\nencoding: gzip\n\n".as_bytes().to_vec();
                let two = [body.clone(), body[..30].to_vec()].concat();
                v.extend(gzip(&two));
                v
            },
            "gzip stream holds 78 bytes, sizes need 96",
        ),
        (
            "bzip2.nrrd",
            with_body(&header("endian: little\nencoding: bzip2\nspace: LPS\n\n")),
            "encoding",
        ),
        (
            "hex-not-digits.nrrd",
            header(&format!(
                "endian: little\nencoding: hex\nspace: LPS\n\n00 01 0g{}",
                "0".repeat(100)
            ))
            .into_bytes(),
            "hex character 7 is 'g'",
        ),
        (
            "hex-short.nrrd",
            header(&format!(
                "endian: little\nencoding: hex\nspace: LPS\n\n{}",
                "0".repeat(95) + &" ".repeat(10)
            ))
            .into_bytes(),
            "the hex digits spell 47 bytes and a half, sizes need 48",
        ),
        (
            "four-directions.nrrd",
            with_body(&header(&format!(
                "{base}space directions: none (1,0,0) (0,1,0) (0,0,1)\n\n"
            ))),
            "space directions",
        ),
    ];
    for (name, bytes, field) in cases {
        assert_refused(name, load(&write(name, &bytes), &Options::default()), field);
    }
    // Options only other formats read are refused, not ignored.
    let good = write("good.nrrd", &with_body(&header(&format!("{base}\n"))));
    assert!(load(&good, &Options::default()).is_ok());
    let frame = Options {
        frame: 2,
        ..Options::default()
    };
    assert_refused("good.nrrd", load(&good, &frame), "--frame");
    let series = Options {
        series: Some("1.2.3".into()),
        ..Options::default()
    };
    assert_refused("good.nrrd", load(&good, &series), "--series");
    // A file that is not there is reported as missing, whatever the options.
    let absent = dir().join("absent.nrrd");
    assert!(matches!(load(&absent, &frame), Err(Error::Io { .. })));
    assert!(matches!(load(&absent, &series), Err(Error::Io { .. })));
}

/// Data in several files, as `data file: LIST [SUBDIM]` and `data file: FORMAT MIN MAX STEP
/// [SUBDIM]` name them: the ramp's two slices a file each (by default, one axis fewer than
/// the file's), in raw, gzip, ascii and hex, a step down, `%03d`; a 4-D file's two frames a
/// file each; and, refused by name, a count of files that does not fit the sizes, a subdim
/// beyond the dimension, a format without a number, a file missing, one too short.
#[test]
fn nrrd_data_in_several_files_is_read_in_their_order() {
    let lps = DVec3::ONE;
    let slices: Vec<Vec<i16>> = ramp().chunks(12).map(<[i16]>::to_vec).collect();
    let geometry = format!("space: LPS\n{DIRECTIONS}");
    write("multi-0.raw", &le(&slices[0]));
    write("multi-1.raw", &le(&slices[1]));
    check_ramp(
        &write(
            "multi.nhdr",
            header(&format!(
                "endian: little\nencoding: raw\n{geometry}data file: multi-%d.raw 0 1 1\n"
            ))
            .as_bytes(),
        ),
        lps,
    );
    // One file whose name holds spaces (and no number to print).
    write("my ramp.raw", &le(&ramp()));
    check_ramp(
        &write(
            "spaced.nhdr",
            header(&format!(
                "endian: little\nencoding: raw\n{geometry}data file: my ramp.raw\n"
            ))
            .as_bytes(),
        ),
        lps,
    );
    // Counting down, in files of three digits, gzipped.
    let gz = |v: &[i16]| gzip(&le(v));
    write("down-001.raw.gz", &gz(&slices[0]));
    write("down-000.raw.gz", &gz(&slices[1]));
    check_ramp(
        &write(
            "down.nhdr",
            header(&format!(
                "endian: little\nencoding: gzip\n{geometry}data file: down-%03d.raw.gz 1 0 -1 2\n"
            ))
            .as_bytes(),
        ),
        lps,
    );
    let text = |v: &[i16]| {
        let words: Vec<String> = v.iter().map(i16::to_string).collect();
        format!("# a line\n{}\n", words.join(" "))
    };
    write("text-a.txt", text(&slices[0]).as_bytes());
    write("text-b.txt", text(&slices[1]).as_bytes());
    check_ramp(
        &write(
            "list.nhdr",
            header(&format!(
                "encoding: ascii\nline skip: 1\n{geometry}data file: LIST\ntext-a.txt\ntext-b.txt\n"
            ))
            .as_bytes(),
        ),
        lps,
    );
    let hex = |v: &[i16]| {
        le(v)
            .iter()
            .map(|b| format!("{b:02x} "))
            .collect::<String>()
    };
    write("hex-a.txt", hex(&slices[0]).as_bytes());
    write("hex-b.txt", hex(&slices[1]).as_bytes());
    check_ramp(
        &write(
            "hex-list.nhdr",
            header(&format!(
                "endian: little\nencoding: hex\n{geometry}data file: LIST 2\nhex-a.txt\nhex-b.txt\n"
            ))
            .as_bytes(),
        ),
        lps,
    );
    // A 4-D file of two frames along its last axis, a file each (the default subdim, 3).
    write("frame-a.raw", &le(&ramp()));
    write(
        "frame-b.raw",
        &le(&ramp().iter().map(|v| v + 1000).collect::<Vec<_>>()),
    );
    let four = write(
        "frames.nhdr",
        "NRRD0004\ntype: short\ndimension: 4\nsizes: 4 3 2 2\nkinds: domain domain domain list\nendian: little\nencoding: raw\nspace: LPS\nspace directions: (0.5,0,0) (0,0.75,0) (0,0,2.5) none\nspace origin: (-10,20,30)\ndata file: LIST\nframe-a.raw\nframe-b.raw\n".as_bytes(),
    );
    let second = load(
        &four,
        &Options {
            frame: 1,
            ..Options::default()
        },
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let want: Vec<f32> = ramp().iter().map(|&v| f32::from(v + 1000)).collect();
    assert_eq!(values(&second.volume), want);
    // Only the frame's file is read: frame 0's missing, frame 1 still loads.
    let missing = write(
        "frames-missing.nhdr",
        "NRRD0004\ntype: short\ndimension: 4\nsizes: 4 3 2 2\nkinds: domain domain domain list\nendian: little\nencoding: raw\ndata file: LIST\nnot-there.raw\nframe-b.raw\n".as_bytes(),
    );
    let second = load(
        &missing,
        &Options {
            frame: 1,
            ..Options::default()
        },
    )
    .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(values(&second.volume), want);
    assert_refused(
        "not-there.raw",
        load(&missing, &Options::default()),
        "No such file",
    );
    // Found by a review: a list or a format that names one file (a subdim of the dimension,
    // or a run of one, counting down too) read the field's text as the name; every axis in
    // each file, files that are slabs of the slowest axis; the list ends at an empty line.
    write("whole-0.raw", &le(&ramp()));
    for (name, file) in [
        ("one-listed.nhdr", "LIST 3\nwhole-0.raw\n"),
        ("one-printed.nhdr", "whole-%d.raw 0 0 1 3\n"),
        ("one-down.nhdr", "whole-%d.raw 0 0 -1 3\n"),
        (
            "slabs.nhdr",
            "LIST 3\nmulti-0.raw\nmulti-1.raw\n\n# a comment, not a file\n",
        ),
    ] {
        check_ramp(
            &write(
                name,
                header(&format!(
                    "endian: little\nencoding: raw\n{geometry}data file: {file}"
                ))
                .as_bytes(),
            ),
            lps,
        );
    }
    assert_refused(
        "three-slabs.nhdr",
        load(
            &write(
                "three-slabs.nhdr",
                header(&format!("endian: little\nencoding: raw\n{geometry}data file: LIST 3\nmulti-0.raw\nmulti-1.raw\nwhole-0.raw\n")).as_bytes(),
            ),
            &Options::default(),
        ),
        "names 3 files; sizes [4, 3, 2] with 3 axes to a file need a number of files that divides 2",
    );
    for (name, file, needle) in [
        (
            "three.nhdr",
            "multi-%d.raw 0 2 1",
            "names 3 files; sizes [4, 3, 2] with 2 axes to a file need 2",
        ),
        (
            "subdim.nhdr",
            "multi-%d.raw 0 1 1 4",
            "subdim 4 is not 1 to 3",
        ),
        (
            "no-number.nhdr",
            "multi-%s.raw 0 1 1",
            "is not a name with one %d, %i or %u in it",
        ),
        (
            "backwards.nhdr",
            "multi-%d.raw 1 0 1",
            "from 1 to 0 by 1 is not a run",
        ),
        ("missing.nhdr", "multi-%d.raw 1 2 1", "multi-2.raw"),
        ("empty-list.nhdr", "LIST", "names 0 files"),
    ] {
        let nhdr = write(
            name,
            header(&format!(
                "endian: little\nencoding: raw\n{geometry}data file: {file}\n"
            ))
            .as_bytes(),
        );
        assert_refused(name, load(&nhdr, &Options::default()), needle);
    }
    write("short-1.raw", &le(&slices[1][..11]));
    write("short-0.raw", &le(&slices[0]));
    let nhdr = write(
        "short.nhdr",
        header(&format!(
            "endian: little\nencoding: raw\n{geometry}data file: short-%d.raw 0 1 1\n"
        ))
        .as_bytes(),
    );
    assert_refused("short-1.raw", load(&nhdr, &Options::default()), "holds 22");
}

/// 4-D headers as a review wrote them: kinds that say nothing (`???`) leave the choice to a
/// nan spacing; kinds in capitals; quoted units holding a space; a frame axis of one frame
/// (no note of frames); and, refused by name, kinds that disagree with the none direction,
/// per-axis fields of three entries, a shape whose product overflows, hex digits beyond the
/// data.
#[test]
fn nrrd_4d_headers_are_read_as_teem_reads_them() {
    // 2 x 4 x 3 x 2 u8: 48 bytes, frames along axis 0 (byte i is frame i % 2).
    let body: Vec<u8> = (0..48u8).collect();
    let file = |name: &str, fields: &str| {
        let mut b = format!(
            "NRRD0004\ntype: uchar\ndimension: 4\nsizes: 2 4 3 2\n{fields}encoding: raw\n\n"
        )
        .into_bytes();
        b.extend(&body);
        write(name, &b)
    };
    let frame1 = Options {
        frame: 1,
        ..Options::default()
    };
    let odd: Vec<f32> = (0..24).map(|i| (2 * i + 1) as f32).collect();
    for (name, fields) in [
        (
            "4d-unknown-kinds.nrrd",
            "kinds: ??? domain domain domain\nspacings: nan 0.5 0.5 2\n",
        ),
        (
            "4d-capitals.nrrd",
            "kinds: LIST DOMAIN DOMAIN DOMAIN\nspacings: nan 0.5 0.5 2\n",
        ),
        (
            "4d-quoted-units.nrrd",
            "kinds: time domain domain domain\nspacings: 40 0.5 0.5 2\nunits: \"milli seconds\" \"mm\" \"mm\" \"mm\"\n",
        ),
    ] {
        let loaded = load(&file(name, fields), &frame1).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(loaded.volume.dims(), [4, 3, 2], "{name}");
        assert_eq!(values(&loaded.volume), odd, "{name}");
        let want = DAffine3::from_scale(DVec3::new(0.5, 0.5, 2.0));
        assert!(
            loaded.volume.voxel_to_world().abs_diff_eq(want, 1e-12),
            "{name}"
        );
        assert!(
            loaded
                .info
                .warnings
                .iter()
                .all(|w| !w.contains("taken as mm")),
            "{name}: {:?}",
            loaded.info.warnings
        );
    }
    // One frame: no note of frames, and the count said as one.
    let mut one = "NRRD0004\ntype: uchar\ndimension: 4\nsizes: 4 3 2 1\nkinds: domain domain domain list\nencoding: raw\n\n".as_bytes().to_vec();
    one.extend(&body[..24]);
    let loaded = load(&write("4d-one-frame.nrrd", &one), &Options::default()).unwrap();
    assert!(
        loaded.info.format.ends_with("4-D (1 frame along axis 3)"),
        "{}",
        loaded.info.format
    );
    assert!(
        loaded
            .info
            .warnings
            .iter()
            .all(|w| !w.starts_with("frame ")),
        "{:?}",
        loaded.info.warnings
    );
    for (name, fields, needle) in [
        (
            "4d-kinds-disagree.nrrd",
            "kinds: domain domain domain list\nspace: LPS\nspace directions: none (1,0,0) (0,1,0) (0,0,1)\n",
            "kinds \"domain domain domain list\": disagree with the space directions, whose none is axis 0's",
        ),
        (
            "4d-three-spacings.nrrd",
            "kinds: list domain domain domain\nspacings: 1 2 3\n",
            "spacings \"1 2 3\" is not 4 numbers, one per axis",
        ),
        (
            "4d-three-units.nrrd",
            "kinds: list domain domain domain\nspacings: nan 1 2 3\nunits: cm cm cm\n",
            "units \"cm cm cm\" is not 4 units, one per axis",
        ),
    ] {
        assert_refused(name, load(&file(name, fields), &Options::default()), needle);
    }
    let huge = "NRRD0004\ntype: uchar\ndimension: 4\nsizes: 16777216 16777216 16 16777216\nkinds: list domain domain domain\nencoding: raw\n\n";
    assert_refused(
        "4d-overflow.nrrd",
        load(
            &write("4d-overflow.nrrd", huge.as_bytes()),
            &Options::default(),
        ),
        "sizes [16777216, 16777216, 16, 16777216] overflows",
    );
    let digits: String = body.iter().map(|b| format!("{b:02x}")).collect();
    let hex = format!(
        "NRRD0004\ntype: uchar\ndimension: 4\nsizes: 2 4 3 2\nkinds: list domain domain domain\nencoding: hex\n\n{digits}\n00\n"
    );
    assert_refused(
        "4d-hex-more.nrrd",
        load(
            &write("4d-hex-more.nrrd", hex.as_bytes()),
            &Options::default(),
        ),
        "holds more than the 48 bytes sizes need: hex character 97 is '0'",
    );
}

/// Found by the nrrd fuzz target on the first 4-D reader (a bug in the code): a 4-D header
/// whose space directions or kinds list other than four axes, none of them the frame axis,
/// was read as naming axis `usize::MAX` and panicked indexing the sizes.
#[test]
fn regression_nrrd_fuzz_4d_directions_or_kinds_of_other_than_four_axes_are_an_error() {
    let body = le(&ramp());
    for (name, field, line) in [
        (
            "4d-two-directions.nrrd",
            "space directions",
            "space: LPS\nspace directions: (0.67,0.86,0) (0,0,2.5)",
        ),
        (
            "4d-three-directions.nrrd",
            "space directions",
            "space: LPS\nspace directions: (1,0,0) (0,1,0) (0,0,1)",
        ),
        (
            "4d-three-kinds.nrrd",
            "kinds",
            "kinds: domain domain domain",
        ),
        (
            "4d-five-kinds.nrrd",
            "kinds",
            "kinds: list domain domain domain domain",
        ),
    ] {
        let mut bytes = format!(
            "NRRD0004\ntype: short\ndimension: 4\nsizes: 4 3 2 1\n{line}\nendian: little\nencoding: raw\n\n"
        )
        .into_bytes();
        bytes.extend(&body);
        assert_refused(name, load(&write(name, &bytes), &Options::default()), field);
    }
}

/// `result` is an error of one line naming the file `name` and `field`.
pub(crate) fn assert_refused<T>(name: &str, result: Result<T, Error>, field: &str) {
    let Err(e) = result else {
        panic!("{name} loaded")
    };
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
        // The offset, not the dims, overflows.
        (
            spec([5, 5, 2], [1.0; 3], u64::MAX),
            "--raw-offset 18446744073709551615",
        ),
    ];
    for (s, field) in cases {
        let e = load(
            &path,
            &Options {
                raw: Some(s.clone()),
                frame: 0,
                series: None,
                crop: None,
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
                raw: Some(spec([1, 1, 1], [1.0; 3], 0)),
                frame: 0,
                series: None,
                crop: None,
            }
        ),
        Err(Error::Io { .. })
    ));
}

/// A NIfTI-1 single file of 4 x 3 x 2 i16 (the ramp), with the given header overrides.
fn nifti1(edit: impl FnOnce(&mut [u8])) -> Vec<u8> {
    let mut h = vec![0u8; 352];
    h[0..4].copy_from_slice(&348i32.to_le_bytes());
    for (i, d) in [3i16, 4, 3, 2, 1, 1, 1, 1].iter().enumerate() {
        h[40 + 2 * i..42 + 2 * i].copy_from_slice(&d.to_le_bytes());
    }
    h[70..72].copy_from_slice(&4i16.to_le_bytes()); // datatype int16
    h[72..74].copy_from_slice(&16i16.to_le_bytes()); // bitpix
    for (i, p) in [1.0f32, 0.5, 0.75, 2.5].iter().enumerate() {
        h[76 + 4 * i..80 + 4 * i].copy_from_slice(&p.to_le_bytes());
    }
    h[108..112].copy_from_slice(&352f32.to_le_bytes()); // vox_offset
    h[254..256].copy_from_slice(&1i16.to_le_bytes()); // sform_code
    let rows = [
        [-0.5f32, 0.0, 0.0, 10.0],
        [0.0, -0.75, 0.0, -20.0],
        [0.0, 0.0, 2.5, 30.0],
    ];
    for (r, row) in rows.iter().enumerate() {
        for (c, v) in row.iter().enumerate() {
            let at = 280 + 16 * r + 4 * c;
            h[at..at + 4].copy_from_slice(&v.to_le_bytes());
        }
    }
    h[344..348].copy_from_slice(b"n+1\0");
    edit(&mut h);
    h.extend(le(&ramp()));
    h
}

/// A NIfTI-2 header of 540 bytes with `magic`: 4 x 3 x 2 i16 (the ramp's), pixdim 1, no
/// sform or qform, `vox_offset` 0.
fn nifti2(magic: &[u8; 8]) -> Vec<u8> {
    let mut h = vec![0u8; 540];
    h[0..4].copy_from_slice(&540i32.to_le_bytes());
    h[4..12].copy_from_slice(magic);
    h[12..14].copy_from_slice(&4i16.to_le_bytes()); // int16
    h[14..16].copy_from_slice(&16i16.to_le_bytes());
    for (i, d) in [3i64, 4, 3, 2, 1, 1, 1, 1].iter().enumerate() {
        h[16 + 8 * i..24 + 8 * i].copy_from_slice(&d.to_le_bytes());
    }
    for i in 0..8 {
        h[104 + 8 * i..112 + 8 * i].copy_from_slice(&1f64.to_le_bytes());
    }
    h
}

fn set_i16(h: &mut [u8], at: usize, v: i16) {
    h[at..at + 2].copy_from_slice(&v.to_le_bytes());
}

fn set_f32(h: &mut [u8], at: usize, v: f32) {
    h[at..at + 4].copy_from_slice(&v.to_le_bytes());
}

#[test]
fn a_hand_made_nifti_loads_in_lps() {
    let loaded = load(&write("hand.nii", &nifti1(|_| {})), &Options::default())
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(
        values(&loaded.volume),
        ramp().iter().map(|&v| f32::from(v)).collect::<Vec<_>>()
    );
    // The sform is RAS with x and y negated: LPS is the ramp's expected affine.
    assert!(
        loaded
            .volume
            .voxel_to_world()
            .abs_diff_eq(expected_affine(DVec3::ONE), 1e-6),
        "{:?}",
        loaded.volume.voxel_to_world()
    );
}

/// A file that does not say how it lies in the patient is placed by convention, aloud
/// (found by a review: a NIfTI with both form codes 0 and a NRRD without a space loaded
/// without a word, where DICOM without ImageOrientationPatient warns): left and right may be
/// swapped. A file that does say gets no such warning.
#[test]
fn a_file_without_an_orientation_says_so() {
    let unknown = |loaded: &firsthit_io::Loaded| {
        loaded.info.warnings.iter().any(|w| {
            w.contains("the orientation is unknown") && w.contains("left and right may be swapped")
        })
    };
    let formless = load(
        &write("formless.nii", &nifti1(|h| set_i16(h, 254, 0))),
        &Options::default(),
    )
    .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(formless.info.affine_source, "pixdim (no sform or qform)");
    assert!(unknown(&formless), "{:?}", formless.info.warnings);
    let placed = load(&write("placed.nii", &nifti1(|_| {})), &Options::default())
        .unwrap_or_else(|e| panic!("{e}"));
    assert!(!unknown(&placed), "{:?}", placed.info.warnings);

    let nrrd = |name: &str, space: &str| {
        let mut b = format!(
            "NRRD0005\ntype: uchar\ndimension: 3\nsizes: 2 2 2\nencoding: raw\n{space}spacings: 0.7 0.7 1.25\n\n"
        )
        .into_bytes();
        b.extend(0u8..8);
        load(&write(name, &b), &Options::default()).unwrap_or_else(|e| panic!("{e}"))
    };
    let spaceless = nrrd("spaceless-spacings.nrrd", "");
    assert!(unknown(&spaceless), "{:?}", spaceless.info.warnings);
    assert_eq!(spaceless.info.space, firsthit_io::Space::Unknown);
    let lps = nrrd("lps-spacings.nrrd", "space: LPS\n");
    assert!(!unknown(&lps), "{:?}", lps.info.warnings);
    assert_eq!(lps.info.space, firsthit_io::Space::Scanner);
    assert_eq!(formless.info.space, firsthit_io::Space::Unknown);
}

/// A NIfTI file's space (its sform's code, else its qform's) is read and written back by
/// `convert`'s writer in both forms (found by a review: an MNI template, code 4, came out as
/// scanner coordinates, code 1); codes NIfTI does not define are the scanner's; both codes
/// 0 (pixdim) an unknown space, written as the scanner's.
#[test]
fn a_nifti_files_template_space_is_kept() {
    let codes = |bytes: &[u8]| {
        let code = |at: usize| i16::from_le_bytes([bytes[at], bytes[at + 1]]);
        (code(252), code(254))
    };
    for (sform, qform, space) in [
        (4, 0, firsthit_io::Space::Mni152),
        (3, 1, firsthit_io::Space::Talairach),
        (0, 2, firsthit_io::Space::Aligned),
        (1, 0, firsthit_io::Space::Scanner),
        (9, 0, firsthit_io::Space::Scanner),
        (0, 0, firsthit_io::Space::Unknown),
    ] {
        let name = format!("space-{sform}-{qform}.nii");
        let file = nifti1(|h| {
            set_i16(h, 254, sform);
            set_i16(h, 252, qform);
        });
        let loaded =
            load(&write(&name, &file), &Options::default()).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(loaded.info.space, space, "{name}");
        let out = dir().join(format!("{name}.out.nii"));
        firsthit_io::write_nifti1(&loaded.volume, loaded.info.space, &out, true)
            .unwrap_or_else(|e| panic!("{e}"));
        let code = space.nifti_code();
        assert_eq!(codes(&std::fs::read(&out).unwrap()), (code, code), "{name}");
        // Unknown is written as the scanner's (its placement kept), and so read back.
        let back = match space {
            firsthit_io::Space::Unknown => firsthit_io::Space::Scanner,
            other => other,
        };
        assert_eq!(
            load(&out, &Options::default()).unwrap().info.space,
            back,
            "{name}: read back"
        );
    }
}

/// Found by a review against nibabel and SimpleITK (a bug in the code): `xyzt_units` was
/// ignored, so a file in metres came out 1000 times too small. Its spatial unit (the low
/// three bits) now scales the affine to mm, aloud; mm, unknown and the time bits change
/// nothing. NIfTI-1 (a byte at 123) and NIfTI-2 (an int at 500) alike.
#[test]
fn nifti_spatial_units_are_converted_to_mm() {
    let unit = |name: &str, code: u8| {
        let loaded = load(
            &write(name, &nifti1(|h| h[123] = code)),
            &Options::default(),
        )
        .unwrap_or_else(|e| panic!("{e}"));
        (
            loaded.volume.voxel_to_world(),
            loaded.info.warnings.join("; "),
        )
    };
    let mm = expected_affine(DVec3::ONE);
    let scaled = |k: f64| DAffine3::from_mat3_translation(mm.matrix3 * k, mm.translation * k);
    for (name, code, k, note) in [
        ("unit-unknown.nii", 0u8, 1.0, None),
        ("unit-mm.nii", 2, 1.0, None),
        ("unit-mm-seconds.nii", 2 | 8, 1.0, None),
        ("unit-m.nii", 1, 1000.0, Some("metres, converted to mm")),
        (
            "unit-um-ms.nii",
            3 | 16,
            0.001,
            Some("microns, converted to mm"),
        ),
        (
            "unit-odd.nii",
            5 | 8,
            1.0,
            Some("xyzt_units 13: spatial code 5 is no unit; mm assumed"),
        ),
    ] {
        let (affine, warnings) = unit(name, code);
        assert!(
            affine.abs_diff_eq(scaled(k), 1e-9),
            "{name}: {affine:?}, want {:?}",
            scaled(k)
        );
        match note {
            Some(n) => assert!(warnings.contains(n), "{name}: {warnings}"),
            None => assert!(!warnings.contains("xyzt_units"), "{name}: {warnings}"),
        }
    }
    // NIfTI-2, placed by pixdim (1 mm), in metres.
    let mut h = nifti2(b"n+2\0\r\n\x1a\n");
    h.resize(544, 0); // the extension flag
    h[168..176].copy_from_slice(&544i64.to_le_bytes()); // vox_offset
    h[500..504].copy_from_slice(&1i32.to_le_bytes()); // xyzt_units: metres
    h.extend(le(&ramp()));
    let loaded =
        load(&write("unit-m2.nii", &h), &Options::default()).unwrap_or_else(|e| panic!("{e}"));
    let m = loaded.volume.voxel_to_world().matrix3;
    assert_eq!(
        [m.x_axis.length(), m.y_axis.length(), m.z_axis.length()],
        [1000.0; 3]
    );
    assert!(
        loaded.info.warnings.iter().any(|w| w.contains("metres")),
        "{:?}",
        loaded.info.warnings
    );
}

#[test]
fn malformed_nifti_gives_one_clear_error_each() {
    let no_sform = |h: &mut [u8]| set_i16(h, 254, 0);
    let cases: Vec<(&str, Vec<u8>, &str)> = vec![
        ("short-header.nii", nifti1(|_| {})[..200].to_vec(), "header"),
        (
            "truncated.nii",
            {
                let mut v = nifti1(|_| {});
                v.truncate(v.len() - 7);
                v
            },
            "data",
        ),
        // Fewer frames than dim[4] says (found by a review: read for the frames it held,
        // where nibabel refuses it), plain and gzipped.
        (
            "frames-short.nii",
            nifti1(|h| {
                set_i16(h, 40, 4);
                set_i16(h, 48, 3);
            }),
            "data holds 400 bytes; vox_offset 352 + 3 frames of [4, 3, 2] i16 need 496",
        ),
        (
            "frames-short.nii.gz",
            gzip(&nifti1(|h| {
                set_i16(h, 40, 4);
                set_i16(h, 48, 3);
            })),
            "data holds 400 bytes; vox_offset 352 + 3 frames of [4, 3, 2] i16 need 496",
        ),
        (
            "sizeof-hdr.nii",
            nifti1(|h| h[0..4].copy_from_slice(&349i32.to_le_bytes())),
            "sizeof_hdr",
        ),
        (
            "magic.nii",
            nifti1(|h| h[344..348].copy_from_slice(b"n+9\0")),
            "magic",
        ),
        (
            "pair-magic.nii",
            nifti1(|h| h[344..348].copy_from_slice(b"ni1\0")),
            "magic",
        ),
        ("ndim.nii", nifti1(|h| set_i16(h, 40, 9)), "dim[0]"),
        ("zero-dim.nii", nifti1(|h| set_i16(h, 44, 0)), "dim[2]"),
        ("negative-dim.nii", nifti1(|h| set_i16(h, 42, -4)), "dim[1]"),
        (
            "absurd-dims.nii",
            nifti1(|h| {
                for i in 1..4 {
                    set_i16(h, 40 + 2 * i, 32000);
                }
            }),
            "data",
        ),
        ("complex.nii", nifti1(|h| set_i16(h, 70, 32)), "datatype"),
        ("datatype.nii", nifti1(|h| set_i16(h, 70, 99)), "datatype"),
        (
            "vox-offset-small.nii",
            nifti1(|h| set_f32(h, 108, 100.0)),
            "vox_offset",
        ),
        (
            "vox-offset-nan.nii",
            nifti1(|h| set_f32(h, 108, f32::NAN)),
            "vox_offset",
        ),
        (
            "vox-offset-fraction.nii",
            nifti1(|h| set_f32(h, 108, 352.5)),
            "vox_offset",
        ),
        (
            "vox-offset-past-end.nii",
            nifti1(|h| set_f32(h, 108, 4096.0)),
            "data",
        ),
        ("frame.nii", nifti1(|_| {}), "--frame"),
        // A frame whose offset would overflow u64 is named as beyond the file's frames.
        ("huge-frame.nii", nifti1(|_| {}), "the file has 1 frames"),
        (
            "huge-frame.nii.gz",
            gzip(&nifti1(|_| {})),
            "the file has 1 frames",
        ),
        (
            "negative-pixdim.nii",
            nifti1(|h| {
                no_sform(h);
                set_f32(h, 80, -0.5);
            }),
            "pixdim[1]",
        ),
        (
            "nan-pixdim.nii",
            nifti1(|h| {
                no_sform(h);
                set_f32(h, 84, f32::NAN);
            }),
            "pixdim[2]",
        ),
        (
            "nan-srow.nii",
            nifti1(|h| set_f32(h, 284, f32::NAN)),
            "srow",
        ),
        (
            "flat-srow.nii",
            nifti1(|h| {
                for c in 0..3 {
                    set_f32(h, 296 + 4 * c, 0.0);
                }
            }),
            "srow",
        ),
        (
            // nibabel refuses this too: a slope to apply and no intercept to add.
            "nan-intercept.nii",
            nifti1(|h| {
                set_f32(h, 112, 2.0);
                set_f32(h, 116, f32::NAN);
            }),
            "scl_inter",
        ),
        (
            // Samples of -50 to 73 times 1e38: beyond f32, they would be stored as infinities.
            "overflowing-slope.nii",
            nifti1(|h| set_f32(h, 112, 1e38)),
            "scl_slope",
        ),
        (
            "bad-gzip.nii.gz",
            gzip(&nifti1(|_| {}))[..60].to_vec(),
            "gzip",
        ),
        (
            // The data inflate whole but the member's CRC is wrong: a voxel was damaged.
            "bad-crc.nii.gz",
            {
                let mut g = gzip(&nifti1(|_| {}));
                let n = g.len();
                g[n - 8] ^= 0x5a;
                g
            },
            "gzip",
        ),
        (
            // The trailer (CRC and length) cut off after the last data byte.
            "no-trailer.nii.gz",
            {
                let g = gzip(&nifti1(|_| {}));
                g[..g.len() - 8].to_vec()
            },
            "gzip",
        ),
        (
            "gzip-bomb-claim.nii.gz",
            gzip(
                &nifti1(|h| {
                    for i in 1..4 {
                        set_i16(h, 40 + 2 * i, 30000);
                    }
                })[..352],
            ),
            "cannot hold",
        ),
    ];
    for (name, bytes, field) in cases {
        let frame = match name {
            "frame.nii" => 1,
            _ if name.starts_with("huge-frame") => usize::MAX,
            _ => 0,
        };
        let options = Options {
            frame,
            ..Options::default()
        };
        assert_refused(name, load(&write(name, &bytes), &options), field);
    }
    // Named .nii.gz but not gzip: read as it is, and the error says it is not gzip (found by
    // a review); a plain .nii cut short says nothing of gzip.
    let e = load(&write("not-gzip.nii.gz", b"hello\n"), &Options::default())
        .expect_err("six bytes loaded")
        .to_string();
    assert!(
        e.ends_with("(and the file is not gzip, though its name ends in .gz)"),
        "{e}"
    );
    let e = load(&write("six.nii", b"hello\n"), &Options::default())
        .expect_err("six bytes loaded")
        .to_string();
    assert!(!e.contains("gzip"), "{e}");
    // A whole file so misnamed loads, aloud.
    let plain = load(&write("plain.nii.gz", &nifti1(|_| {})), &Options::default())
        .unwrap_or_else(|e| panic!("{e}"));
    assert!(
        plain
            .info
            .warnings
            .iter()
            .any(|w| w == "named .gz but not gzip: read as it is"),
        "{:?}",
        plain.info.warnings
    );
}

/// Found by `fuzz/dicom`: small inputs that made dicom-object allocate 1 to 4 GB before
/// failing (see tests/fixtures/fuzz/SOURCE.md). The loader walks the element headers first
/// and refuses them at once.
#[test]
fn regression_dicom_fuzz_oom_inputs_are_refused_without_allocating() {
    // Each with the words of the check that walks the element headers before dicom-object
    // and the decoders see the file: refused there, not by them after they allocated.
    for (name, check) in [
        ("dicom-oom-tiff-header.dcm", "claims 3036982276 bytes"),
        ("dicom-oom-unknown-vr.dcm", "claims 4294967088 bytes"),
        ("dicom-oom-implicit-sequence.dcm", "claims 1174405258 bytes"),
        ("dicom-oom-header-scan.dcm", "claims 2131755087 bytes"),
        ("dicom-oom-j2k-size.dcm", "SIZ marker declares"),
        (
            "dicom-oom-j2k-tile-origin.dcm",
            "not a whole number of 8-byte values",
        ),
        (
            "dicom-oom-delimiter-in-item.dcm",
            "is an item tag or delimiter among elements",
        ),
        (
            "dicom-oom-short-binary-value.dcm",
            "not a whole number of 4-byte values",
        ),
        (
            "dicom-panic-meta-length-cut.dcm",
            "does not start with its 4-byte group length",
        ),
    ] {
        let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("fixtures/fuzz")
            .join(name);
        let e = firsthit_io::load_dicom(&path, None)
            .err()
            .unwrap_or_else(|| panic!("{name} loaded"));
        let msg = e.to_string();
        assert!(msg.contains(name) && msg.contains(check), "{msg}");
    }
    // And a DICM file whose element claims more bytes than follow.
    let mut b = vec![0u8; 128];
    b.extend(b"DICM");
    b.extend([0x02, 0x00, 0x00, 0x00, b'U', b'L', 4, 0, 28, 0, 0, 0]); // meta group length
    b.extend([0x02, 0x00, 0x10, 0x00, b'U', b'I', 20, 0]);
    b.extend(b"1.2.840.10008.1.2.1\0");
    b.extend([
        0x10, 0x00, 0x10, 0x00, b'O', b'B', 0, 0, 0xFF, 0xFF, 0xFF, 0x7F,
    ]); // 2 GB claim
    let path = write("claims-2gb.dcm", &b);
    let msg = firsthit_io::load_dicom(&path, None)
        .err()
        .unwrap_or_else(|| panic!("loaded"))
        .to_string();
    assert!(
        msg.contains("claims-2gb.dcm") && msg.contains("claims 2147483647 bytes"),
        "{msg}"
    );
}

/// Found by `fuzz/dicom` (a bug in the code, added this session): a 137-byte file whose
/// meta group names no transfer syntax and ends before its group length's value. Guessing
/// the transfer syntax read the group length there and panicked.
#[test]
fn regression_dicom_fuzz_no_transfer_syntax_cut_short_is_an_error() {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("fixtures/fuzz/dicom-panic-no-transfer-syntax-cut.dcm");
    let msg = firsthit_io::load_dicom(&path, None)
        .err()
        .unwrap_or_else(|| panic!("loaded"))
        .to_string();
    assert!(
        msg.contains("dicom-panic-no-transfer-syntax-cut.dcm") && !msg.contains('\n'),
        "{msg}"
    );
}

/// Found by `fuzz/dicom`: malformed RLE data made dicom-pixeldata's RLE decoder index out
/// of bounds (a panic). The loader contained it (`PixelData made the decoder fail`); the
/// length walk added later refuses the file before decoding (a fragment claims more bytes
/// than follow). Either way: one error naming the file.
#[test]
fn regression_dicom_fuzz_rle_decoder_panic_is_an_error() {
    let path =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("fixtures/fuzz/dicom-rle-decoder-panic.dcm");
    let msg = firsthit_io::load_dicom(&path, None)
        .err()
        .unwrap_or_else(|| panic!("loaded"))
        .to_string();
    assert!(
        msg.contains("dicom-rle-decoder-panic.dcm")
            && (msg.contains("PixelData") || msg.contains("claims")),
        "{msg}"
    );
}

/// Found by `fuzz/dicom`: after a valid image's pixel data, an element claimed 2 GB, and
/// dicom-object allocated it while looking past the pixel data. It is now handed only the
/// bytes up to the end of the pixel data: the image loads, the claim is never read.
#[test]
fn regression_dicom_fuzz_claim_after_pixel_data_is_never_read() {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("fixtures/fuzz/dicom-oom-after-pixel-data.dcm");
    let loaded = firsthit_io::load_dicom(&path, None).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(loaded.volume.dims(), [64, 64, 1]);
}

/// A NIfTI-2 header and image pair whose frame 1 starts 2^63 bytes in and holds 2^63 more:
/// where it ends overflows (it once overflowed unchecked, a panic in a debug build).
#[test]
fn a_nifti_pair_frame_ending_beyond_u64_is_refused() {
    let mut h = vec![0u8; 540];
    h[0..4].copy_from_slice(&540i32.to_le_bytes());
    h[4..12].copy_from_slice(b"ni2\0\r\n\x1a\n");
    h[12..14].copy_from_slice(&64i16.to_le_bytes()); // float64
    h[14..16].copy_from_slice(&64i16.to_le_bytes());
    for (i, d) in [4i64, 1 << 24, 1 << 24, 1 << 12, 2, 1, 1, 1]
        .iter()
        .enumerate()
    {
        h[16 + 8 * i..24 + 8 * i].copy_from_slice(&d.to_le_bytes());
    }
    for i in 0..8 {
        h[104 + 8 * i..112 + 8 * i].copy_from_slice(&1f64.to_le_bytes());
    }
    let hdr = write("huge-pair.hdr", &h);
    let mut gz = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::default());
    gz.write_all(&[0u8; 64]).unwrap();
    write("huge-pair.img.gz", &gz.finish().unwrap());
    let options = Options {
        frame: 1,
        ..Options::default()
    };
    assert_refused("huge-pair.hdr", load(&hdr, &options), "dim");
}

/// A 4 x 3 x 2 i16 Analyze 7.5 header (no magic), pixdim 1, `edit`ed, with the ramp in
/// NAME.img beside it; returns the header's path.
fn analyze(name: &str, edit: impl FnOnce(&mut [u8])) -> PathBuf {
    let mut h = vec![0u8; 348];
    h[0..4].copy_from_slice(&348i32.to_le_bytes());
    for (i, d) in [4i16, 4, 3, 2, 1, 1, 1, 1].iter().enumerate() {
        set_i16(&mut h, 40 + 2 * i, *d);
    }
    set_i16(&mut h, 70, 4); // int16
    set_i16(&mut h, 72, 16);
    for i in 0..4 {
        set_f32(&mut h, 76 + 4 * i, 1.0);
    }
    edit(&mut h);
    write(&format!("{name}.img"), &le(&ramp()));
    write(&format!("{name}.hdr"), &h)
}

/// An Analyze 7.5 header is read where a NIfTI magic is missing from a `.hdr` (only there:
/// a `.nii` without its magic is still refused), its assumptions aloud, its bad fields
/// refused by name.
#[test]
fn analyze_headers_are_read_aloud_and_bad_ones_refused() {
    let path = analyze("plain", |_| {});
    let loaded = load(&path, &Options::default()).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(loaded.info.format, "Analyze 7.5 (header and image pair)");
    assert_eq!(
        values(&loaded.volume),
        ramp().iter().map(|&v| f32::from(v)).collect::<Vec<_>>()
    );
    assert_eq!(loaded.info.space, firsthit_io::Space::Unknown);
    let w = loaded.info.warnings.join("\n");
    assert!(w.contains("Analyze 7.5 holds no orientation"), "{w}");
    // Centred, x flipped (RAS), so LPS +x along i: voxel (1.5, 1, 0.5) at the origin.
    let a = loaded.volume.voxel_to_world();
    assert_eq!(a.transform_point3(DVec3::new(1.5, 1.0, 0.5)), DVec3::ZERO);
    assert_eq!(a.matrix3.x_axis, DVec3::X);
    // SPM's affine file beside it is not read, aloud.
    write("plain.mat", b"MATLAB 5.0 MAT-file");
    let loaded = load(&path, &Options::default()).unwrap();
    let w = loaded.info.warnings.join("\n");
    assert!(
        w.contains("plain.mat beside it (a MATLAB file), is not read: placed by the header alone")
            && !w.contains("placed as SPM and nibabel place it"),
        "{w}"
    );
    // Names in any case (found by a review: `Brain.hdr` looked for `brain.img`), NIfTI
    // pairs too.
    for (header, image) in [
        ("Brain.hdr", "Brain.img"),
        ("UP.HDR", "UP.IMG"),
        ("a.hdr.hdr", "a.hdr.img"),
    ] {
        let h = std::fs::read(&path).unwrap();
        write(image, &le(&ramp()));
        let loaded =
            load(&write(header, &h), &Options::default()).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(loaded.volume.dims(), [4, 3, 2], "{header}");
    }
    let mut pair = nifti1(|h| h[344..348].copy_from_slice(b"ni1\0"));
    pair.truncate(348);
    set_f32(&mut pair, 108, 0.0);
    write("P1.img", &le(&ramp()));
    let loaded =
        load(&write("P1.hdr", &pair), &Options::default()).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(loaded.info.format, "NIfTI-1 (header and image pair)");
    // Read as nibabel reads them, aloud: a negative voxel size as its length, 0 as 1 mm
    // (found by a review: refused), a NIfTI datatype.
    let odd = analyze("odd", |h| {
        set_f32(h, 80, -2.0);
        set_f32(h, 84, 0.0);
        set_i16(h, 70, 512);
    });
    let loaded = load(&odd, &Options::default()).unwrap_or_else(|e| panic!("{e}"));
    let w = loaded.info.warnings.join("\n");
    for says in [
        "pixdim[1] -2 read as 2, as nibabel reads it",
        "pixdim[2] 0 read as 1, as nibabel reads it",
        "datatype 512 (u16) is NIfTI's, not Analyze's",
    ] {
        assert!(w.contains(says), "{says:?} not in {w}");
    }
    let m = loaded.volume.voxel_to_world().matrix3;
    assert_eq!([m.x_axis.x, m.y_axis.y], [2.0, -1.0]);
    for (name, field, edit) in [
        (
            "nan-pixdim",
            "pixdim[3] NaN is not a voxel size",
            (|h: &mut [u8]| set_f32(h, 88, f32::NAN)) as fn(&mut [u8]),
        ),
        // Found by a review: passed over; nibabel refuses it.
        ("nan-cal", "cal_max and cal_min NaN and -1000", |h| {
            set_f32(h, 124, f32::NAN);
            set_f32(h, 128, -1000.0);
            h[140..144].copy_from_slice(&4000i32.to_le_bytes());
        }),
        (
            "negative-offset",
            "vox_offset -4 is not a whole number",
            |h| set_f32(h, 108, -4.0),
        ),
        ("type", "datatype", |h| set_i16(h, 70, 3)),
        ("dims", "dim[2] 0 is not positive", |h| set_i16(h, 44, 0)),
        ("short-image", "data holds 48 bytes", |h| set_i16(h, 46, 4)),
    ] {
        let path = analyze(name, edit);
        let result = load(&path, &Options::default());
        if let Err(e) = &result {
            assert!(e.to_string().contains(field), "{name}: {e}");
        }
        assert_refused(
            &format!("{name}."),
            result,
            field.split(' ').next().unwrap(),
        );
    }
    // A .nii without a magic is no Analyze file.
    let mut nii = nifti1(|h| h[344..348].copy_from_slice(b"\0\0\0\0"));
    nii.truncate(352 + 48);
    let path = write("no-magic.nii", &nii);
    assert_refused("no-magic.nii", load(&path, &Options::default()), "magic");
}

/// A detached NRRD data file must be a regular file: `/dev/zero` would be read without end.
#[cfg(unix)]
#[test]
fn a_nrrd_data_file_that_is_a_device_is_refused() {
    let nhdr = write(
        "device.nhdr",
        b"NRRD0004\ntype: short\ndimension: 3\nsizes: 2 2 2\nendian: little\nencoding: raw\ndata file: /dev/zero\n",
    );
    let Err(e) = load(&nhdr, &Options::default()) else {
        panic!("loaded /dev/zero")
    };
    let msg = e.to_string();
    assert!(
        msg.contains("device.nhdr")
            && msg.contains("/dev/zero")
            && msg.contains("not a regular file"),
        "{msg}"
    );
}

/// A volume file named on the command line, or the image file of a NIfTI pair, must be a
/// regular file: a link to `/dev/zero` (or a pipe) would be read without end.
#[cfg(unix)]
#[test]
fn a_volume_file_that_is_a_device_is_refused() {
    let folder = dir().join("devices");
    let _ = std::fs::remove_dir_all(&folder);
    std::fs::create_dir_all(&folder).unwrap();
    let refused = |path: &Path, named: &str| {
        let Err(e) = load(path, &Options::default()) else {
            panic!("loaded {}", path.display())
        };
        let msg = e.to_string();
        assert!(
            msg.contains(named) && msg.contains("not a regular file"),
            "{msg}"
        );
    };
    for name in [
        "zero.nii",
        "zero.nii.gz",
        "zero.nrrd",
        "zero.dcm",
        "zero.hdr",
    ] {
        let link = folder.join(name);
        std::os::unix::fs::symlink("/dev/zero", &link).unwrap();
        refused(&link, name);
        if name.ends_with(".nii") {
            refused_nifti(&link);
        }
    }
    // A valid NIfTI-1 header whose image file is the device.
    let mut h = vec![0u8; 348];
    h[0..4].copy_from_slice(&348i32.to_le_bytes());
    for (i, d) in [3i16, 2, 2, 2, 1, 1, 1, 1].iter().enumerate() {
        h[40 + 2 * i..42 + 2 * i].copy_from_slice(&d.to_le_bytes());
    }
    h[70..72].copy_from_slice(&4i16.to_le_bytes()); // int16
    h[72..74].copy_from_slice(&16i16.to_le_bytes());
    for i in 0..8 {
        h[76 + 4 * i..80 + 4 * i].copy_from_slice(&1f32.to_le_bytes());
    }
    h[344..348].copy_from_slice(b"ni1\0");
    std::fs::write(folder.join("pair.hdr"), &h).unwrap();
    std::os::unix::fs::symlink("/dev/zero", folder.join("pair.img")).unwrap();
    refused(&folder.join("pair.hdr"), "pair.img");

    fn refused_nifti(path: &Path) {
        let Err(e) = firsthit_io::load_nifti(path, 0) else {
            panic!("loaded {}", path.display())
        };
        assert!(e.to_string().contains("not a regular file"), "{e}");
    }
}

/// A folder that links to itself is walked once: each link followed would list the folder
/// again, 40 levels deep (the kernel's limit), or 2^40 times with two links.
#[cfg(unix)]
#[test]
fn a_dicom_folder_linking_to_itself_is_read_once() {
    let folder = dir().join("self-linked");
    let _ = std::fs::remove_dir_all(&folder);
    std::fs::create_dir_all(&folder).unwrap();
    std::fs::copy(
        PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("fixtures/fuzz/dicom-oom-after-pixel-data.dcm"),
        folder.join("slice.dcm"),
    )
    .unwrap();
    std::os::unix::fs::symlink(".", folder.join("again")).unwrap();
    let loaded = firsthit_io::load_dicom(&folder, None).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(loaded.volume.dims(), [64, 64, 1]);
}

/// The same file with its data set deflated (transfer syntax 1.2.840.10008.1.2.1.99): the
/// claim after the pixel data is inside the deflate stream, where only the inflated walk
/// sees it. dicom-object must not be handed the stream beyond the pixel data either.
#[test]
fn regression_dicom_deflated_claim_after_pixel_data_is_never_read() {
    let plain = std::fs::read(
        PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("fixtures/fuzz/dicom-oom-after-pixel-data.dcm"),
    )
    .unwrap();
    // The meta group (explicit VR little endian) element by element, its transfer syntax
    // replaced and its group length recomputed.
    let group_len = u32::from_le_bytes(plain[140..144].try_into().unwrap()) as usize;
    let meta_end = 144 + group_len;
    let mut meta = Vec::new();
    let mut at = 144;
    while at < meta_end {
        let (tag, vr) = (&plain[at..at + 4], &plain[at + 4..at + 6]);
        let long = matches!(vr, b"OB" | b"OW" | b"UN" | b"SQ" | b"UT");
        let (len, head) = if long {
            (
                u32::from_le_bytes(plain[at + 8..at + 12].try_into().unwrap()) as usize,
                12,
            )
        } else {
            (
                u16::from_le_bytes(plain[at + 6..at + 8].try_into().unwrap()) as usize,
                8,
            )
        };
        if tag == [0x02, 0x00, 0x10, 0x00] {
            let uid = b"1.2.840.10008.1.2.1.99";
            meta.extend([0x02, 0x00, 0x10, 0x00, b'U', b'I', uid.len() as u8, 0]);
            meta.extend(uid);
        } else {
            meta.extend(&plain[at..at + head + len]);
        }
        at += head + len;
    }
    let mut b = plain[..132].to_vec();
    b.extend([0x02, 0x00, 0x00, 0x00, b'U', b'L', 4, 0]);
    b.extend((meta.len() as u32).to_le_bytes());
    b.extend(meta);
    let mut deflate = flate2::write::DeflateEncoder::new(b, flate2::Compression::default());
    deflate.write_all(&plain[meta_end..]).unwrap();
    let path = write(
        "deflated-claim-after-pixel-data.dcm",
        &deflate.finish().unwrap(),
    );
    let loaded = firsthit_io::load_dicom(&path, None).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(loaded.volume.dims(), [64, 64, 1]);
}

/// `convert` refuses an affine NIfTI-1's f32 cannot hold (it would write infinities, a file
/// no reader takes) before writing anything.
#[test]
fn an_affine_beyond_f32_is_not_written_as_nifti() {
    let affine = DAffine3::from_translation(DVec3::new(1e300, 0.0, 0.0));
    let volume: AnyVolume = Volume::new([2, 2, 2], vec![0i16; 8], affine)
        .unwrap()
        .into();
    let out = dir().join("far.nii");
    assert_refused(
        "far.nii",
        firsthit_io::write_nifti1(&volume, firsthit_io::Space::Scanner, &out, true),
        "affine",
    );
    assert!(!out.exists());
}

/// gzip as `gzip -d` reads it: zero padding (or other bytes) after the last member is ignored,
/// a damaged CRC is not, in a single file and in a NIfTI-2 pair's header (whose 540 bytes end
/// where reading the header alone would stop).
#[test]
fn gzip_padding_is_ignored_and_every_crc_checked() {
    let plain = load(&write("plain.nii", &nifti1(|_| {})), &Options::default()).unwrap();
    let mut padded = gzip(&nifti1(|_| {}));
    padded.extend([0u8; 512]);
    let loaded = load(&write("padded.nii.gz", &padded), &Options::default())
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(values(&loaded.volume), values(&plain.volume));

    // A NIfTI-2 pair: 4 x 3 x 2 i16, placed by pixdim.
    let h = nifti2(b"ni2\0\r\n\x1a\n");
    write("pair2.img", &le(&ramp()));
    let good = gzip(&h);
    let hdr = write("pair2.hdr.gz", &good);
    let loaded = load(&hdr, &Options::default()).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(values(&loaded.volume), values(&plain.volume));
    let mut bad = good.clone();
    let n = bad.len();
    bad[n - 8] ^= 0x5a;
    std::fs::write(&hdr, &bad).unwrap();
    assert_refused("pair2.hdr.gz", load(&hdr, &Options::default()), "gzip");
}

/// Found by `fuzz/jpegls` (a bug in the code, found the day the decoder was written): codes
/// that decode to a mapped error far beyond the sample range overflowed the reconstruction.
/// They are refused as a damaged stream.
#[test]
fn regression_jpegls_fuzz_coded_errors_beyond_the_range() {
    for name in [
        "jpegls-coded-error-overflow.jls",
        "jpegls-coded-error-overflow-2.jls",
    ] {
        let bytes = std::fs::read(
            Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("fixtures/fuzz")
                .join(name),
        )
        .unwrap_or_else(|e| panic!("{name}: {e}"));
        let e = firsthit_io::jpegls::decode(&bytes, 1 << 16).expect_err(name);
        assert!(
            matches!(&e, DecodeError::Invalid(m) if m.contains("beyond the range")),
            "{name}: {e:?}"
        );
    }
}

/// firsthit's own sequential DCT decoder (the one for 12-bit JPEG; it takes 8-bit streams
/// too) across restart intervals, which no DICOM test file has: an 8-bit image Pillow wrote
/// with a restart marker every 3 blocks (tests/fixtures/jpeg/SOURCE.md) against Pillow's
/// (libjpeg-turbo's) decoding of it: within a grey level (its inverse DCT in integers, ours
/// in f64), and most samples the same.
#[test]
fn the_own_jpeg_decoder_follows_restart_markers() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/jpeg");
    let stream = std::fs::read(dir.join("restart-every-3-blocks.jpg")).unwrap();
    let want = std::fs::read(dir.join("restart-every-3-blocks.pillow.raw")).unwrap();
    assert_eq!(
        stream
            .windows(2)
            .filter(|w| w[0] == 0xFF && (0xD0..=0xD7).contains(&w[1]))
            .count(),
        39
    );
    let image = firsthit_io::jpeg12::decode(&stream, 1 << 20).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!((image.width, image.height, image.precision), (93, 77, 8));
    let differing = image
        .samples
        .iter()
        .zip(&want)
        .map(|(&a, &b)| (i32::from(a) - i32::from(b)).abs())
        .inspect(|&d| assert!(d <= 1, "a sample {d} grey levels off"))
        .filter(|&d| d > 0)
        .count();
    assert_eq!(image.samples.len(), want.len());
    assert!(
        differing * 20 < want.len(),
        "{differing} of {} samples differ",
        want.len()
    );
}
