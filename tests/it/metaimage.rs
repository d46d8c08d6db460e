//! The MetaImage reader on headers written here: malformed ones, each refused with one line
//! naming the file and the key, and odd ones read aloud. (Files ITK wrote, and headers ITK
//! reads, are checked against ITK itself in `real_data`.)

use crate::io::{assert_refused, write};
use firsthit_io::{Options, load};

/// 4 x 3 x 2 little-endian i16 samples.
fn body() -> Vec<u8> {
    (0..24i16).flat_map(|v| v.to_le_bytes()).collect()
}

/// `header` then `data`.
fn file(header: &str, data: &[u8]) -> Vec<u8> {
    let mut v = header.as_bytes().to_vec();
    v.extend_from_slice(data);
    v
}

const BASE: &str =
    "NDims = 3\nDimSize = 4 3 2\nElementType = MET_SHORT\nBinaryDataByteOrderMSB = False\n";

/// `BASE` with `extra` keys, the data attached.
fn local(extra: &str) -> Vec<u8> {
    file(&format!("{BASE}{extra}ElementDataFile = LOCAL\n"), &body())
}

fn zlib(bytes: &[u8]) -> Vec<u8> {
    use std::io::Write;
    let mut e = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::default());
    e.write_all(bytes).unwrap();
    e.finish().unwrap()
}

#[test]
fn malformed_metaimage_headers_give_one_clear_error_each() {
    let cases: Vec<(&str, Vec<u8>, &str)> = vec![
        ("empty.mha", Vec::new(), "ElementDataFile is missing"),
        (
            "no-data-file.mha",
            BASE.as_bytes().to_vec(),
            "ElementDataFile is missing",
        ),
        (
            "empty-data-file.mha",
            format!("{BASE}ElementDataFile =\n").into_bytes(),
            "ElementDataFile is empty",
        ),
        (
            "2d.mha",
            file(
                "NDims = 2\nDimSize = 4 6\nElementType = MET_SHORT\nElementDataFile = LOCAL\n",
                &body(),
            ),
            "unsupported NDims 2",
        ),
        (
            "no-ndims.mha",
            file(
                "DimSize = 4 3 2\nElementType = MET_SHORT\nElementDataFile = LOCAL\n",
                &body(),
            ),
            "NDims is missing",
        ),
        (
            "ndims-text.mha",
            file(
                "NDims = three\nDimSize = 4 3 2\nElementType = MET_SHORT\nElementDataFile = LOCAL\n",
                &body(),
            ),
            "NDims \"three\"",
        ),
        (
            "dims-count.mha",
            file(
                "NDims = 3\nDimSize = 4 6\nElementType = MET_SHORT\nElementDataFile = LOCAL\n",
                &body(),
            ),
            "DimSize \"4 6\" is not 3 positive integers",
        ),
        (
            "dims-zero.mha",
            file(
                "NDims = 3\nDimSize = 4 0 2\nElementType = MET_SHORT\nElementDataFile = LOCAL\n",
                &body(),
            ),
            "DimSize \"4 0 2\"",
        ),
        (
            "dims-huge-axis.mha",
            file(
                "NDims = 3\nDimSize = 20000000 1 1\nElementType = MET_SHORT\nElementDataFile = LOCAL\n",
                &body(),
            ),
            "exceeds 2^24",
        ),
        (
            "dims-overflow.mha",
            file(
                "NDims = 3\nDimSize = 16000000 16000000 16000000\nElementType = MET_SHORT\nElementDataFile = LOCAL\n",
                &body(),
            ),
            "DimSize [16000000, 16000000, 16000000] overflows",
        ),
        (
            "dims-too-big.mha",
            file(
                "NDims = 3\nDimSize = 4000 4000 4000\nElementType = MET_SHORT\nBinaryDataByteOrderMSB = False\nElementDataFile = LOCAL\n",
                &body(),
            ),
            "DimSize [4000, 4000, 4000] of i16 need 128000000000 bytes",
        ),
        (
            "ndims-lower.mha",
            file(
                "ndims = 3\nDimSize = 4 3 2\nElementType = MET_SHORT\nElementDataFile = LOCAL\n",
                &body(),
            ),
            "NDims is missing (the header has \"ndims\": MetaIO spells it NDims)",
        ),
        (
            "data-file-lower.mha",
            file(&format!("{BASE}elementDataFile = LOCAL\n"), &[0xff; 48]),
            "ElementDataFile is spelt \"elementDataFile\" on line 5",
        ),
        (
            "no-type.mha",
            file(
                "NDims = 3\nDimSize = 4 3 2\nElementDataFile = LOCAL\n",
                &body(),
            ),
            "ElementType is missing",
        ),
        (
            "type-string.mha",
            file(
                "NDims = 3\nDimSize = 4 3 2\nElementType = MET_STRING\nElementDataFile = LOCAL\n",
                &body(),
            ),
            "unsupported ElementType MET_STRING",
        ),
        (
            "type-64.mha",
            file(
                "NDims = 3\nDimSize = 4 3 2\nElementType = MET_LONG_LONG\nElementDataFile = LOCAL\n",
                &body(),
            ),
            "unsupported ElementType MET_LONG_LONG (64-bit integers",
        ),
        (
            "header-size-beyond.mha",
            local("HeaderSize = 1000\n"),
            "HeaderSize 1000 is beyond the",
        ),
        (
            "header-size-short.mha",
            file(
                &format!("{BASE}HeaderSize = 200\nElementDataFile = LOCAL\n"),
                &[0; 120],
            ),
            "DimSize [4, 3, 2] of i16 need 48 bytes; the data after HeaderSize 200 holds 42",
        ),
        (
            "data-file-latin1.mhd",
            [
                format!("{BASE}ElementDataFile = ").as_bytes(),
                b"M\xfcller.raw\n",
            ]
            .concat(),
            "ElementDataFile \"M\u{fffd}ller.raw\" on line 5 is not UTF-8 text",
        ),
        (
            "header-too-long.mha",
            format!(
                "{BASE}Comment = {}\nElementDataFile = LOCAL\n",
                "x".repeat(1 << 20)
            )
            .into_bytes(),
            "ElementDataFile is missing within the first 1048576 bytes",
        ),
        (
            "singular.mha",
            local("TransformMatrix = 1 0 0 1 0 0 0 0 1\n"),
            "TransformMatrix makes an affine that",
        ),
        (
            "matrix-count.mha",
            local("TransformMatrix = 1 0 0 0 1 0 0 0\n"),
            "TransformMatrix \"1 0 0 0 1 0 0 0\" is not 9 finite numbers",
        ),
        (
            "spacing-zero.mha",
            local("ElementSpacing = 1 0 1\n"),
            "ElementSpacing \"1 0 1\": axis 1's spacing is 0",
        ),
        (
            "spacing-nan.mha",
            local("ElementSpacing = nan 1 1\n"),
            "ElementSpacing \"nan 1 1\" is not 3 finite numbers",
        ),
        (
            "offset-inf.mha",
            local("Offset = 0 inf 0\n"),
            "Offset \"0 inf 0\" is not 3 finite numbers",
        ),
        (
            "header-size.mha",
            local("HeaderSize = -2\n"),
            "HeaderSize \"-2\" is not an integer >= -1",
        ),
        (
            "header-size-compressed.mha",
            local("HeaderSize = -1\nCompressedData = True\n"),
            "HeaderSize -1 (the data ends the file) needs uncompressed binary data",
        ),
        (
            "truncated.mha",
            file(&format!("{BASE}ElementDataFile = LOCAL\n"), &body()[..40]),
            "DimSize [4, 3, 2] of i16 need 48 bytes",
        ),
        (
            "zlib-damaged.mha",
            file(
                &format!("{BASE}CompressedData = True\nElementDataFile = LOCAL\n"),
                b"not a zlib stream at all",
            ),
            "data zlib stream is damaged",
        ),
        (
            "zlib-short.mha",
            file(
                &format!("{BASE}CompressedData = True\nElementDataFile = LOCAL\n"),
                &zlib(&body()[..40]),
            ),
            "zlib stream holds 40 bytes, DimSize need 48",
        ),
        (
            "zlib-claims-too-much.mha",
            file(
                "NDims = 3\nDimSize = 4000 4000 100\nElementType = MET_SHORT\nBinaryDataByteOrderMSB = False\nCompressedData = True\nElementDataFile = LOCAL\n",
                &zlib(&body()),
            ),
            "a zlib stream of",
        ),
        (
            "missing-file.mhd",
            format!("{BASE}ElementDataFile = not-there.raw\n").into_bytes(),
            "ElementDataFile",
        ),
        (
            "folder-as-file.mhd",
            format!("{BASE}ElementDataFile = .\n").into_bytes(),
            "is not a regular file",
        ),
        (
            "list-count.mhd",
            format!("{BASE}ElementDataFile = LIST\nslice-0.raw\n").into_bytes(),
            "ElementDataFile \"LIST\": names 1 files",
        ),
        (
            "pattern-step.mhd",
            format!("{BASE}ElementDataFile = s%03d.raw 1 2 0\n").into_bytes(),
            "is not a run of at most",
        ),
        (
            "4d-mixed.mha",
            file(
                "NDims = 4\nDimSize = 2 3 2 2\nElementType = MET_SHORT\nTransformMatrix = 1 0 0 0 0 1 0 0 0 0 1 0.5 0 0 0 1\nElementDataFile = LOCAL\n",
                &body(),
            ),
            "TransformMatrix \"1 0 0 0 0 1 0 0 0 0 1 0.5 0 0 0 1\": it mixes the fourth axis with space",
        ),
        (
            "4d-channels.mha",
            file(
                "NDims = 4\nDimSize = 2 3 1 2\nElementNumberOfChannels = 2\nElementType = MET_SHORT\nElementDataFile = LOCAL\n",
                &body(),
            ),
            "unsupported ElementNumberOfChannels 2 in a 4-D image",
        ),
        (
            "channels-zero.mha",
            local("ElementNumberOfChannels = 0\n"),
            "ElementNumberOfChannels \"0\"",
        ),
        (
            "not-text.mha",
            file("\u{1}", &[0xff, 0xfe, b'\n']),
            "header line 1 \"\\u{1}\u{fffd}\u{fffd}\" is not 'Key = Value'",
        ),
        (
            "no-separator.mha",
            local("ElementSpacing 1 1 1\n"),
            "header line 5 \"ElementSpacing 1 1 1\" is not 'Key = Value'",
        ),
    ];
    for (name, bytes, says) in cases {
        let path = write(name, &bytes);
        let result = load(&path, &Options::default());
        if let Err(e) = &result {
            assert!(e.to_string().contains(says), "{name}: {e}");
        }
        assert_refused(name, result, says);
    }
    // A detached file of its own, short of the samples.
    write("short.raw", &body()[..47]);
    let path = write(
        "short.mhd",
        format!("{BASE}ElementDataFile = short.raw\n").as_bytes(),
    );
    assert_refused(
        "short.raw",
        load(&path, &Options::default()),
        "need 48 bytes",
    );
    // A frame of a 3-D image, and a MetaImage in memory naming a file.
    let path = write("three-d.mha", &local(""));
    let options = Options {
        frame: 1,
        ..Options::default()
    };
    assert_refused(
        "three-d.mha",
        load(&path, &options),
        "--frame 1: the file is 3-D",
    );
    let detached = format!("{BASE}ElementDataFile = x.raw\n");
    assert_refused(
        "memory.mha",
        firsthit_io::load_metaimage_bytes(
            std::path::Path::new("memory.mha"),
            detached.as_bytes(),
            0,
        ),
        "unsupported ElementDataFile x.raw (in-memory MetaImage)",
    );
}

/// What ITK reads without a word is read aloud: a key it passes over for its case, a byte
/// order not given, intensity functions not applied, another ObjectType, a direction not of
/// unit length; each is still read as ITK reads it.
#[test]
fn odd_metaimage_headers_are_read_as_itk_reads_them_aloud() {
    let path = write(
        "odd.mha",
        &file(
            "ObjectType = Mesh\nNDims = 3\nDimSize = 4 3 2\nElementType = MET_SHORT\n\
             elementspacing = 2 2 2\nElementToIntensityFunctionSlope = 2\n\
             TransformMatrix = 2 0 0 0 1 0 0 0 1\nElementDataFile = LOCAL\n",
            &body(),
        ),
    );
    let loaded = load(&path, &Options::default()).unwrap_or_else(|e| panic!("{e}"));
    let w = loaded.info.warnings.join("\n");
    for says in [
        "key \"elementspacing\" passed over, as MetaIO passes it over: it spells it ElementSpacing",
        "no ElementSpacing: 1 mm along every axis, as ITK takes it",
        "no BinaryDataByteOrderMSB for i16 data: little-endian taken",
        "ElementToIntensityFunctionSlope 2 and Offset 0 not applied",
        "ObjectType Mesh read as an image",
        "TransformMatrix gives axis 0 a direction 2.000000 long, not 1",
    ] {
        assert!(w.contains(says), "{says:?} not in {w}");
    }
    let m = loaded.volume.voxel_to_world().matrix3;
    assert_eq!(m.x_axis.x, 2.0, "the direction as written, times spacing 1");
    assert_eq!(m.y_axis.y, 1.0);
    let v = crate::io::values(&loaded.volume);
    assert_eq!(v, (0..24).map(|x| x as f32).collect::<Vec<_>>());
    assert_eq!(loaded.info.format, "MetaImage (raw)");
    assert_eq!(loaded.info.affine_source, "TransformMatrix");
    // What ITK reads oddly, read as ITK reads it, aloud (ITK's reading of each is checked in
    // real_data).
    let path = write(
        "odder.mha",
        &local(
            "ElementSpacing = 1 1 1\nElementSpacing = 2 2 2 7\nOffset = 1 2 3\nOrigin = 4 5 6\n\
             ElementByteOrderMSB = True\nBinaryData = Tak\n",
        ),
    );
    let loaded = load(&path, &Options::default()).unwrap_or_else(|e| panic!("{e}"));
    let w = loaded.info.warnings.join("\n");
    for says in [
        "ElementSpacing is given more than once: the last, \"2 2 2 7\", taken, as ITK takes it",
        "ElementSpacing \"2 2 2 7\" holds 4 numbers: the first 3 taken",
        "Offset \"1 2 3\" differs from Origin \"4 5 6\": Origin taken, as ITK takes it",
        "ElementByteOrderMSB \"True\" differs from BinaryDataByteOrderMSB \"False\": \
         BinaryDataByteOrderMSB taken",
        "BinaryData \"Tak\" taken as True, as MetaIO takes what starts with T or 1 as true",
    ] {
        assert!(w.contains(says), "{says:?} not in {w}");
    }
    assert_eq!(loaded.info.format, "MetaImage (raw)");
    assert_eq!(
        loaded.volume.voxel_to_world().translation.x,
        4.0,
        "Origin's"
    );
    assert_eq!(
        loaded.volume.voxel_to_world().matrix3.x_axis.x,
        2.0,
        "the last spacing"
    );
    assert_eq!(crate::io::values(&loaded.volume)[5], 5.0, "little-endian");
    // A data file of its own, compressed, after HeaderSize bytes of its own header (ITK 5.4
    // misreads it: "Uncompress failed").
    write(
        "skipped.zraw",
        &[b"0123456789".as_slice(), &zlib(&body())].concat(),
    );
    let path = write(
        "skipped.mhd",
        format!("{BASE}CompressedData = True\nHeaderSize = 10\nElementDataFile = skipped.zraw\n")
            .as_bytes(),
    );
    let loaded = load(&path, &Options::default()).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(
        crate::io::values(&loaded.volume),
        (0..24).map(|x| x as f32).collect::<Vec<_>>()
    );
    // Keys that say one thing, said alike in other words, are taken.
    let path = write(
        "alike.mha",
        &file(
            "NDims = 3\nDimSize = 4 3 2\nElementType = MET_SHORT\nBinaryDataByteOrderMSB = 1\n\
             ElementByteOrderMSB = True\nOffset = 0.5 1 2\nPosition = 0.50 1.0 2e0\n\
             ElementDataFile = LOCAL\n",
            &(0..24i16).flat_map(|v| v.to_be_bytes()).collect::<Vec<_>>(),
        ),
    );
    let loaded = load(&path, &Options::default()).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(crate::io::values(&loaded.volume)[5], 5.0, "big-endian");
    assert_eq!(loaded.volume.voxel_to_world().translation.x, 0.5);
}
