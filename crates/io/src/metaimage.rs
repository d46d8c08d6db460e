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
//! pattern `slice%03d.raw 1 48 1` (its name may hold spaces). Passed over as ITK passes them
//! over: `AnatomicalOrientation`, `CenterOfRotation`, `ElementToIntensityFunction*` (aloud),
//! `CompressedDataSize`, and keys MetaIO does not know (in any encoding: ITK copies a DICOM
//! file's Latin-1 names into them).
//!
//! Where a header says something twice or oddly, it is read as MetaIO reads it, with a
//! warning: a key given twice, its last value; keys that say one thing, the one ITK prefers
//! (`Origin` over `Offset` over `Position`, `TransformMatrix` over `Rotation` over
//! `Orientation`, `BinaryDataByteOrderMSB` over `ElementByteOrderMSB`); a truth, true if it
//! starts with `T`, `t` or `1`; numbers beyond those needed, passed over; `CompressedData`
//! of ascii values, passed over; `HeaderSize` 0, no skip, and any other a skip of the data
//! file's bytes (an attached one's from the start of the file) before the data, compressed
//! or not. (A data file of its own, compressed, after `HeaderSize` bytes, ITK 5.4 itself
//! misreads.)

use crate::nrrd::{self, Dialect, Encoding, FrameAxis, MAX_SIZE, NrrdHeader};
use crate::{Endian, Error, Loaded, ScalarType};
use firsthit_core::glam::{DAffine3, DMat3, DVec3};
use std::path::Path;

/// The largest header read, in bytes.
const MAX_HEADER: usize = 1 << 20;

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

/// MetaIO's truth: what starts with `T`, `t` or `1` is true, anything else false; and
/// whether it is said plainly (`True`, `F`, `0`, `yes`, ...).
fn boolean(text: &str) -> (bool, bool) {
    let plain = ["true", "false", "t", "f", "1", "0", "yes", "no"]
        .contains(&text.to_ascii_lowercase().as_str());
    (matches!(text.chars().next(), Some('T' | 't' | '1')), plain)
}

/// Keys that say one thing, each group in the order ITK prefers them, whatever their order in
/// the header.
const SAME: [&[&str]; 3] = [
    &["Origin", "Offset", "Position"],
    &["TransformMatrix", "Rotation", "Orientation"],
    &["BinaryDataByteOrderMSB", "ElementByteOrderMSB"],
];

/// Parses a MetaImage header at the start of `bytes` (the whole file, or its first part) into
/// NRRD's terms. Never panics; every problem names `path` and the key. Where MetaIO reads a
/// header that says something twice or oddly, this reads it as MetaIO does, aloud.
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
        // A line the header's limit cuts is not read: ElementDataFile is then missing, which
        // says so.
        if end == head.len() && bytes.len() > MAX_HEADER {
            break;
        }
        let line = &head[pos..end];
        let line = line.strip_suffix(b"\r").unwrap_or(line);
        pos = end + 1;
        line_no += 1;
        if line.iter().all(u8::is_ascii_whitespace) {
            continue;
        }
        // Values of keys MetaIO passes over may be in any encoding (ITK copies a DICOM
        // file's Latin-1 names into the header).
        let text = String::from_utf8_lossy(line);
        // MetaIO takes the key up to the first `=` or `:`, and the value after every `=`, `:`
        // and blank that follow.
        let Some(at) = text.find(['=', ':']) else {
            return Err(Error::invalid(
                path,
                "header",
                format!("line {line_no} {text:?} is not 'Key = Value'"),
            ));
        };
        let value =
            text[at..].trim_start_matches(|c: char| c == '=' || c == ':' || c.is_whitespace());
        let (key, value) = (text[..at].trim(), value.trim_end());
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
        if key == "ElementDataFile" && std::str::from_utf8(line).is_err() {
            return Err(Error::invalid(
                path,
                "ElementDataFile",
                format!("{value:?} on line {line_no} is not UTF-8 text: name the data file so"),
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
    // Warnings are pushed from the closures below too.
    let warnings = std::cell::RefCell::new(Vec::new());
    let warn = |w: String| warnings.borrow_mut().push(w);
    // A key given twice: MetaIO takes the last.
    let get = |name: &str| {
        fields
            .iter()
            .rev()
            .find(|(k, _)| k == name)
            .map(|(_, v)| v.as_str())
    };
    let mut seen = std::collections::HashSet::new();
    let mut twice = Vec::new();
    for (k, _) in &fields {
        if !seen.insert(k.as_str()) && !twice.contains(&k.as_str()) {
            twice.push(k.as_str());
        }
    }
    for k in twice {
        warn(format!(
            "{k} is given more than once: the last, {:?}, taken, as ITK takes it",
            get(k).unwrap_or_default()
        ));
    }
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
    for (key, _) in &fields {
        if let Some(known) = KEYS
            .iter()
            .find(|k| k.eq_ignore_ascii_case(key) && *k != key)
        {
            warn(format!(
                "key {key:?} passed over, as MetaIO passes it over: it spells it {known}"
            ));
        }
    }
    // Of a group's keys, the one ITK prefers; the others said aloud where they differ.
    let one_of = |group: &[&'static str]| -> Option<(&'static str, String)> {
        let given: Vec<(&'static str, &str)> = group
            .iter()
            .filter_map(|&k| get(k).map(|v| (k, v)))
            .collect();
        let &(first, said) = given.first()?;
        let truth = group == SAME[2];
        for (k, v) in &given[1..] {
            if !same(v, said, truth) {
                warn(format!(
                    "{k} {v:?} differs from {first} {said:?}: {first} taken, as ITK takes it"
                ));
            }
        }
        Some((first, said.to_string()))
    };
    let [offset_key, matrix_key, msb_key] = SAME;
    // `count` numbers of `text` (ITK reads as many as it needs, passing over the rest).
    let numbers = |key: &str, text: &str, count: usize| -> Result<Vec<f64>, Error> {
        let all: Vec<&str> = text.split_whitespace().collect();
        let v = all
            .iter()
            .take(count)
            .map(|w| w.parse::<f64>().ok().filter(|v| v.is_finite()))
            .collect::<Option<Vec<f64>>>()
            .filter(|v| v.len() == count)
            .ok_or_else(|| {
                Error::invalid(path, key, format!("{text:?} is not {count} finite numbers"))
            })?;
        if all.len() > count {
            warn(format!(
                "{key} {text:?} holds {} numbers: the first {count} taken, as ITK takes them",
                all.len()
            ));
        }
        Ok(v)
    };

    let ndims = nrrd::dimension_of(path, "NDims", required("NDims")?)?;
    let dim_text = required("DimSize")?;
    let dim_words: Vec<&str> = dim_text.split_whitespace().collect();
    let first = &dim_words[..dim_words.len().min(ndims)];
    let dim_size = nrrd::sizes_of(path, "DimSize", dim_text, first, ndims)?;
    if dim_words.len() > ndims {
        warn(format!(
            "DimSize {dim_text:?} holds {} sizes: the first {ndims} taken, as ITK takes them",
            dim_words.len()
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
        let (truth, plain) = boolean(text);
        if !plain {
            warn(format!(
                "{key} {text:?} taken as {}, as MetaIO takes what starts with T or 1 as true",
                if truth { "True" } else { "False" }
            ));
        }
        truth
    };
    let binary = get("BinaryData").is_none_or(|t| flag("BinaryData", t));
    let compressed = get("CompressedData").is_some_and(|t| flag("CompressedData", t));
    let encoding = match (binary, compressed) {
        (true, false) => Encoding::Raw,
        (true, true) => Encoding::Zlib,
        (false, c) => {
            if c {
                warn(
                    "CompressedData True passed over for ascii values (BinaryData False), as \
                     ITK passes it over"
                        .into(),
                );
            }
            Encoding::Ascii
        }
    };
    let endian = match one_of(msb_key) {
        Some((key, text)) => Some(if flag(key, &text) {
            Endian::Big
        } else {
            Endian::Little
        }),
        None => {
            if binary && scalar.size() > 1 {
                warn(format!(
                    "no BinaryDataByteOrderMSB for {} data: little-endian taken (MetaIO \
                     takes the machine's order)",
                    scalar.name()
                ));
            }
            None
        }
    };

    // The geometry: numbers per axis, the fourth axis's left out of space.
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
            warn("no ElementSpacing: 1 mm along every axis, as ITK takes it".into());
            [1.0; 3]
        }
    };
    let origin = match one_of(offset_key) {
        Some((key, text)) => {
            let o = numbers(key, &text, ndims)?;
            used.push(key);
            DVec3::new(o[0], o[1], o[2])
        }
        None => DVec3::ZERO,
    };
    let axes = match one_of(matrix_key) {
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
                    warn(format!(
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
        warn(format!("ObjectType {t} read as an image, as ITK reads it"));
    }
    let slope = get("ElementToIntensityFunctionSlope");
    let intercept = get("ElementToIntensityFunctionOffset");
    let given = |t: Option<&str>, unit: f64| t.is_some_and(|t| t.parse::<f64>() != Ok(unit));
    if given(slope, 1.0) || given(intercept, 0.0) {
        warn(format!(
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
        let mut words: Vec<&str> = file_text.split_whitespace().collect();
        let n = words.len();
        // MetaIO's `LIST 2D` is NRRD's `LIST 2`: each file holds that many axes, the
        // channels (the fastest, in NRRD's terms) besides.
        let list_axes = match words[..] {
            ["LIST", d] => d
                .strip_suffix(['D', 'd'])
                .unwrap_or(d)
                .parse::<usize>()
                .ok()
                .map(|k| (k + usize::from(channels > 1)).to_string()),
            _ => None,
        };
        if let Some(k) = &list_axes {
            words[1] = k;
        }
        // A pattern's name may hold spaces: MetaIO reads min, max and step from its end.
        if n > 4
            && file_text.contains('%')
            && words[n - 3..].iter().all(|w| w.parse::<i64>().is_ok())
        {
            let at = words[n - 3].as_ptr() as usize - file_text.as_ptr() as usize;
            let name = file_text[..at].trim_end();
            words = std::iter::once(name)
                .chain(words[n - 3..].iter().copied())
                .collect();
        }
        let (names, subdim) =
            nrrd::data_files(path, META.data_file, file_text, &words, listed, &sizes)?;
        (Some(file_text.to_string()), names, subdim)
    };
    // ITK skips `HeaderSize` bytes of the data's file (of a `LOCAL` one, from its start, not
    // the header's end) before its data, compressed or not; 0 is no skip; -1: the data ends
    // the file.
    let header_size = match get("HeaderSize") {
        None => 0,
        Some(t) => t.parse::<i64>().ok().filter(|&v| v >= -1).ok_or_else(|| {
            Error::invalid(path, "HeaderSize", format!("{t:?} is not an integer >= -1"))
        })?,
    };
    if header_size == -1 && encoding != Encoding::Raw {
        return Err(Error::invalid(
            path,
            "HeaderSize",
            "-1 (the data ends the file) needs uncompressed binary data",
        ));
    }
    let file_skip = header_size.max(0) as u64;
    let header_len = match (&data_file, file_skip) {
        (None, 1..) => 0,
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
        byte_skip: header_size.min(0),
        file_skip,
        header_len,
        warnings: warnings.into_inner(),
        has_space: true,
    })
}

/// Whether two values say the same: the same words, or (`truth`) the same truths (`True`,
/// `T` and `1`), or else the same numbers (`0` and `0.0`).
fn same(a: &str, b: &str, truth: bool) -> bool {
    let word = |w: &str| match truth {
        true => Some(boolean(w).0.to_string()),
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
    nrrd::decode(path, &bytes, h, frame, &META, |name, part| {
        nrrd::read_beside(path, META.data_file, name, part)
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
