//! NRRD (`.nrrd` with the data attached, `.nhdr` with a detached data file): a small reader
//! of the subset scanners and 3D Slicer write. No crate reads NRRD, hence this one.
//!
//! Supported: NRRD0001-0005 magic, 3-D scalar volumes of any integer or float type up to 32
//! bits (and doubles), and 4-D ones with one axis not in space (a `list`, `vector` or `time`
//! axis, or `none` among the space directions: diffusion MR, a cardiac sequence, a
//! segmentation's layers), read one frame at a time, `raw`, `gzip`, `ascii` and `hex`
//! encodings, `endian`, `space` (LPS, RAS,
//! LAS, RPS; others taken as LPS with a warning), `space directions`, `space origin`,
//! `spacings` (not both: the format gives an axis one or the other), `space units` and `units`
//! (mm, cm, m, um: converted to mm; others taken as mm with a warning), `data file`,
//! `line skip`, `byte skip` (including -1 for raw data at the end).

use crate::raw::{check_spacing, data_bytes};
use crate::{Endian, Error, Info, Loaded, ScalarType, samples};
use firsthit_core::glam::{DAffine3, DMat3, DVec3};
use std::borrow::Cow;
use std::io::Read;
use std::path::Path;

/// The largest header read, in bytes.
const MAX_HEADER: usize = 1 << 20;
/// DEFLATE cannot expand by more than about 1032:1; a header that claims more data than its
/// gzip stream could hold is refused before anything is allocated.
const MAX_GZIP_RATIO: u64 = 1032;

/// How the data is encoded.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Encoding {
    /// Raw bytes.
    Raw,
    /// gzip-compressed raw bytes.
    Gzip,
    /// Whitespace-separated numbers.
    Ascii,
    /// Two hexadecimal digits per byte of the raw data, whitespace anywhere between them.
    Hex,
    /// zlib-compressed raw bytes (a MetaImage's `CompressedData`; a gzip stream is taken too,
    /// as zlib's own reader takes it).
    Zlib,
}

impl Encoding {
    /// The name the format gives it.
    pub fn name(self) -> &'static str {
        match self {
            Encoding::Raw => "raw",
            Encoding::Gzip => "gzip",
            Encoding::Ascii => "ascii",
            Encoding::Hex => "hex",
            Encoding::Zlib => "zlib",
        }
    }
}

/// The axis of a 4-D file that is not in space, whose samples are the frames.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FrameAxis {
    /// Which axis (0 first, in the file's order; 0 is the fastest).
    pub axis: usize,
    /// How many frames it holds.
    pub frames: usize,
    /// What it is: its kind (`list`, `vector`, `time`, ...) or, without one, `not in space`.
    pub kind: String,
}

/// What a NRRD header says, validated.
#[derive(Debug, Clone, PartialEq)]
pub struct NrrdHeader {
    /// Sample type.
    pub scalar: ScalarType,
    /// Voxels per axis in space (a 4-D file's frame axis left out).
    pub dims: [usize; 3],
    /// A 4-D file's axis that is not in space.
    pub frame_axis: Option<FrameAxis>,
    /// Byte order (needed for multi-byte raw and gzip data).
    pub endian: Option<Endian>,
    /// Data encoding.
    pub encoding: Encoding,
    /// Voxel-to-world affine in LPS mm.
    pub voxel_to_world: DAffine3,
    /// Where the affine came from.
    pub affine_source: String,
    /// The detached data file, as written in the header.
    pub data_file: Option<String>,
    /// The detached data files' names, in order (one for a single file; none for attached
    /// data): `data file: LIST` names them on the lines after it, `data file: FORMAT MIN MAX
    /// STEP [SUBDIM]` by a number printed into FORMAT (`slice%03d.raw 1 48 1`).
    pub data_files: Vec<String>,
    /// How many of the fastest axes each data file holds (all of them in a single file).
    pub subdim: usize,
    /// Lines to skip before the data.
    pub line_skip: u64,
    /// Bytes to skip before the data (-1: raw data ends the file), of the decoded data (a
    /// gzip stream's inflated bytes), as NRRD counts them.
    pub byte_skip: i64,
    /// Bytes of the file (each data file) to skip before its data is decoded, compressed or
    /// not: a MetaImage's `HeaderSize` (NRRD's is 0).
    pub file_skip: u64,
    /// Length of the header including its terminating blank line (attached data starts here).
    pub header_len: usize,
    /// Assumptions made while reading.
    pub warnings: Vec<String>,
    /// Whether the header names a space (the scanner's); without one the orientation is
    /// unknown.
    pub has_space: bool,
}

fn scalar_type(s: &str) -> Option<ScalarType> {
    Some(match s {
        "signed char" | "int8" | "int8_t" => ScalarType::I8,
        "uchar" | "unsigned char" | "uint8" | "uint8_t" => ScalarType::U8,
        "short" | "short int" | "signed short" | "signed short int" | "int16" | "int16_t" => {
            ScalarType::I16
        }
        "ushort" | "unsigned short" | "unsigned short int" | "uint16" | "uint16_t" => {
            ScalarType::U16
        }
        "int" | "signed int" | "int32" | "int32_t" => ScalarType::I32,
        "uint" | "unsigned int" | "uint32" | "uint32_t" => ScalarType::U32,
        "float" => ScalarType::F32,
        "double" => ScalarType::F64,
        _ => return None,
    })
}

/// Parses `(x,y,z)`.
fn vector(s: &str) -> Option<DVec3> {
    let inner = s.trim().strip_prefix('(')?.strip_suffix(')')?;
    let parts: Vec<f64> = inner
        .split(',')
        .map(|p| p.trim().parse().ok())
        .collect::<Option<_>>()?;
    (parts.len() == 3).then(|| DVec3::new(parts[0], parts[1], parts[2]))
}

/// Splits `(a,b,c) (d,e,f) none` into its vectors or `none`s.
fn vectors(s: &str) -> Option<Vec<Option<DVec3>>> {
    let mut out = Vec::new();
    let mut rest = s.trim();
    while !rest.is_empty() {
        if let Some(r) = rest.strip_prefix("none") {
            out.push(None);
            rest = r.trim_start();
        } else {
            let end = rest.find(')')? + 1;
            out.push(Some(vector(&rest[..end])?));
            rest = rest[end..].trim_start();
        }
    }
    Some(out)
}

/// The sign flips that take a named space to LPS, or `None` when the space is unknown.
fn to_lps(space: &str) -> Option<DVec3> {
    Some(match space {
        "left-posterior-superior" | "LPS" => DVec3::new(1.0, 1.0, 1.0),
        "right-anterior-superior" | "RAS" => DVec3::new(-1.0, -1.0, 1.0),
        "left-anterior-superior" | "LAS" => DVec3::new(1.0, -1.0, 1.0),
        "right-posterior-superior" | "RPS" => DVec3::new(-1.0, 1.0, 1.0),
        _ => return None,
    })
}

/// A per-axis list (one entry per axis: `None` if it has another count) without the frame
/// axis's entry.
fn without_frame_axis<T>(
    mut items: Vec<T>,
    frame: Option<&FrameAxis>,
    dimension: usize,
) -> Option<Vec<T>> {
    if items.len() != dimension {
        return None;
    }
    if let Some(f) = frame {
        items.remove(f.axis);
    }
    Some(items)
}

/// The words of a field's value: each in double quotes (a quoted string may hold spaces, as
/// `"milli seconds"`), or else up to the next whitespace.
fn words(text: &str) -> Vec<&str> {
    let mut out = Vec::new();
    let mut rest = text.trim_start();
    while !rest.is_empty() {
        let (word, after) = match rest.strip_prefix('"') {
            Some(quoted) => quoted.split_once('"').unwrap_or((quoted, "")),
            None => rest.split_once(char::is_whitespace).unwrap_or((rest, "")),
        };
        out.push(word);
        rest = after.trim_start();
    }
    out
}

/// Whether an axis of this kind lies in space (or may: `???` and `none` say nothing), in
/// any case, as teem reads kinds.
fn spatial_kind(kind: &str) -> bool {
    ["domain", "space", "???", "none"]
        .iter()
        .any(|k| kind.eq_ignore_ascii_case(k))
}

/// The axis of a 4-D file that is not in space: the one `none` among the space directions
/// (the kinds, if given, must agree), else the one whose kind is not a space's (`list`,
/// `vector`, `time`, `RGB-color`, ...), else the one `nan` among the spacings.
fn find_frame_axis<'a>(
    path: &Path,
    get: &dyn Fn(&str) -> Option<&'a str>,
    sizes: &[usize],
) -> Result<FrameAxis, Error> {
    let kinds: Option<Vec<&str>> = get("kinds").map(words);
    let found = |axis: usize| {
        let kind = kinds
            .as_ref()
            .and_then(|k| k.get(axis))
            .filter(|k| !spatial_kind(k))
            .map_or("not in space".to_string(), |k| (*k).to_string());
        Ok(FrameAxis {
            axis,
            frames: sizes[axis],
            kind,
        })
    };
    let kinds_error = |k: &[&str], what: String| {
        Error::invalid(path, "kinds", format!("{:?}: {what}", k.join(" ")))
    };
    // The axis the kinds name, if they name one.
    let by_kinds = match &kinds {
        None => None,
        Some(k) => {
            let other: Vec<usize> = (0..k.len()).filter(|&a| !spatial_kind(k[a])).collect();
            match (k.len(), &other[..]) {
                (4, []) => None,
                (4, &[axis]) => Some(axis),
                _ => {
                    return Err(kinds_error(
                        k,
                        "a 4-D file needs four kinds, one of them not a space's (list, \
                         vector, time, ...)"
                            .into(),
                    ));
                }
            }
        }
    };
    if let Some(text) = get("space directions") {
        // (A list of another length than four is no 4-D file's: no axis is taken from it.)
        let none: Option<Vec<usize>> = vectors(text)
            .filter(|vs| vs.len() == 4)
            .map(|vs| (0..4).filter(|&a| vs[a].is_none()).collect());
        let Some(&[axis]) = none.as_deref() else {
            return Err(Error::invalid(
                path,
                "space directions",
                format!(
                    "{text:?}: a 4-D file needs three vectors and one none (its axis not in \
                     space)"
                ),
            ));
        };
        if let Some(k) = &kinds {
            let space = ["domain", "space"]
                .iter()
                .any(|s| k[axis].eq_ignore_ascii_case(s));
            if by_kinds.is_some_and(|b| b != axis) || space {
                return Err(kinds_error(
                    k,
                    format!("disagree with the space directions, whose none is axis {axis}'s"),
                ));
            }
        }
        return found(axis);
    }
    if let Some(axis) = by_kinds {
        return found(axis);
    }
    if let Some(text) = get("spacings") {
        let words = words(text);
        let nan: Vec<usize> = (0..words.len())
            .filter(|&a| words[a].eq_ignore_ascii_case("nan"))
            .collect();
        if let (4, [axis]) = (words.len(), &nan[..]) {
            return found(*axis);
        }
    }
    Err(Error::invalid(
        path,
        "dimension",
        "4, but no field says which axis is not in space (kinds such as \"list domain domain \
         domain\" do, or none among the space directions)",
    ))
}

/// The most samples along an axis.
pub(crate) const MAX_SIZE: usize = 1 << 24;

/// The dimension `text` gives in `field`: 3, or 4 (read a frame at a time).
pub(crate) fn dimension_of(path: &Path, field: &str, text: &str) -> Result<usize, Error> {
    let dimension: usize = text
        .parse()
        .map_err(|_| Error::invalid(path, field, format!("{text:?} is not a number")))?;
    if dimension != 3 && dimension != 4 {
        return Err(Error::unsupported(
            path,
            field,
            format!("{dimension} (3-D volumes are read, and 4-D ones a frame at a time)"),
        ));
    }
    Ok(dimension)
}

/// The `count` sizes that `words` (of `text`, `field`'s value) give: positive integers, none
/// above [`MAX_SIZE`].
pub(crate) fn sizes_of(
    path: &Path,
    field: &str,
    text: &str,
    words: &[&str],
    count: usize,
) -> Result<Vec<usize>, Error> {
    let sizes: Vec<usize> = words
        .iter()
        .map(|s| s.parse().ok().filter(|&n| n > 0))
        .collect::<Option<_>>()
        .filter(|v: &Vec<usize>| v.len() == count)
        .ok_or_else(|| {
            Error::invalid(
                path,
                field,
                format!("{text:?} is not {count} positive integers"),
            )
        })?;
    if sizes.iter().any(|&d| d > MAX_SIZE) {
        return Err(Error::invalid(
            path,
            field,
            format!("{sizes:?} exceeds 2^24 along an axis"),
        ));
    }
    Ok(sizes)
}

/// The most data files a header may name.
const MAX_DATA_FILES: usize = 1 << 16;

/// The data files `data file: TEXT` names (`listed`: the lines after `LIST`), and how many of
/// the fastest axes each holds: `LIST [SUBDIM]`, `FORMAT MIN MAX STEP [SUBDIM]` (FORMAT holding
/// one `%d`, `%i` or `%u`, with a width and a `0` flag or none), else one file of that name
/// (spaces and all). SUBDIM is 1 to the dimension, by default one less (a file a slice, or a
/// 4-D file's frame along its last axis); the files must hold the slower axes' every
/// sample, one apiece. `words` are the text's (a caller may keep the spaces in a
/// pattern's name, as MetaIO does).
pub(crate) fn data_files(
    path: &Path,
    field: &str,
    text: &str,
    words: &[&str],
    listed: Vec<String>,
    sizes: &[usize],
) -> Result<(Vec<String>, usize), Error> {
    let dimension = sizes.len();
    let invalid = |what: String| Error::invalid(path, field, format!("{text:?}: {what}"));
    let subdim_of = |w: Option<&&str>| match w {
        None => Ok(dimension - 1),
        Some(t) => t
            .parse::<usize>()
            .ok()
            .filter(|d| (1..=dimension).contains(d))
            .ok_or_else(|| invalid(format!("subdim {t} is not 1 to {dimension}"))),
    };
    // One file per sample of the axes each file does not hold (each axis at most 2^24); with
    // every axis in each file, files that split the slowest axis into equal slabs.
    let fits = |subdim: usize, n: usize| {
        if subdim == dimension {
            n >= 1 && sizes[dimension - 1] % n == 0
        } else {
            sizes[subdim..]
                .iter()
                .try_fold(1usize, |n, &d| n.checked_mul(d))
                == Some(n)
        }
    };
    let (names, subdim) = if words.first() == Some(&"LIST") {
        if words.len() > 2 {
            return Err(invalid("LIST takes one subdim at most".into()));
        }
        (listed, subdim_of(words.get(1))?)
    } else if (4..=5).contains(&words.len()) && words[0].contains('%') {
        let number = |w: &str, what: &str| {
            w.parse::<i64>()
                .map_err(|_| invalid(format!("{what} {w:?} is not an integer")))
        };
        let (min, max, step) = (
            number(words[1], "min")?,
            number(words[2], "max")?,
            number(words[3], "step")?,
        );
        let subdim = subdim_of(words.get(4))?;
        let count = match step {
            0 => None,
            _ if max == min => Some(1),
            s if (s > 0) == (max > min) => max
                .checked_sub(min)
                .map(|span| span / s)
                .and_then(|k| usize::try_from(k).ok())
                .map(|k| k + 1),
            _ => None,
        }
        .filter(|&n| n <= MAX_DATA_FILES)
        .ok_or_else(|| {
            invalid(format!(
                "from {min} to {max} by {step} is not a run of at most {MAX_DATA_FILES} numbers"
            ))
        })?;
        let names = (0..count as i64)
            .map(|k| {
                printed(words[0], min + k * step).ok_or_else(|| {
                    invalid(format!(
                        "{:?} is not a name with one %d, %i or %u in it",
                        words[0]
                    ))
                })
            })
            .collect::<Result<Vec<_>, _>>()?;
        (names, subdim)
    } else {
        return Ok((vec![text.to_string()], dimension));
    };
    if fits(subdim, names.len()) {
        return Ok((names, subdim));
    }
    let need = if subdim == dimension {
        format!("a number of files that divides {}", sizes[dimension - 1])
    } else {
        sizes[subdim..]
            .iter()
            .try_fold(1usize, |n, &d| n.checked_mul(d))
            .filter(|&n| n <= MAX_DATA_FILES)
            .map_or_else(|| format!("more than {MAX_DATA_FILES}"), |n| n.to_string())
    };
    Err(invalid(format!(
        "names {} files; sizes {sizes:?} with {subdim} axes to a file need {need}",
        names.len()
    )))
}

/// `format` with `n` printed into its one `%d` (`%i`, `%u`; a `0` flag and a width up to 20
/// allowed, `%%` for a percent sign), or `None` if it has none or more.
fn printed(format: &str, n: i64) -> Option<String> {
    let mut out = String::new();
    let mut done = false;
    let mut chars = format.chars().peekable();
    while let Some(c) = chars.next() {
        if c != '%' {
            out.push(c);
            continue;
        }
        if chars.peek() == Some(&'%') {
            chars.next();
            out.push('%');
            continue;
        }
        let zero = chars.next_if_eq(&'0').is_some();
        let mut width = 0usize;
        while let Some(d) = chars.peek().and_then(|c| c.to_digit(10)) {
            chars.next();
            width = width * 10 + d as usize;
            if width > 20 {
                return None;
            }
        }
        if done || !matches!(chars.next(), Some('d' | 'i' | 'u')) {
            return None;
        }
        out.push_str(&if zero {
            format!("{n:0width$}")
        } else {
            format!("{n:width$}")
        });
        done = true;
    }
    done.then_some(out)
}

/// Parses and validates the header at the start of `bytes` (the whole file, or its first
/// part). Never panics; every problem names `path` and the field.
pub fn parse_nrrd_header(path: &Path, bytes: &[u8]) -> Result<NrrdHeader, Error> {
    let head = &bytes[..bytes.len().min(MAX_HEADER)];
    if !head.starts_with(b"NRRD000") || head.len() < 8 || !(b'1'..=b'5').contains(&head[7]) {
        let shown = String::from_utf8_lossy(&head[..head.len().min(8)]).into_owned();
        return Err(Error::invalid(
            path,
            "magic",
            format!("{shown:?} is not NRRD0001..NRRD0005"),
        ));
    }
    // The header ends at the first empty line; without one the data must be detached.
    let mut fields: Vec<(String, String)> = Vec::new();
    let mut pos = 0usize;
    let mut header_len = None;
    let mut first = true;
    // The lines after `data file: LIST`: the data files' names (and whether the header was
    // cut before their end).
    let mut listed: Vec<String> = Vec::new();
    let mut list_cut = false;
    while pos < head.len() {
        let end = head[pos..]
            .iter()
            .position(|&b| b == b'\n')
            .map_or(head.len(), |i| pos + i);
        let line = &head[pos..end];
        let line = line.strip_suffix(b"\r").unwrap_or(line);
        pos = end + 1;
        if first {
            first = false;
            continue;
        }
        if line.is_empty() {
            header_len = Some(pos.min(bytes.len()));
            break;
        }
        if line.starts_with(b"#") {
            continue;
        }
        let text = std::str::from_utf8(line)
            .map_err(|_| Error::invalid(path, "header", "holds a line that is not text"))?;
        if let Some((key, value)) = text.split_once(": ") {
            // The spellings NRRD allows for one field are kept as one name.
            let key = match key.trim() {
                "datafile" => "data file",
                "lineskip" => "line skip",
                "byteskip" => "byte skip",
                other => other,
            };
            let value = value.trim();
            fields.push((key.to_string(), value.to_string()));
            // `data file: LIST`: the header's other lines name the data files, one a line.
            if key == "data file" && value.split_whitespace().next() == Some("LIST") {
                // The header's last field: its lines up to the first empty one (as teem reads
                // them).
                let rest = String::from_utf8_lossy(&head[pos.min(head.len())..]).into_owned();
                listed = rest
                    .lines()
                    .map(str::trim)
                    .take_while(|l| !l.is_empty())
                    .map(str::to_string)
                    .collect();
                list_cut = bytes.len() > MAX_HEADER;
                break;
            }
        } else if !text.contains(":=") {
            return Err(Error::invalid(
                path,
                "header",
                format!("line {text:?} is neither 'field: value' nor 'key:=value'"),
            ));
        }
    }
    // A field given twice (in either spelling) is ambiguous: readers differ in which one they
    // take. A set, not a scan of the fields before each: a header can hold a hundred thousand
    // lines.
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
    // (`data file: LIST` ends the header: a field after it is one of the names.)
    let required = |name: &str| {
        get(name).ok_or_else(|| {
            Error::invalid(
                path,
                name,
                match get("data file").is_some_and(|d| d.starts_with("LIST")) {
                    true => {
                        "is missing (data file: LIST must be the header's last field: the \
                             lines after it name the data files)"
                    }
                    false => "is missing",
                },
            )
        })
    };

    let ty_text = required("type")?;
    let scalar = scalar_type(ty_text).ok_or_else(|| Error::unsupported(path, "type", ty_text))?;
    let dimension = dimension_of(path, "dimension", required("dimension")?)?;
    let sizes_text = required("sizes")?;
    let size_words: Vec<&str> = sizes_text.split_whitespace().collect();
    let sizes = sizes_of(path, "sizes", sizes_text, &size_words, dimension)?;
    let frame_axis = if dimension == 4 {
        Some(find_frame_axis(path, &get, &sizes)?)
    } else {
        None
    };
    let space_sizes: Vec<usize> = (0..dimension)
        .filter(|&a| frame_axis.as_ref().is_none_or(|f| f.axis != a))
        .map(|a| sizes[a])
        .collect();
    let dims = [space_sizes[0], space_sizes[1], space_sizes[2]];
    // The words of a per-axis field (one per axis, or it is refused), the frame axis's left
    // out; `what` they are, for the error.
    let axis_words = |field: &str, what: &str| -> Result<Option<Vec<&str>>, Error> {
        get(field)
            .map(|text| {
                without_frame_axis(words(text), frame_axis.as_ref(), dimension).ok_or_else(|| {
                    Error::invalid(
                        path,
                        field,
                        format!("{text:?} is not {dimension} {what}, one per axis"),
                    )
                })
            })
            .transpose()
    };
    let endian = match get("endian") {
        None => None,
        Some("little") => Some(Endian::Little),
        Some("big") => Some(Endian::Big),
        Some(other) => {
            return Err(Error::invalid(
                path,
                "endian",
                format!("{other:?} is not little or big"),
            ));
        }
    };
    let enc_text = required("encoding")?;
    let encoding = match enc_text {
        "raw" => Encoding::Raw,
        "gzip" | "gz" => Encoding::Gzip,
        "ascii" | "text" | "txt" => Encoding::Ascii,
        "hex" => Encoding::Hex,
        other => return Err(Error::unsupported(path, "encoding", other)),
    };
    if encoding != Encoding::Ascii && scalar.size() > 1 && endian.is_none() {
        return Err(Error::invalid(
            path,
            "endian",
            format!("is missing for {} data", scalar.name()),
        ));
    }

    let mut warnings = Vec::new();
    let flip = match get("space") {
        Some(space) => to_lps(space).unwrap_or_else(|| {
            warnings.push(format!("space {space:?} taken as LPS"));
            DVec3::ONE
        }),
        None => {
            // Found by a review: such a file was oriented without a word (DICOM says so).
            warnings.push(
                if get("space directions").is_some() {
                    "space directions without a space: the orientation is unknown; taken as \
                     LPS"
                } else {
                    "no space field: the orientation is unknown; the axes taken as LPS (i to \
                     the patient's left, j posterior, k superior), so left and right may be \
                     swapped"
                }
                .into(),
            );
            DVec3::ONE
        }
    };
    // Millimetres per unit, per world axis (`space units`) or per index axis (`units`, for
    // `spacings`); units not known are taken as mm, aloud.
    // `units` has a word per axis, the frame axis's left out; `space units` one per world axis.
    let scales = |field: &str, warnings: &mut Vec<String>| -> Result<DVec3, Error> {
        let Some(text) = get(field) else {
            return Ok(DVec3::ONE);
        };
        let units: Vec<&str> = if field == "units" {
            axis_words(field, "units")?.unwrap_or_default()
        } else {
            words(text)
        };
        if units.len() != 3 {
            return Err(Error::invalid(
                path,
                field,
                format!("{text:?} is not 3 units, one per axis"),
            ));
        }
        let mut unknown = false;
        let mm = units.iter().map(|u| match *u {
            "mm" => 1.0,
            "cm" => 10.0,
            "m" => 1000.0,
            "um" | "\u{b5}m" | "micron" => 1e-3,
            _ => {
                unknown = true;
                1.0
            }
        });
        let mm: Vec<f64> = mm.collect();
        if unknown {
            warnings.push(format!("{field} {text} taken as mm"));
        }
        Ok(DVec3::new(mm[0], mm[1], mm[2]))
    };
    let space_mm = scales("space units", &mut warnings)?;
    let origin = match get("space origin") {
        Some(text) => vector(text).filter(|v| v.is_finite()).ok_or_else(|| {
            Error::invalid(
                path,
                "space origin",
                format!("{text:?} is not a finite (x,y,z)"),
            )
        })?,
        None => DVec3::ZERO,
    } * space_mm;
    // The axes, where they came from, and the field that gave them.
    let (columns, affine_source, field) = if let Some(text) = get("space directions") {
        // The format gives each axis its spacing by one field or the other, not both.
        // (A frame axis may have a spacing: its direction is none.)
        if let Some(spacings) = axis_words("spacings", "numbers")?
            .filter(|w| w.iter().any(|v| !v.eq_ignore_ascii_case("nan")))
            .and(get("spacings"))
        {
            return Err(Error::invalid(
                path,
                "spacings",
                format!(
                    "{spacings:?} is given beside space directions: a NRRD header gives one or the other"
                ),
            ));
        }
        let vs = vectors(text).ok_or_else(|| {
            Error::invalid(
                path,
                "space directions",
                format!("{text:?} is not (x,y,z) (x,y,z) (x,y,z)"),
            )
        })?;
        // One entry per axis, each a vector: `none` marks a non-spatial axis, which a 3-D
        // volume has not (a 4-D one's is its frame axis, left out here).
        let vs = without_frame_axis(vs, frame_axis.as_ref(), dimension).unwrap_or_default();
        let cols: Vec<DVec3> = vs.iter().flatten().map(|&c| c * space_mm).collect();
        if vs.len() != 3 || cols.len() != 3 || cols.iter().any(|c| !c.is_finite()) {
            return Err(Error::invalid(
                path,
                "space directions",
                format!("{text:?} is not three finite vectors, one per axis"),
            ));
        }
        let lengths = [cols[0].length(), cols[1].length(), cols[2].length()];
        if let Some(i) = (0..3).find(|&i| !(lengths[i].is_finite() && lengths[i] > 0.0)) {
            return Err(Error::invalid(
                path,
                "space directions",
                format!(
                    "{text:?}: axis {i}'s direction {:?} has no length a voxel can step",
                    cols[i].to_array()
                ),
            ));
        }
        (
            [cols[0], cols[1], cols[2]],
            "space directions + space origin",
            "space directions",
        )
    } else if let (Some(text), Some(words)) = (get("spacings"), axis_words("spacings", "numbers")?)
    {
        let s: Vec<f64> = words
            .iter()
            .map(|v| v.parse().ok())
            .collect::<Option<_>>()
            .filter(|v: &Vec<f64>| v.len() == 3)
            .ok_or_else(|| {
                Error::invalid(path, "spacings", format!("{text:?} is not 3 numbers"))
            })?;
        let mm = scales("units", &mut warnings)?;
        let s = [s[0] * mm.x, s[1] * mm.y, s[2] * mm.z];
        check_spacing(path, "spacings", s)?;
        (
            [DVec3::X * s[0], DVec3::Y * s[1], DVec3::Z * s[2]],
            "spacings (axis-aligned)",
            "spacings",
        )
    } else {
        warnings.push("no space directions or spacings: 1 mm isotropic, axis-aligned".into());
        ([DVec3::X, DVec3::Y, DVec3::Z], "none (1 mm identity)", "")
    };
    let m = DMat3::from_cols(columns[0] * flip, columns[1] * flip, columns[2] * flip);
    if let Some(problem) = firsthit_core::affine_problem(&DAffine3::from_mat3(m)) {
        return Err(Error::invalid(
            path,
            field,
            format!("make an affine that {problem}"),
        ));
    }
    let voxel_to_world = DAffine3::from_mat3_translation(m, origin * flip);

    let data_file = get("data file").map(str::to_string);
    let (data_files, subdim) = match &data_file {
        Some(text) => {
            let words: Vec<&str> = text.split_whitespace().collect();
            data_files(path, "data file", text, &words, listed, &sizes).map_err(
                |e| match list_cut {
                    true => e.with_hint(&format!(" (the header is read up to {MAX_HEADER} bytes)")),
                    false => e,
                },
            )?
        }
        None => (Vec::new(), dimension),
    };
    if data_file.is_none() && header_len.is_none() {
        return Err(Error::invalid(
            path,
            "header",
            if bytes.len() > MAX_HEADER {
                format!("has no blank line ending it within {MAX_HEADER} bytes, and no data file")
            } else {
                "has no blank line ending it and no data file".to_string()
            },
        ));
    }
    let int_field = |name: &str, lo: i64| -> Result<i64, Error> {
        match get(name) {
            None => Ok(0),
            Some(t) => t.parse::<i64>().ok().filter(|&v| v >= lo).ok_or_else(|| {
                Error::invalid(path, name, format!("{t:?} is not an integer >= {lo}"))
            }),
        }
    };
    let line_skip = int_field("line skip", 0)? as u64;
    let byte_skip = int_field("byte skip", -1)?;
    if byte_skip == -1 && encoding != Encoding::Raw {
        return Err(Error::invalid(path, "byte skip", "-1 needs raw encoding"));
    }
    Ok(NrrdHeader {
        scalar,
        dims,
        frame_axis,
        endian,
        encoding,
        voxel_to_world,
        affine_source: affine_source.into(),
        data_file,
        data_files,
        subdim,
        line_skip,
        byte_skip,
        file_skip: 0,
        header_len: header_len.unwrap_or(bytes.len()),
        warnings,
        has_space: get("space").is_some(),
    })
}

/// The samples of frame `frame` along `f`'s axis of a 4-D array whose other axes hold `dims`
/// (axis 0 fastest), `elem` bytes each, in the order of those axes. `all` holds the whole
/// array.
fn frame_samples(
    all: &[u8],
    dims: [usize; 3],
    f: &FrameAxis,
    frame: usize,
    elem: usize,
) -> Vec<u8> {
    let mut sizes = dims.to_vec();
    sizes.insert(f.axis, f.frames);
    let mut stride = [0usize; 4];
    let mut step = elem;
    for a in 0..4 {
        stride[a] = step;
        step *= sizes[a];
    }
    let [i, j, k] = [0, 1, 2].map(|n| n + usize::from(n >= f.axis));
    let base = frame * stride[f.axis];
    let mut out = Vec::with_capacity(dims.iter().product::<usize>() * elem);
    for z in 0..sizes[k] {
        for y in 0..sizes[j] {
            let row = base + y * stride[j] + z * stride[k];
            if stride[i] == elem {
                out.extend_from_slice(&all[row..row + sizes[i] * elem]);
            } else {
                for x in 0..sizes[i] {
                    let at = row + x * stride[i];
                    out.extend_from_slice(&all[at..at + elem]);
                }
            }
        }
    }
    out
}

/// Of a stream of a 4-D array's bytes (a 3-D one's: all of them), the bytes of frame
/// `frame`: of every run of the axes below the frame axis times the frames, the part of that
/// frame, in the order of the other axes. The stream is read a block at a time (a frame axis
/// first, as diffusion MR is written, makes runs of one sample); `read` counts its bytes.
struct FrameBytes<'r> {
    stream: &'r mut dyn Read,
    /// The bytes of one run of the axes below the frame axis, and of one per frame.
    run: u64,
    period: u64,
    /// Where the frame's run starts within each period.
    offset: u64,
    /// The bytes read from the stream, and the block they pass through.
    read: u64,
    block: Vec<u8>,
    /// The block's bytes handed on or passed over, and those it holds.
    at: usize,
    filled: usize,
}

impl<'r> FrameBytes<'r> {
    fn new(
        stream: &'r mut dyn Read,
        dims: [usize; 3],
        axis: Option<&FrameAxis>,
        frame: usize,
        elem: usize,
    ) -> Self {
        // The header's sizes fit in u64 once multiplied (checked before): so do these.
        let (run, frames) = match axis {
            Some(f) => (
                dims[..f.axis]
                    .iter()
                    .fold(elem as u64, |n, &d| n * d as u64),
                f.frames as u64,
            ),
            None => (dims.iter().fold(elem as u64, |n, &d| n * d as u64), 1),
        };
        FrameBytes {
            stream,
            run,
            period: run * frames,
            offset: run * frame as u64,
            read: 0,
            block: vec![0; 1 << 16],
            at: 0,
            filled: 0,
        }
    }
}

impl Read for FrameBytes<'_> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let mut out = 0;
        while out < buf.len() {
            if self.at == self.filled {
                // Handed on what there was: said before waiting for more.
                if out > 0 {
                    break;
                }
                let k = match self.stream.read(&mut self.block) {
                    Ok(k) => k,
                    Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
                    Err(e) => return Err(e),
                };
                if k == 0 {
                    break;
                }
                (self.at, self.filled) = (0, k);
                self.read += k as u64;
            }
            // The stream position of the block's next byte, within its period.
            let phase = (self.read - (self.filled - self.at) as u64) % self.period;
            let here = (self.filled - self.at) as u64;
            if phase < self.offset {
                self.at += (self.offset - phase).min(here) as usize;
            } else if phase < self.offset + self.run {
                let n = (self.offset + self.run - phase)
                    .min(here)
                    .min((buf.len() - out) as u64) as usize;
                buf[out..out + n].copy_from_slice(&self.block[self.at..self.at + n]);
                (out, self.at) = (out + n, self.at + n);
            } else {
                self.at += (self.period - phase).min(here) as usize;
            }
        }
        Ok(out)
    }
}

/// The `n` raw bytes of `data` after `byte_skip` (-1: the data's last `n`); `short` says
/// what is wrong.
fn raw_body<'d>(
    data: &'d [u8],
    n: u64,
    (byte_skip, skip_field, file_skip): (i64, &str, u64),
    short: &dyn Fn(String) -> Error,
) -> Result<&'d [u8], Error> {
    let n = usize::try_from(n).map_err(|_| short("more than this machine can address".into()))?;
    let skip = if byte_skip == -1 {
        data.len()
            .checked_sub(n)
            .ok_or_else(|| short(format!("the data holds {}", data.len())))?
    } else {
        byte_skip as usize
    };
    data.get(skip..).and_then(|d| d.get(..n)).ok_or_else(|| {
        short(format!(
            "the data after {skip_field} {} holds {}",
            if file_skip > 0 {
                file_skip as i64
            } else {
                byte_skip
            },
            data.len().saturating_sub(skip)
        ))
    })
}

/// The inflated bytes of `data`, compressed as `encoding` says (gzip or zlib).
fn inflater<'a>(encoding: Encoding, data: &'a [u8]) -> Box<dyn Read + 'a> {
    if encoding == Encoding::Zlib && !crate::gz::gzipped(data) {
        Box::new(flate2::bufread::ZlibDecoder::new(data))
    } else {
        Box::new(crate::gz::Members::new(data))
    }
}

/// The `n` bytes the `encoding` (gzip or zlib) stream `data` holds after its first `skip`,
/// appended to `out`; the stream must end there.
#[allow(clippy::too_many_arguments)]
fn inflate_into(
    path: &Path,
    encoding: Encoding,
    data: &[u8],
    n: u64,
    (skip, skip_field): (u64, &str),
    out: &mut Vec<u8>,
    short: &dyn Fn(String) -> Error,
) -> Result<(), Error> {
    let name = encoding.name();
    let total = n
        .checked_add(skip)
        .filter(|&t| t <= (data.len() as u64).saturating_mul(MAX_GZIP_RATIO))
        .ok_or_else(|| {
            short(format!(
                "a {name} stream of {} bytes cannot hold {n} after {skip_field} {skip}",
                data.len()
            ))
        })?;
    let damaged =
        |e: std::io::Error| Error::invalid(path, "data", format!("{name} stream is damaged: {e}"));
    let mut inflate = inflater(encoding, data);
    let skipped = crate::gz::skip(&mut inflate, skip).map_err(damaged)?;
    let before = out.len();
    (&mut inflate).take(n).read_to_end(out).map_err(damaged)?;
    let got = skipped + (out.len() - before) as u64;
    let mut extra = [0u8; 1];
    if got < total {
        return Err(short(format!(
            "its {name} stream holds {got} bytes, not {total}"
        )));
    }
    if inflate.read(&mut extra).map_err(damaged)? > 0 {
        return Err(short(format!(
            "its {name} stream holds more than {total} bytes"
        )));
    }
    Ok(())
}

/// The `n` bytes of hex text in `data` after `byte_skip`.
fn hex_bytes(
    path: &Path,
    data: &[u8],
    n: u64,
    byte_skip: i64,
    short: &dyn Fn(String) -> Error,
) -> Result<Vec<u8>, Error> {
    let skip = (byte_skip.max(0) as usize).min(data.len());
    let text = &data[skip..];
    // Two digits per byte.
    if n > (text.len() as u64) / 2 {
        return Err(short(format!(
            "{} characters of hex cannot hold that",
            text.len()
        )));
    }
    unhex(path, text, n as usize)
}

/// The `count` numbers of ascii text in `data` after `byte_skip`.
fn ascii_values(
    path: &Path,
    data: &[u8],
    count: u64,
    byte_skip: i64,
    short: &dyn Fn(String) -> Error,
) -> Result<Vec<f64>, Error> {
    let skip = (byte_skip.max(0) as usize).min(data.len());
    let text = std::str::from_utf8(&data[skip..])
        .map_err(|_| Error::invalid(path, "data", "ascii data is not text"))?;
    // Every value takes at least two bytes (a digit and a separator), the last one.
    if count > (text.len() as u64).div_ceil(2) {
        return Err(short(format!(
            "the text of {} bytes cannot hold {count} values",
            text.len()
        )));
    }
    let mut values = Vec::with_capacity(count as usize);
    for (i, word) in text.split_ascii_whitespace().enumerate() {
        let v: f64 = word.parse().map_err(|_| {
            Error::invalid(path, "data", format!("value {i} {word:?} is not a number"))
        })?;
        values.push(v);
        if values.len() as u64 > count {
            break;
        }
    }
    if values.len() as u64 != count {
        return Err(Error::invalid(
            path,
            "data",
            format!(
                "holds {} values{}, sizes need {count}",
                values.len(),
                if values.len() as u64 > count {
                    " or more"
                } else {
                    ""
                }
            ),
        ));
    }
    Ok(values)
}

/// A 4-D file's frame of `values` (all of them, `pick` gathering a frame's bytes); a 3-D
/// file's values as they are.
fn frame_values(
    values: Vec<f64>,
    pick: &dyn Fn(&[u8], usize) -> Vec<u8>,
    four_d: bool,
) -> Vec<f64> {
    if !four_d {
        return values;
    }
    pick(bytemuck::cast_slice(&values), 8)
        .chunks_exact(8)
        .map(|b| f64::from_ne_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]]))
        .collect()
}

/// The `n` bytes that `text` spells in hexadecimal digits, two to a byte (either case), with
/// whitespace anywhere between them; anything but whitespace after them is refused (as more
/// ascii values than the sizes need are).
fn unhex(path: &Path, text: &[u8], n: usize) -> Result<Vec<u8>, Error> {
    let mut out = Vec::with_capacity(n);
    let mut high = None;
    for (at, &c) in text.iter().enumerate() {
        if c.is_ascii_whitespace() {
            continue;
        }
        if out.len() == n {
            return Err(Error::invalid(
                path,
                "data",
                format!(
                    "holds more than the {n} bytes sizes need: hex character {at} is {:?}",
                    c as char
                ),
            ));
        }
        let digit = (c as char).to_digit(16).ok_or_else(|| {
            Error::invalid(
                path,
                "data",
                format!(
                    "hex character {at} is {:?}, not a hexadecimal digit",
                    c as char
                ),
            )
        })? as u8;
        match high.take() {
            None => high = Some(digit),
            Some(h) => out.push(h << 4 | digit),
        }
    }
    if out.len() < n {
        return Err(Error::invalid(
            path,
            "data",
            format!(
                "the hex digits spell {} bytes{}, sizes need {n}",
                out.len(),
                if high.is_some() { " and a half" } else { "" }
            ),
        ));
    }
    Ok(out)
}

/// `data` after its first `skip` bytes (a MetaImage's `HeaderSize`), which it must hold.
fn skip_file_bytes<'d>(
    path: &Path,
    data: &'d [u8],
    skip: u64,
    dialect: &Dialect,
) -> Result<&'d [u8], Error> {
    usize::try_from(skip)
        .ok()
        .and_then(|s| data.get(s..))
        .ok_or_else(|| {
            Error::invalid(
                path,
                dialect.skip,
                format!("{skip} is beyond the {} bytes of the file", data.len()),
            )
        })
}

/// Skips `lines` newline-terminated lines.
fn skip_lines(path: &Path, data: &[u8], lines: u64) -> Result<usize, Error> {
    let mut at = 0usize;
    for _ in 0..lines {
        let nl = data[at..].iter().position(|&b| b == b'\n').ok_or_else(|| {
            Error::invalid(
                path,
                "line skip",
                format!("{lines} lines run past the end of the data"),
            )
        })?;
        at += nl + 1;
    }
    Ok(at)
}

/// What a header format calls the fields the shared decoder names in its errors, and the
/// format's name in `Info::format`: NRRD's, or a MetaImage's translated to NRRD's terms.
pub(crate) struct Dialect {
    /// The format, as `info` names it (`NRRD`, `MetaImage`).
    pub format: &'static str,
    /// The field giving the sizes (`sizes`, `DimSize`).
    pub sizes: &'static str,
    /// The field giving the bytes before the data (`byte skip`, `HeaderSize`).
    pub skip: &'static str,
    /// The field naming the data files (`data file`, `ElementDataFile`).
    pub data_file: &'static str,
}

const NRRD: Dialect = Dialect {
    format: "NRRD",
    sizes: "sizes",
    skip: "byte skip",
    data_file: "data file",
};

/// How much of a data file is read: all of it, or as much of its start or its end as raw
/// samples at a known place need.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Part {
    /// The whole file (compressed or text data, or lines to skip).
    All,
    /// Its first bytes.
    Head(u64),
    /// Its last bytes (`byte skip: -1`, a MetaImage's `HeaderSize = -1`).
    Tail(u64),
}

/// The part of a data file that `n` bytes of `h`'s data need.
fn part_to_read(h: &NrrdHeader, n: u64) -> Part {
    if h.encoding != Encoding::Raw || h.line_skip != 0 {
        return Part::All;
    }
    match h.byte_skip {
        -1 => Part::Tail(n),
        skip => Part::Head(n.saturating_add(skip as u64).saturating_add(h.file_skip)),
    }
}

/// Reads `part` of a header's data file `name`, found beside `path`; `field` names the
/// header's field in errors.
pub(crate) fn read_beside(
    path: &Path,
    field: &str,
    name: &str,
    part: Part,
) -> Result<(std::path::PathBuf, Vec<u8>), Error> {
    let p = path.parent().unwrap_or(Path::new(".")).join(name);
    let fail = |e: String| Error::invalid(path, field, format!("{}: {e}", p.display()));
    // A device or a pipe (`/dev/zero`) would be read without end.
    let meta = std::fs::metadata(&p).map_err(|e| fail(e.to_string()))?;
    if !meta.is_file() {
        return Err(fail("is not a regular file".into()));
    }
    let mut b = Vec::new();
    std::fs::File::open(&p)
        .and_then(|mut f| {
            let n = match part {
                Part::All => u64::MAX,
                Part::Head(n) => n,
                Part::Tail(n) => {
                    use std::io::Seek;
                    f.seek(std::io::SeekFrom::Start(meta.len().saturating_sub(n)))?;
                    n
                }
            };
            f.take(n).read_to_end(&mut b)
        })
        .map_err(|e| fail(e.to_string()))?;
    Ok((p, b))
}

/// Loads a NRRD file: frame `frame` of a 4-D one (0 first), a 3-D one with `frame` 0.
pub fn load_nrrd(path: &Path, frame: usize) -> Result<Loaded, Error> {
    let bytes = crate::read_regular_file(path)?;
    let h = parse_nrrd_header(path, &bytes)?;
    decode(path, &bytes, h, frame, &NRRD, |name, part| {
        read_beside(path, NRRD.data_file, name, part)
    })
}

/// Decodes a NRRD held in memory; `path` only names it in errors. A detached data file is
/// refused (the fuzz target's entry point).
pub fn load_nrrd_bytes(path: &Path, bytes: &[u8], frame: usize) -> Result<Loaded, Error> {
    let h = parse_nrrd_header(path, bytes)?;
    decode(path, bytes, h, frame, &NRRD, |name, _| {
        Err(Error::unsupported(
            path,
            NRRD.data_file,
            format!("{name} (in-memory {})", NRRD.format),
        ))
    })
}

/// Frame `frame` of the data `h` describes (attached to `bytes`, the whole file, or in the
/// files `read_detached` reads), and what was learnt on the way; `dialect` names the fields.
pub(crate) fn decode(
    path: &Path,
    bytes: &[u8],
    h: NrrdHeader,
    frame: usize,
    dialect: &Dialect,
    read_detached: impl Fn(&str, Part) -> Result<(std::path::PathBuf, Vec<u8>), Error>,
) -> Result<Loaded, Error> {
    let frames = h.frame_axis.as_ref().map_or(1, |f| f.frames);
    if frame >= frames {
        return Err(Error::invalid(
            path,
            "--frame",
            match &h.frame_axis {
                Some(f) => format!(
                    "{frame}: the file has {frames} frames (axis {}, {})",
                    f.axis, f.kind
                ),
                None => format!("{frame}: the file is 3-D, a single frame"),
            },
        ));
    }
    let shape = match &h.frame_axis {
        Some(f) => {
            let mut s = h.dims.to_vec();
            s.insert(f.axis, f.frames);
            format!("{s:?}")
        }
        None => format!("{:?}", h.dims),
    };
    let overflow = || Error::invalid(path, dialect.sizes, format!("{shape} overflows"));
    let frame_bytes = data_bytes(h.dims, h.scalar.size()).ok_or_else(overflow)?;
    let need = frame_bytes
        .checked_mul(frames as u64)
        .ok_or_else(overflow)?;
    // The samples of the frame among the data's (a 3-D file's are all of them).
    let pick = |all: &[u8], elem: usize| -> Vec<u8> {
        match &h.frame_axis {
            Some(f) => frame_samples(all, h.dims, f, frame, elem),
            None => all.to_vec(),
        }
    };
    let endian = h.endian.unwrap_or_default();
    let volume = if h.data_files.len() > 1 {
        // Several data files, each holding its share: their bytes (or values) one after the
        // other, then the frame's. A frame along the slowest axis lies in a run of the files
        // (each frame in a file of its own, as a sequence is often written): only those are
        // read, and only the frame's bytes kept.
        let files = h.data_files.len() as u64;
        let part = need / files;
        let elem = h.scalar.size() as u64;
        let (lo, hi, gathered) = match &h.frame_axis {
            Some(f) if f.axis == 3 => (
                frame as u64 * frame_bytes,
                (frame as u64 + 1) * frame_bytes,
                true,
            ),
            Some(_) => (0, need, false),
            None => (0, need, true),
        };
        let mut all: Vec<u8> = Vec::new();
        let mut values: Vec<f64> = Vec::new();
        for (k, name) in h.data_files.iter().enumerate() {
            let (from, to) = (k as u64 * part, (k as u64 + 1) * part);
            if to <= lo || from >= hi {
                continue;
            }
            let (p, file) = read_detached(name, part_to_read(&h, part))?;
            let start = skip_lines(&p, &file, h.line_skip)?;
            let data = skip_file_bytes(&p, &file[start..], h.file_skip, dialect)?;
            let short = |what: String| {
                Error::invalid(
                    &p,
                    "data",
                    format!(
                        "{what}; each of the {files} data files holds {part} bytes of {shape} {}",
                        h.scalar.name()
                    ),
                )
            };
            // The part of this file's share within lo..hi.
            let keep = (lo.max(from) - from) as usize..(hi.min(to) - from) as usize;
            match h.encoding {
                Encoding::Raw => all.extend_from_slice(
                    &raw_body(data, part, (h.byte_skip, dialect.skip, h.file_skip), &short)?[keep],
                ),
                Encoding::Gzip | Encoding::Zlib => {
                    let mut piece = Vec::new();
                    let skip = (h.byte_skip as u64, dialect.skip);
                    inflate_into(&p, h.encoding, data, part, skip, &mut piece, &short)?;
                    all.extend_from_slice(&piece[keep]);
                }
                Encoding::Hex => {
                    all.extend_from_slice(&hex_bytes(&p, data, part, h.byte_skip, &short)?[keep])
                }
                Encoding::Ascii => {
                    let piece = ascii_values(&p, data, part / elem, h.byte_skip, &short)?;
                    let keep = keep.start / elem as usize..keep.end / elem as usize;
                    values.extend_from_slice(&piece[keep]);
                }
            }
        }
        match h.encoding {
            Encoding::Ascii => {
                let values = if gathered {
                    values
                } else {
                    frame_values(values, &pick, true)
                };
                samples::from_values(path, &values, h.scalar, h.dims, h.voxel_to_world)?
            }
            _ => {
                let body = if gathered {
                    all
                } else {
                    pick(&all, h.scalar.size())
                };
                samples::decode(path, &body, h.scalar, endian, h.dims, h.voxel_to_world)?
            }
        }
    } else {
        // (A list or a format may name one file: the name it gives.)
        let (data_path, file): (_, Cow<'_, [u8]>) = match h.data_files.first() {
            Some(name) => {
                // Raw samples at a known place: no more of the file than they need is read.
                let (p, b) = read_detached(name, part_to_read(&h, need))?;
                (p, Cow::Owned(b))
            }
            None => (path.to_path_buf(), Cow::Borrowed(&bytes[h.header_len..])),
        };
        let dp = data_path.as_path();
        let start = skip_lines(dp, &file, h.line_skip)?;
        let data = skip_file_bytes(dp, &file[start..], h.file_skip, dialect)?;
        // A data file of its own is named too: the header's path alone would not say which.
        let within = match h.data_files.is_empty() {
            true => String::new(),
            false => format!(" (in {})", dp.display()),
        };
        let too_big = |what: &str| {
            Error::invalid(
                path,
                dialect.sizes,
                format!(
                    "{shape} of {} need {need} bytes; {what}{within}",
                    h.scalar.name()
                ),
            )
        };
        match h.encoding {
            Encoding::Raw => {
                let skip = (h.byte_skip, dialect.skip, h.file_skip);
                let body = raw_body(data, need, skip, &|what: String| too_big(&what))?;
                match h.frame_axis {
                    Some(_) => {
                        let body = pick(body, h.scalar.size());
                        samples::decode(dp, &body, h.scalar, endian, h.dims, h.voxel_to_world)?
                    }
                    None => samples::decode(dp, body, h.scalar, endian, h.dims, h.voxel_to_world)?,
                }
            }
            Encoding::Gzip | Encoding::Zlib => {
                let name = h.encoding.name();
                let skip = h.byte_skip as u64;
                let total = need.checked_add(skip).ok_or_else(|| too_big("overflows"))?;
                if total > (data.len() as u64).saturating_mul(MAX_GZIP_RATIO) {
                    return Err(too_big(&format!(
                        "a {name} stream of {} bytes cannot hold that",
                        data.len()
                    )));
                }
                usize::try_from(total)
                    .map_err(|_| too_big("more than this machine can address"))?;
                // Inflated a block at a time straight into the volume (the claim passed the ratio
                // test, but a damaged stream may end long before it); then the stream must end,
                // which checks its CRC.
                let damaged = |e: std::io::Error| {
                    Error::invalid(dp, "data", format!("{name} stream is damaged: {e}"))
                };
                let holds = |got: u64, more: bool| {
                    Error::invalid(
                        dp,
                        "data",
                        format!(
                            "{name} stream holds {got} bytes{}, {} need {total}",
                            if more { " or more" } else { "" },
                            dialect.sizes
                        ),
                    )
                };
                let mut inflate = inflater(h.encoding, data);
                let skipped = crate::gz::skip(&mut inflate, skip).map_err(damaged)?;
                if skipped < skip {
                    return Err(holds(skipped, false));
                }
                // The frame's bytes picked from the inflating stream as they pass (never the
                // whole 4-D data in memory), then the rest of the data read into nothing.
                let mut data_only = (&mut inflate).take(need);
                let mut frame_only = FrameBytes::new(
                    &mut data_only,
                    h.dims,
                    h.frame_axis.as_ref(),
                    frame,
                    h.scalar.size(),
                );
                let v = samples::decode_stream(
                    dp,
                    &mut frame_only,
                    h.scalar,
                    endian,
                    h.dims,
                    h.voxel_to_world,
                    data.len().saturating_mul(4),
                    &damaged,
                )?;
                let read = frame_only.read;
                let v = v.map_err(|_| holds(skip + read, false))?;
                let after = need - read;
                let rest = crate::gz::skip(&mut inflate, after).map_err(damaged)?;
                if rest < after {
                    return Err(holds(skip + read + rest, false));
                }
                let mut extra = [0u8; 1];
                if inflate.read(&mut extra).map_err(damaged)? > 0 {
                    return Err(holds(total + 1, true));
                }
                v
            }
            Encoding::Ascii => {
                let count = need / h.scalar.size() as u64;
                let values =
                    ascii_values(dp, data, count, h.byte_skip, &|what: String| too_big(&what))?;
                let values = frame_values(values, &pick, h.frame_axis.is_some());
                samples::from_values(dp, &values, h.scalar, h.dims, h.voxel_to_world)?
            }
            Encoding::Hex => {
                let all = hex_bytes(dp, data, need, h.byte_skip, &|what: String| too_big(&what))?;
                let body = pick(&all, h.scalar.size());
                samples::decode(dp, &body, h.scalar, endian, h.dims, h.voxel_to_world)?
            }
        }
    };
    let mut warnings = h.warnings.clone();
    warnings.extend(samples::conversion_note(h.scalar));
    let mut format = format!("{} ({})", dialect.format, h.encoding.name());
    if h.data_file.is_some() {
        format.push_str(", detached data");
    }
    if let Some(f) = &h.frame_axis {
        let frames = match f.frames {
            1 => "1 frame".to_string(),
            n => format!("{n} frames"),
        };
        format.push_str(&format!(", 4-D ({frames} along axis {})", f.axis));
        if f.frames > 1 {
            warnings.push(format!(
                "frame {frame} of {} (along axis {}, {})",
                f.frames, f.axis, f.kind
            ));
        }
    }
    Ok(Loaded {
        volume,
        info: Info {
            format,
            file_type: h.scalar,
            affine_source: h.affine_source,
            voxel_to_world: h.voxel_to_world,
            warnings,
            space: if h.has_space {
                crate::Space::Scanner
            } else {
                crate::Space::Unknown
            },
            frames,
            window: None,
        },
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Raw samples at the end of a data file (`byte skip: -1`) are read from its end: only
    /// they, not the file before them, which may be gigabytes of another header or data.
    #[test]
    fn a_data_file_is_read_only_where_its_samples_are() {
        let dir = tempfile::tempdir().unwrap();
        let header = dir.path().join("h.nhdr");
        let data: Vec<u8> = (0..1000u32).map(|i| (i % 251) as u8).collect();
        std::fs::write(dir.path().join("d.raw"), &data).unwrap();
        for (part, want) in [
            (Part::All, &data[..]),
            (Part::Head(10), &data[..10]),
            (Part::Tail(10), &data[990..]),
            (Part::Tail(5000), &data[..]),
        ] {
            let (_, got) = read_beside(&header, "data file", "d.raw", part).unwrap();
            assert!(got == want, "{part:?}: {} bytes", got.len());
        }
        let h = |encoding, byte_skip, line_skip| NrrdHeader {
            encoding,
            byte_skip,
            line_skip,
            ..parse_nrrd_header(
                &header,
                b"NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2 2 2\nencoding: raw\n\n",
            )
            .unwrap()
        };
        assert_eq!(part_to_read(&h(Encoding::Raw, -1, 0), 8), Part::Tail(8));
        assert_eq!(part_to_read(&h(Encoding::Raw, 4, 0), 8), Part::Head(12));
        assert_eq!(part_to_read(&h(Encoding::Raw, 0, 1), 8), Part::All);
        assert_eq!(part_to_read(&h(Encoding::Gzip, 0, 0), 8), Part::All);
    }

    /// A reader that hands out at most `step` bytes a call.
    struct Trickle<'a> {
        data: &'a [u8],
        step: usize,
    }

    impl Read for Trickle<'_> {
        fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
            let n = buf.len().min(self.step).min(self.data.len());
            buf[..n].copy_from_slice(&self.data[..n]);
            self.data = &self.data[n..];
            Ok(n)
        }
    }

    /// A frame's bytes picked from a stream as it passes are those gathered from the whole
    /// array, for every frame axis and frame, whatever sizes the stream's reads come in and
    /// the reader asks for, and the bytes read from the stream are all of it; then on a
    /// 300 KB array, whose runs and periods cross the 64 KiB blocks.
    #[test]
    fn frame_bytes_from_a_stream_are_the_frame_gathered_from_the_whole() {
        let (dims, frames, elem) = ([13usize, 11, 7], 3usize, 2usize);
        for axis in 0..4 {
            let mut sizes = dims.to_vec();
            sizes.insert(axis, frames);
            let n: usize = sizes.iter().product::<usize>() * elem;
            let all: Vec<u8> = (0..n).map(|i| (i * 7 + i / 251) as u8).collect();
            let f = FrameAxis {
                axis,
                frames,
                kind: "list".into(),
            };
            for frame in 0..frames {
                let want = frame_samples(&all, dims, &f, frame, elem);
                for (step, ask) in [
                    (1, 3),
                    (7, 5),
                    (4096, 4096),
                    (1 << 20, 1 << 20),
                    (100_003, 777),
                ] {
                    let mut stream = Trickle { data: &all, step };
                    let mut picked = FrameBytes::new(&mut stream, dims, Some(&f), frame, elem);
                    let mut got = Vec::new();
                    let mut chunk = vec![0u8; ask];
                    loop {
                        let k = picked.read(&mut chunk).unwrap();
                        if k == 0 {
                            break;
                        }
                        got.extend_from_slice(&chunk[..k]);
                    }
                    assert!(
                        got == want,
                        "axis {axis} frame {frame} step {step} ask {ask}"
                    );
                    assert_eq!(picked.read, n as u64);
                }
            }
        }
        // Large: 300 KB, so periods and runs cross the 64 KiB block.
        let (dims, frames) = ([50usize, 60, 25], 2usize);
        for axis in [0, 2, 3] {
            let mut sizes = dims.to_vec();
            sizes.insert(axis, frames);
            let n: usize = sizes.iter().product::<usize>() * elem;
            let all: Vec<u8> = (0..n).map(|i| (i % 253) as u8).collect();
            let f = FrameAxis {
                axis,
                frames,
                kind: "list".into(),
            };
            let want = frame_samples(&all, dims, &f, 1, elem);
            let mut stream = Trickle {
                data: &all,
                step: 10_007,
            };
            let mut picked = FrameBytes::new(&mut stream, dims, Some(&f), 1, elem);
            let mut got = Vec::new();
            picked.read_to_end(&mut got).unwrap();
            assert!(got == want, "axis {axis}");
        }
    }
}
