//! MetaImage (`.mha` with the data attached, `.mhd` with it in a file of its own): ITK's
//! format, as 3D Slicer, elastix and challenge data sets (LUNA16's lung CTs) write it. No
//! crate reads it. Its header is read here and put in NRRD's terms (the two describe the
//! same things: a type, sizes, a byte order, an encoding, axes and an origin, data files), so
//! the data is decoded by the NRRD reader's code.
//!
//! Read as ITK's MetaIO reads it (checked against SimpleITK in the tests): `Key = Value`
//! lines (or `Key: Value`), keys spelt as MetaIO spells them, up to `ElementDataFile`, which
//! ends the header. Supported: `NDims` 3, and 4 a frame at a time along the fourth axis;
//! `ElementNumberOfChannels` above 1 (or a `MET_*_ARRAY` type) a channel at a time, as frames;
//! every `ElementType` of up to 32 bits and doubles; `BinaryData` (or ascii values),
//! `CompressedData` (zlib, or gzip); `BinaryDataByteOrderMSB` / `ElementByteOrderMSB`;
//! `ElementSpacing` (else `ElementSize`), `Offset` / `Position` / `Origin`,
//! `TransformMatrix` / `Rotation` / `Orientation` (axis by axis, as ITK writes its direction
//! cosines: the first `NDims` numbers are the first axis's direction), in ITK's world
//! coordinates, which are LPS; `HeaderSize` (-1: the data ends the file); `ElementDataFile`
//! `LOCAL`, a file's name, `LIST [ND]` with the names on the lines after it, or a printed
//! pattern `slice%03d.raw 1 48 1`. Passed over as ITK passes them over:
//! `AnatomicalOrientation`, `CenterOfRotation`, `ElementToIntensityFunction*` (aloud),
//! `CompressedDataSize`, and keys MetaIO does not know.

use crate::nrrd::{self, Dialect, Encoding, FrameAxis, NrrdHeader};
use crate::{Endian, Error, Loaded, ScalarType};
use firsthit_core::glam::{DAffine3, DMat3, DVec3};
use std::path::Path;

/// The largest header read, in bytes.
const MAX_HEADER: usize = 1 << 20;

/// The most voxels along an axis (as for NRRD).
const MAX_SIZE: usize = 1 << 24;

const META: Dialect = Dialect {
    format: "MetaImage",
    sizes: "DimSize",
    skip: "HeaderSize",
    data_file: "ElementDataFile",
};

/// The keys MetaIO reads for an image, spelt as it spells them (it tells keys apart by case).
/// A key that is one of these but for case is named in a warning: MetaIO would pass it over,
/// and so does firsthit.
const KEYS: &[&str] = &[
    "Comment",
    "ObjectType",
    "ObjectSubType",
    "TransformType",
    "NDims",
    "Name",
    "ID",
    "ParentID",
    "CompressedData",
    "CompressedDataSize",
    "BinaryData",
    "BinaryDataByteOrderMSB",
    "ElementByteOrderMSB",
    "Color",
    "Position",
    "Origin",
    "Offset",
    "TransformMatrix",
    "Rotation",
    "Orientation",
    "CenterOfRotation",
    "AnatomicalOrientation",
    "ElementSpacing",
    "ElementSize",
    "DimSize",
    "HeaderSize",
    "HeaderSizesPerDataFile",
    "Modality",
    "SequenceID",
    "ElementMin",
    "ElementMax",
    "ElementNumberOfChannels",
    "ElementToIntensityFunctionSlope",
    "ElementToIntensityFunctionOffset",
    "ElementType",
    "ElementDataFile",
];

/// Keys that say one thing: a header may give more than one of a group only if they agree.
const SAME: &[&[&str]] = &[
    &["Offset", "Position", "Origin"],
    &["TransformMatrix", "Rotation", "Orientation"],
    &["BinaryDataByteOrderMSB", "ElementByteOrderMSB"],
];

/// The sample type MetaIO's `ElementType` names (a `_ARRAY` type's element, its channels
/// counted by `ElementNumberOfChannels`), or why it is not read.
fn element_type(text: &str) -> Result<ScalarType, &'static str> {
    let base = text.strip_suffix("_ARRAY").unwrap_or(text);
    Ok(match base {
        "MET_CHAR" | "MET_ASCII_CHAR" => ScalarType::I8,
        "MET_UCHAR" => ScalarType::U8,
        "MET_SHORT" => ScalarType::I16,
        "MET_USHORT" => ScalarType::U16,
        // MetaIO's long is 32 bits, whatever C's is.
        "MET_INT" | "MET_LONG" => ScalarType::I32,
        "MET_UINT" | "MET_ULONG" => ScalarType::U32,
        "MET_FLOAT" => ScalarType::F32,
        "MET_DOUBLE" => ScalarType::F64,
        "MET_LONG_LONG" | "MET_ULONG_LONG" => {
            return Err("(64-bit integers: firsthit reads samples of up to 32 bits, and doubles)");
        }
        _ => {
            return Err(
                "(read: MET_CHAR, MET_UCHAR, MET_SHORT, MET_USHORT, MET_INT, MET_UINT, \
                 MET_LONG, MET_ULONG, MET_FLOAT, MET_DOUBLE, and their _ARRAYs)",
            );
        }
    })
}

/// MetaIO's truth: `True`, `T`, `1` and the like, or `False`, `F`, `0`.
fn boolean(text: &str) -> Option<bool> {
    match text.chars().next()? {
        'T' | 't' | '1' => Some(true),
        'F' | 'f' | '0' => Some(false),
        _ => None,
    }
}

/// Parses a MetaImage header at the start of `bytes` (the whole file, or its first part) into
/// NRRD's terms. Never panics; every problem names `path` and the key.
pub(crate) fn parse_metaimage_header(path: &Path, bytes: &[u8]) -> Result<NrrdHeader, Error> {
    let head = &bytes[..bytes.len().min(MAX_HEADER)];
    let mut fields: Vec<(String, String)> = Vec::new();
    let mut pos = 0usize;
    // Where the data starts after `ElementDataFile = LOCAL`'s line, and the names on the
    // lines after `ElementDataFile = LIST`.
    let mut data_at = None;
    let mut listed: Vec<String> = Vec::new();
    let mut line_no = 0usize;
    while pos < head.len() {
        let end = head[pos..]
            .iter()
            .position(|&b| b == b'\n')
            .map_or(head.len(), |i| pos + i);
        let line = &head[pos..end];
        let line = line.strip_suffix(b"\r").unwrap_or(line);
        pos = end + 1;
        line_no += 1;
        if line.iter().all(u8::is_ascii_whitespace) {
            continue;
        }
        let text = std::str::from_utf8(line).map_err(|_| {
            Error::invalid(
                path,
                "header",
                format!(
                    "line {line_no} is not text (a MetaImage header is 'Key = Value' lines up \
                     to ElementDataFile)"
                ),
            )
        })?;
        // MetaIO takes the key up to the first `=` or `:`.
        let Some(at) = text.find(['=', ':']) else {
            return Err(Error::invalid(
                path,
                "header",
                format!("line {line_no} {text:?} is not 'Key = Value'"),
            ));
        };
        let (key, value) = (text[..at].trim(), text[at + 1..].trim());
        // The key that ends the header, spelt otherwise, would have the data read as header.
        if key != "ElementDataFile" && key.eq_ignore_ascii_case("ElementDataFile") {
            return Err(Error::invalid(
                path,
                "ElementDataFile",
                format!(
                    "is spelt {key:?} on line {line_no}: MetaIO reads ElementDataFile only, \
                     spelt so, and it ends the header"
                ),
            ));
        }
        fields.push((key.to_string(), value.to_string()));
        if key == "ElementDataFile" {
            data_at = Some(pos.min(bytes.len()));
            if value.split_whitespace().next() == Some("LIST") {
                let rest = String::from_utf8_lossy(&head[pos.min(head.len())..]).into_owned();
                listed = rest
                    .lines()
                    .map(str::trim)
                    .take_while(|l| !l.is_empty())
                    .map(str::to_string)
                    .collect();
            }
            break;
        }
    }
    let Some(data_at) = data_at else {
        return Err(Error::invalid(
            path,
            "ElementDataFile",
            if bytes.len() > MAX_HEADER {
                format!("is missing within the first {MAX_HEADER} bytes (it ends the header)")
            } else {
                "is missing (it ends the header, and says where the data is)".to_string()
            },
        ));
    };
    let mut seen = std::collections::HashSet::new();
    if let Some((key, _)) = fields.iter().find(|(k, _)| !seen.insert(k.as_str())) {
        return Err(Error::invalid(
            path,
            key.as_str(),
            "is given twice in the header",
        ));
    }
    let get = |name: &str| {
        fields
            .iter()
            .find(|(k, _)| k == name)
            .map(|(_, v)| v.as_str())
    };
    // A key missing but for its case is named: MetaIO passes it over, and so does firsthit.
    let required = |name: &str| {
        get(name).ok_or_else(|| {
            let problem = match fields.iter().find(|(k, _)| k.eq_ignore_ascii_case(name)) {
                Some((k, _)) => {
                    format!("is missing (the header has {k:?}: MetaIO spells it {name})")
                }
                None => "is missing".to_string(),
            };
            Error::invalid(path, name, problem)
        })
    };
    let mut warnings = Vec::new();
    for (key, _) in &fields {
        if let Some(known) = KEYS
            .iter()
            .find(|k| k.eq_ignore_ascii_case(key) && *k != key)
        {
            warnings.push(format!(
                "key {key:?} passed over, as MetaIO passes it over: it spells it {known}"
            ));
        }
    }
    // One key of a group, the first given; the others must say the same.
    let one_of = |group: &[&'static str]| -> Result<Option<(&'static str, String)>, Error> {
        let given: Vec<(&'static str, &str)> = group
            .iter()
            .filter_map(|&k| get(k).map(|v| (k, v)))
            .collect();
        let truth = group == SAME[2];
        if let Some((k, v)) = given.iter().find(|(_, v)| !same(v, given[0].1, truth)) {
            return Err(Error::invalid(
                path,
                *k,
                format!(
                    "{v:?} differs from {} {:?}, which says the same thing",
                    given[0].0, given[0].1
                ),
            ));
        }
        Ok(given.first().map(|&(k, v)| (k, v.to_string())))
    };
    let [offset_key, matrix_key, msb_key] = [SAME[0], SAME[1], SAME[2]];

    let nd_text = required("NDims")?;
    let ndims: usize = nd_text
        .parse()
        .map_err(|_| Error::invalid(path, "NDims", format!("{nd_text:?} is not a number")))?;
    if ndims != 3 && ndims != 4 {
        return Err(Error::unsupported(
            path,
            "NDims",
            format!("{ndims} (3-D volumes are read, and 4-D ones a frame at a time)"),
        ));
    }
    let dim_text = required("DimSize")?;
    let dim_size: Vec<usize> = dim_text
        .split_whitespace()
        .map(|s| s.parse().ok().filter(|&n| n > 0))
        .collect::<Option<_>>()
        .filter(|v: &Vec<usize>| v.len() == ndims)
        .ok_or_else(|| {
            Error::invalid(
                path,
                "DimSize",
                format!("{dim_text:?} is not {ndims} positive integers"),
            )
        })?;
    if dim_size.iter().any(|&d| d > MAX_SIZE) {
        return Err(Error::invalid(
            path,
            "DimSize",
            format!("{dim_size:?} exceeds 2^24 along an axis"),
        ));
    }
    let ty_text = required("ElementType")?;
    let scalar = element_type(ty_text)
        .map_err(|why| Error::unsupported(path, "ElementType", format!("{ty_text} {why}")))?;
    let channels = match get("ElementNumberOfChannels") {
        None => 1,
        Some(t) => t
            .parse::<usize>()
            .ok()
            .filter(|&n| (1..=MAX_SIZE).contains(&n))
            .ok_or_else(|| {
                Error::invalid(
                    path,
                    "ElementNumberOfChannels",
                    format!("{t:?} is not a positive integer up to 2^24"),
                )
            })?,
    };
    // The axis that is not in space: a 4-D image's fourth, or the channels, interleaved
    // sample by sample (the fastest axis).
    let (sizes, frame_axis) = match (ndims, channels) {
        (3, 1) => (dim_size.clone(), None),
        (3, c) => {
            let mut s = vec![c];
            s.extend_from_slice(&dim_size);
            let axis = FrameAxis {
                axis: 0,
                frames: c,
                kind: "channel".into(),
            };
            (s, Some(axis))
        }
        (_, 1) => {
            let axis = FrameAxis {
                axis: 3,
                frames: dim_size[3],
                kind: "the fourth axis".into(),
            };
            (dim_size.clone(), Some(axis))
        }
        (_, c) => {
            return Err(Error::unsupported(
                path,
                "ElementNumberOfChannels",
                format!("{c} in a 4-D image (one axis beyond space is read, a frame at a time)"),
            ));
        }
    };
    let dims = [dim_size[0], dim_size[1], dim_size[2]];

    let flag = |key: &str, text: &str| {
        boolean(text)
            .ok_or_else(|| Error::invalid(path, key, format!("{text:?} is not True or False")))
    };
    let binary = get("BinaryData").map_or(Ok(true), |t| flag("BinaryData", t))?;
    let compressed = get("CompressedData").map_or(Ok(false), |t| flag("CompressedData", t))?;
    let encoding = match (binary, compressed) {
        (true, false) => Encoding::Raw,
        (true, true) => Encoding::Zlib,
        (false, false) => Encoding::Ascii,
        (false, true) => {
            return Err(Error::invalid(
                path,
                "CompressedData",
                "True with BinaryData False: ascii values are not compressed",
            ));
        }
    };
    let endian = match one_of(msb_key)? {
        Some((key, text)) => Some(if flag(key, &text)? {
            Endian::Big
        } else {
            Endian::Little
        }),
        None => {
            if binary && scalar.size() > 1 {
                warnings.push(format!(
                    "no BinaryDataByteOrderMSB for {} data: little-endian taken (MetaIO \
                     takes the machine's order)",
                    scalar.name()
                ));
            }
            None
        }
    };

    // The geometry: numbers per axis, the fourth axis's left out of space.
    let numbers = |key: &str, text: &str, count: usize| -> Result<Vec<f64>, Error> {
        text.split_whitespace()
            .map(|w| w.parse::<f64>().ok().filter(|v| v.is_finite()))
            .collect::<Option<Vec<f64>>>()
            .filter(|v| v.len() == count)
            .ok_or_else(|| {
                Error::invalid(path, key, format!("{text:?} is not {count} finite numbers"))
            })
    };
    let mut used = Vec::new();
    let spacing = match ["ElementSpacing", "ElementSize"]
        .iter()
        .find_map(|&k| get(k).map(|t| (k, t)))
    {
        Some((key, text)) => {
            let s = numbers(key, text, ndims)?;
            // ITK folds a negative spacing into its direction: the same axis.
            if let Some(i) = (0..3).find(|&i| s[i] == 0.0) {
                return Err(Error::invalid(
                    path,
                    key,
                    format!("{text:?}: axis {i}'s spacing is 0"),
                ));
            }
            used.push(key);
            [s[0], s[1], s[2]]
        }
        None => {
            warnings.push("no ElementSpacing: 1 mm along every axis, as ITK takes it".into());
            [1.0; 3]
        }
    };
    let origin = match one_of(offset_key)? {
        Some((key, text)) => {
            let o = numbers(key, &text, ndims)?;
            used.push(key);
            DVec3::new(o[0], o[1], o[2])
        }
        None => DVec3::ZERO,
    };
    let axes = match one_of(matrix_key)? {
        Some((key, text)) => {
            let m = numbers(key, &text, ndims * ndims)?;
            let axis = |a: usize| &m[a * ndims..(a + 1) * ndims];
            if ndims == 4 && ((0..3).any(|a| axis(a)[3] != 0.0) || axis(3)[..3] != [0.0; 3]) {
                return Err(Error::unsupported(
                    path,
                    key,
                    format!("{text:?}: it mixes the fourth axis with space"),
                ));
            }
            let cols = [0, 1, 2].map(|a| DVec3::new(axis(a)[0], axis(a)[1], axis(a)[2]));
            for (a, c) in cols.iter().enumerate() {
                if (c.length() - 1.0).abs() > 1e-3 {
                    warnings.push(format!(
                        "{key} gives axis {a} a direction {:.6} long, not 1: taken as written, \
                         as ITK takes it",
                        c.length()
                    ));
                }
            }
            used.push(key);
            cols
        }
        None => [DVec3::X, DVec3::Y, DVec3::Z],
    };
    let m = DMat3::from_cols(
        axes[0] * spacing[0],
        axes[1] * spacing[1],
        axes[2] * spacing[2],
    );
    if let Some(problem) = firsthit_core::affine_problem(&DAffine3::from_mat3(m)) {
        let key = used
            .iter()
            .find(|k| matrix_key.contains(k))
            .map_or("ElementSpacing", |k| k);
        return Err(Error::invalid(
            path,
            key,
            format!("makes an affine that {problem}"),
        ));
    }
    let voxel_to_world = DAffine3::from_mat3_translation(m, origin);
    let affine_source = match used.is_empty() {
        true => "none (1 mm identity)".to_string(),
        false => used.join(" + "),
    };

    if let Some(t) = get("ObjectType").filter(|t| *t != "Image") {
        warnings.push(format!("ObjectType {t} read as an image, as ITK reads it"));
    }
    let slope = get("ElementToIntensityFunctionSlope");
    let intercept = get("ElementToIntensityFunctionOffset");
    let given = |t: Option<&str>, unit: f64| t.is_some_and(|t| t.parse::<f64>() != Ok(unit));
    if given(slope, 1.0) || given(intercept, 0.0) {
        warnings.push(format!(
            "ElementToIntensityFunctionSlope {} and Offset {} not applied, as ITK does not \
             apply them: the values are the file's",
            slope.unwrap_or("1"),
            intercept.unwrap_or("0")
        ));
    }

    let file_text = get("ElementDataFile").unwrap_or_default();
    if file_text.is_empty() {
        return Err(Error::invalid(
            path,
            "ElementDataFile",
            "is empty (LOCAL, a file's name, LIST or a pattern)",
        ));
    }
    let (data_file, data_files, subdim) = if file_text.eq_ignore_ascii_case("LOCAL") {
        (None, Vec::new(), sizes.len())
    } else {
        // MetaIO's `LIST 2D` is NRRD's `LIST 2`: each file holds that many axes.
        let words: Vec<&str> = file_text.split_whitespace().collect();
        let text = match words[..] {
            ["LIST", d] => format!("LIST {}", d.strip_suffix(['D', 'd']).unwrap_or(d)),
            _ => file_text.to_string(),
        };
        let (names, subdim) = nrrd::data_files(path, META.data_file, &text, listed, &sizes)?;
        (Some(file_text.to_string()), names, subdim)
    };
    let byte_skip = match get("HeaderSize") {
        None => 0,
        Some(t) => t.parse::<i64>().ok().filter(|&v| v >= -1).ok_or_else(|| {
            Error::invalid(path, "HeaderSize", format!("{t:?} is not an integer >= -1"))
        })?,
    };
    if byte_skip == -1 && encoding != Encoding::Raw {
        return Err(Error::invalid(
            path,
            "HeaderSize",
            "-1 (the data ends the file) needs uncompressed binary data",
        ));
    }
    // ITK reads a `LOCAL` file's data `HeaderSize` bytes from the file's start, not from
    // the header's end.
    let header_len = match (&data_file, get("HeaderSize")) {
        (None, Some(_)) if byte_skip >= 0 => 0,
        _ => data_at,
    };
    Ok(NrrdHeader {
        scalar,
        dims,
        frame_axis,
        endian,
        encoding,
        voxel_to_world,
        affine_source,
        data_file,
        data_files,
        subdim,
        line_skip: 0,
        byte_skip,
        header_len,
        warnings,
        has_space: true,
    })
}

/// Whether two values say the same: the same words, or (`truth`) the same truths (`True`,
/// `T` and `1`), or else the same numbers (`0` and `0.0`).
fn same(a: &str, b: &str, truth: bool) -> bool {
    let word = |w: &str| match truth {
        true => boolean(w).map(|t| t.to_string()),
        false => w.parse::<f64>().ok().map(|v| format!("{v:e}")),
    };
    let said = |t: &str| {
        t.split_whitespace()
            .map(|w| word(w).unwrap_or_else(|| w.to_string()))
            .collect::<Vec<_>>()
    };
    said(a) == said(b)
}

/// Loads a MetaImage file: frame `frame` of a 4-D one or channel `frame` of one with several
/// (0 first), a 3-D one with `frame` 0.
pub fn load_metaimage(path: &Path, frame: usize) -> Result<Loaded, Error> {
    let bytes = crate::read_regular_file(path)?;
    let h = parse_metaimage_header(path, &bytes)?;
    nrrd::decode(path, &bytes, h, frame, &META, |name, limit| {
        nrrd::read_beside(path, META.data_file, name, limit)
    })
}

/// Decodes a MetaImage held in memory; `path` only names it in errors. A data file of its
/// own is refused (the fuzz target's entry point).
pub fn load_metaimage_bytes(path: &Path, bytes: &[u8], frame: usize) -> Result<Loaded, Error> {
    let h = parse_metaimage_header(path, bytes)?;
    nrrd::decode(path, bytes, h, frame, &META, |name, _| {
        Err(Error::unsupported(
            path,
            META.data_file,
            format!("{name} (in-memory MetaImage)"),
        ))
    })
}
