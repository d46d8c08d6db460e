//! NIfTI-1 and NIfTI-2 (`.nii`, `.nii.gz`, `.hdr`/`.img` pairs, gzipped or not).
//!
//! One parser reads both header layouts (348 and 540 bytes; the same fields at other widths)
//! in either byte order, and validates every field before anything is allocated. The nifti
//! crate reads NIfTI-1 only and was seen to panic on malformed headers, and NIfTI-2 needs a
//! parser of its own anyway; one validated parser serves both.
//!
//! The affine follows nibabel's rule: the sform when `sform_code > 0`, else the qform when
//! `qform_code > 0`, else pixdim scaling with the grid centred and x flipped (nibabel's
//! `shape_zoom_affine`). NIfTI's world is RAS; it is turned into LPS by negating x and y.

use crate::gz::{FileBytes, maybe_gunzip, read_maybe_gz};
use crate::raw::data_bytes;
use crate::{Endian, Error, Info, Loaded, ScalarType, samples};
use firsthit_core::glam::{DAffine3, DMat3, DVec3};
use std::path::{Path, PathBuf};

/// What a NIfTI header says, validated.
#[derive(Debug, Clone, PartialEq)]
pub struct NiftiHeader {
    /// 1 or 2; 0 for an Analyze 7.5 header (NIfTI-1's ancestor: no magic, no orientation).
    pub version: u8,
    /// Byte order of header and data.
    pub endian: Endian,
    /// Sample type.
    pub scalar: ScalarType,
    /// Spatial voxels per axis.
    pub dims: [usize; 3],
    /// Frames (the product of dims 4 to 7), at least 1.
    pub frames: usize,
    /// Byte offset of the data (in the .nii, or in the .img of a pair).
    pub vox_offset: u64,
    /// Intensity scaling, when it changes values (slope not 0 or 1, or intercept not 0).
    pub scaling: Option<(f64, f64)>,
    /// Voxel-to-world in LPS mm.
    pub voxel_to_world: DAffine3,
    /// `sform`, `qform` or `pixdim`.
    pub affine_source: String,
    /// The space of the form the affine came from (scanner for pixdim).
    pub space: crate::Space,
    /// The header says the data is in a separate `.img` file.
    pub pair: bool,
    /// What `xyzt_units` made of the affine, when not millimetres as they stand: metres or
    /// microns converted, or a code that is no spatial unit.
    pub units_note: Option<String>,
    /// How an Analyze header was read where it leaves things open (its origin, its scaling).
    pub notes: Vec<String>,
}

impl NiftiHeader {
    /// Where the last frame's samples end, counted from the data file's start; `None` if that
    /// overflows.
    fn data_end(&self) -> Option<u64> {
        data_bytes(self.dims, self.scalar.size())
            .and_then(|n| n.checked_mul(self.frames as u64))
            .and_then(|n| n.checked_add(self.vox_offset))
    }
}

struct Fields<'a> {
    b: &'a [u8],
    endian: Endian,
}

impl Fields<'_> {
    fn bytes<const N: usize>(&self, at: usize) -> [u8; N] {
        let mut a = [0u8; N];
        a.copy_from_slice(&self.b[at..at + N]);
        a
    }
    fn i16(&self, at: usize) -> i16 {
        let a = self.bytes::<2>(at);
        if self.endian == Endian::Little {
            i16::from_le_bytes(a)
        } else {
            i16::from_be_bytes(a)
        }
    }
    fn i32(&self, at: usize) -> i32 {
        let a = self.bytes::<4>(at);
        if self.endian == Endian::Little {
            i32::from_le_bytes(a)
        } else {
            i32::from_be_bytes(a)
        }
    }
    fn i64(&self, at: usize) -> i64 {
        let a = self.bytes::<8>(at);
        if self.endian == Endian::Little {
            i64::from_le_bytes(a)
        } else {
            i64::from_be_bytes(a)
        }
    }
    fn f32(&self, at: usize) -> f64 {
        let a = self.bytes::<4>(at);
        f64::from(if self.endian == Endian::Little {
            f32::from_le_bytes(a)
        } else {
            f32::from_be_bytes(a)
        })
    }
    fn f64(&self, at: usize) -> f64 {
        let a = self.bytes::<8>(at);
        if self.endian == Endian::Little {
            f64::from_le_bytes(a)
        } else {
            f64::from_be_bytes(a)
        }
    }
}

fn scalar(path: &Path, code: i16) -> Result<ScalarType, Error> {
    Ok(match code {
        2 => ScalarType::U8,
        4 => ScalarType::I16,
        8 => ScalarType::I32,
        16 => ScalarType::F32,
        64 => ScalarType::F64,
        256 => ScalarType::I8,
        512 => ScalarType::U16,
        768 => ScalarType::U32,
        1 | 32 | 128 | 1024 | 1280 | 1536 | 1792 | 2048 | 2304 => {
            return Err(Error::unsupported(
                path,
                "datatype",
                format!(
                    "{code} (complex, RGB, 64-bit integer and long double data are not volumes firsthit renders)"
                ),
            ));
        }
        _ => {
            return Err(Error::invalid(
                path,
                "datatype",
                format!("{code} is not a NIfTI (or Analyze) datatype"),
            ));
        }
    })
}

/// nibabel's quaternion to rotation, with `a` recovered from `b, c, d`.
fn quaternion(b: f64, c: f64, d: f64) -> DMat3 {
    let mut bcd = DVec3::new(b, c, d);
    let aa = 1.0 - bcd.length_squared();
    let a = if aa < 0.0 {
        // Slightly over one from rounding: a is 0 and (b, c, d) normalised.
        bcd = bcd.normalize_or_zero();
        0.0
    } else {
        aa.sqrt()
    };
    let (b, c, d) = (bcd.x, bcd.y, bcd.z);
    DMat3::from_cols(
        DVec3::new(
            a * a + b * b - c * c - d * d,
            2.0 * (b * c + a * d),
            2.0 * (b * d - a * c),
        ),
        DVec3::new(
            2.0 * (b * c - a * d),
            a * a + c * c - b * b - d * d,
            2.0 * (c * d + a * b),
        ),
        DVec3::new(
            2.0 * (b * d + a * c),
            2.0 * (c * d - a * b),
            a * a + d * d - c * c - b * b,
        ),
    )
}

/// The spatial dims and the frames (the product of dims 4 to 7) of the header whose `dim[i]`
/// is `int(i)`.
fn extents(path: &Path, int: &dyn Fn(usize) -> i64) -> Result<([usize; 3], usize), Error> {
    let ndim = int(0);
    if !(1..=7).contains(&ndim) {
        return Err(Error::invalid(
            path,
            "dim[0]",
            format!("{ndim} is not 1..7"),
        ));
    }
    let mut extent = [1i64; 7];
    for (i, slot) in extent.iter_mut().enumerate().take(ndim as usize) {
        *slot = int(i + 1);
        if *slot < 1 {
            return Err(Error::invalid(
                path,
                format!("dim[{}]", i + 1),
                format!("{} is not positive", *slot),
            ));
        }
        if *slot > 1 << 24 {
            return Err(Error::invalid(
                path,
                format!("dim[{}]", i + 1),
                format!("{} exceeds 2^24", *slot),
            ));
        }
    }
    let dims = [extent[0] as usize, extent[1] as usize, extent[2] as usize];
    let frames = extent[3..]
        .iter()
        .try_fold(1usize, |n, &e| n.checked_mul(e as usize))
        .ok_or_else(|| Error::invalid(path, "dim", "frames overflow"))?;
    Ok((dims, frames))
}

/// Parses and validates an Analyze 7.5 header (the first 348 bytes of a `.hdr`, decompressed)
/// as the loader reads a `.hdr` without NIfTI's magic; one with it is read as NIfTI. The fuzz
/// target's entry point.
pub fn parse_analyze_header(path: &Path, b: &[u8]) -> Result<NiftiHeader, Error> {
    parse_header(path, b, true)
}

/// An Analyze 7.5 header (`.hdr`, its samples in the `.img` beside it), read as nibabel reads
/// one by default (its SPM2 variant, which SPM writes): the NIfTI-1 layout's ancestor, with
/// no magic and no orientation.
/// - The grid is placed by pixdim with x flipped (i to the patient's left, j anterior, k
///   superior: the radiological storage SPM assumes), its origin the voxel SPM's
///   `originator` names (three i16 at byte 253, 1-based) if set and within the volume's
///   reach (above -dims, below 2 dims, nibabel's test), else the grid's centre.
/// - The samples are scaled by `funused1` (SPM's scale) and `funused2` (SPM2's intercept, 0
///   if not finite) when the scale is finite and not 0; else, where both ranges are set, by
///   `cal_max - cal_min` over `glmax - glmin`.
fn analyze_header(path: &Path, b: &[u8], endian: Endian) -> Result<NiftiHeader, Error> {
    let f = Fields { b, endian };
    let scalar = scalar(path, f.i16(70))?;
    let (dims, frames) = extents(path, &|i| i64::from(f.i16(40 + 2 * i)))?;
    let vox = f.f32(108);
    if !vox.is_finite() || vox < 0.0 || vox.fract() != 0.0 || vox > 1e15 {
        return Err(Error::invalid(
            path,
            "vox_offset",
            format!("{vox} is not a whole number of bytes >= 0"),
        ));
    }
    let mut pixdim = DVec3::new(f.f32(80), f.f32(84), f.f32(88));
    if let Some(i) = (0..3).find(|&i| !pixdim[i].is_finite()) {
        return Err(Error::invalid(
            path,
            format!("pixdim[{}]", i + 1),
            format!("{} is not a voxel size", pixdim[i]),
        ));
    }
    let mut notes = Vec::new();
    // As nibabel reads them (found by a review: they were refused): a negative size as its
    // length (an old way to say the axis is flipped, which nibabel does not follow either),
    // 0 as 1 mm; aloud.
    for i in 0..3 {
        let fixed = if pixdim[i] == 0.0 {
            1.0
        } else {
            pixdim[i].abs()
        };
        if fixed != pixdim[i] {
            notes.push(format!(
                "pixdim[{}] {} read as {fixed}, as nibabel reads it",
                i + 1,
                pixdim[i]
            ));
            pixdim[i] = fixed;
        }
    }
    let code = f.i16(70);
    if ![2, 4, 8, 16, 64].contains(&code) {
        notes.push(format!(
            "datatype {code} ({}) is NIfTI's, not Analyze's: read as NIfTI defines it",
            scalar.name()
        ));
    }
    let (scale, intercept) = (f.f32(112), f.f32(116));
    let (cal_max, cal_min) = (f.f32(124), f.f32(128));
    let (glmax, glmin) = (f64::from(f.i32(140)), f64::from(f.i32(144)));
    let scaling = if scale.is_finite() && scale != 0.0 {
        let inter = if intercept.is_finite() {
            intercept
        } else {
            0.0
        };
        (!(scale == 1.0 && inter == 0.0)).then(|| {
            notes.push(format!(
                "funused1 (SPM's scale) {scale} and funused2 (SPM2's intercept) {inter} \
                 applied, as SPM2 and nibabel apply them"
            ));
            (scale, inter)
        })
    } else if glmax != glmin && cal_max != cal_min {
        // Found by a review: a calibration that is not finite was passed over; nibabel
        // refuses it.
        if !(cal_max - cal_min).is_finite() {
            return Err(Error::invalid(
                path,
                "cal_max and cal_min",
                format!(
                    "{cal_max} and {cal_min} (with glmax {glmax}, glmin {glmin}, no SPM scale): \
                     a calibration that cannot be applied"
                ),
            ));
        }
        let slope = (cal_max - cal_min) / (glmax - glmin);
        let inter = cal_min - slope * glmin;
        notes.push(format!(
            "no SPM scale (funused1 {scale}): scaled by cal_max - cal_min over glmax - glmin, \
             slope {slope} and intercept {inter}, as SPM2 and nibabel scale it"
        ));
        Some((slope, inter))
    } else {
        None
    };
    let origin = [f.i16(253), f.i16(255), f.i16(257)].map(f64::from);
    let extent = dims.map(|d| d as f64);
    let within = (0..3).all(|i| origin[i] > -extent[i] && origin[i] < 2.0 * extent[i]);
    let (centre, source) = if origin.iter().any(|&o| o != 0.0) && within {
        (
            DVec3::from_array(origin) - 1.0,
            "Analyze pixdim and originator (SPM's origin)",
        )
    } else {
        if origin.iter().any(|&o| o != 0.0) {
            notes.push(format!(
                "originator {origin:?} lies beyond the volume's reach: the grid centred, as \
                 nibabel centres it"
            ));
        }
        (
            (DVec3::from_array(extent) - 1.0) * 0.5,
            "Analyze pixdim, centred",
        )
    };
    let zooms = DVec3::new(-pixdim.x, pixdim.y, pixdim.z);
    let ras = DAffine3::from_mat3_translation(DMat3::from_diagonal(zooms), -centre * zooms);
    let lps = crate::ras_lps(ras);
    if let Some(problem) = firsthit_core::affine_problem(&lps) {
        return Err(Error::invalid(
            path,
            "pixdim",
            format!("gives an affine that {problem}"),
        ));
    }
    Ok(NiftiHeader {
        version: 0,
        endian,
        scalar,
        dims,
        frames,
        vox_offset: vox as u64,
        scaling,
        voxel_to_world: lps,
        affine_source: source.into(),
        space: crate::Space::Unknown,
        pair: true,
        units_note: None,
        notes,
    })
}

/// Parses and validates a NIfTI-1 or -2 header from the first bytes of a file (decompressed).
pub fn parse_nifti_header(path: &Path, b: &[u8]) -> Result<NiftiHeader, Error> {
    parse_header(path, b, false)
}

/// [`parse_nifti_header`], or with `analyze` a header of NIfTI-1's size without its magic as
/// Analyze 7.5 ([`analyze_header`]), as nibabel reads a `.hdr`.
fn parse_header(path: &Path, b: &[u8], analyze: bool) -> Result<NiftiHeader, Error> {
    if b.len() < 348 {
        return Err(Error::invalid(
            path,
            "header",
            format!("is {} bytes; NIfTI needs at least 348", b.len()),
        ));
    }
    let first = [b[0], b[1], b[2], b[3]];
    let (endian, size) = match (i32::from_le_bytes(first), i32::from_be_bytes(first)) {
        (n @ (348 | 540), _) => (Endian::Little, n),
        (_, n @ (348 | 540)) => (Endian::Big, n),
        (n, _) => {
            return Err(Error::invalid(
                path,
                "sizeof_hdr",
                format!("{n} is not 348 (NIfTI-1) or 540 (NIfTI-2)"),
            ));
        }
    };
    let version = if size == 348 { 1 } else { 2 };
    if version == 2 && b.len() < 540 {
        return Err(Error::invalid(
            path,
            "header",
            format!("is {} bytes; NIfTI-2 needs 540", b.len()),
        ));
    }
    let f = Fields { b, endian };
    let (magic, pair) = if version == 1 {
        let m = &b[344..348];
        match m {
            b"n+1\0" => (m, false),
            b"ni1\0" => (m, true),
            _ if analyze => return analyze_header(path, b, endian),
            _ => {
                return Err(Error::invalid(
                    path,
                    "magic",
                    format!("{:?} is not n+1 or ni1", String::from_utf8_lossy(m)),
                ));
            }
        }
    } else {
        let m = &b[4..12];
        match m {
            b"n+2\0\r\n\x1a\n" => (m, false),
            b"ni2\0\r\n\x1a\n" => (m, true),
            _ => {
                return Err(Error::invalid(
                    path,
                    "magic",
                    format!("{:?} is not n+2 or ni2", String::from_utf8_lossy(m)),
                ));
            }
        }
    };
    let _ = magic;
    // Field offsets of the two layouts.
    let (datatype, dims_at, pixdim_at, vox_at, slope_at, qform_at, quat_at, srow_at) =
        if version == 1 {
            (70, 40, 76, 108, 112, 252, 256, 280)
        } else {
            (12, 16, 104, 168, 176, 344, 352, 400)
        };
    let int = |i: usize| {
        if version == 1 {
            i64::from(f.i16(dims_at + 2 * i))
        } else {
            f.i64(dims_at + 8 * i)
        }
    };
    let real = |at: usize, i: usize| {
        if version == 1 {
            f.f32(at + 4 * i)
        } else {
            f.f64(at + 8 * i)
        }
    };

    let scalar = scalar(path, f.i16(datatype))?;
    let (dims, frames) = extents(path, &int)?;

    let vox = if version == 1 {
        f.f32(vox_at)
    } else {
        f.i64(vox_at) as f64
    };
    let min_offset = if pair {
        0.0
    } else if version == 1 {
        352.0
    } else {
        544.0
    };
    if !vox.is_finite() || vox < min_offset || vox.fract() != 0.0 || vox > 1e15 {
        return Err(Error::invalid(
            path,
            "vox_offset",
            format!("{vox} is not a whole number of bytes >= {min_offset}"),
        ));
    }
    let (slope, inter) = (real(slope_at, 0), real(slope_at, 1));
    // As nibabel: a slope of 0 or not finite means no scaling; a usable slope with an
    // intercept that is not finite is an error.
    if slope.is_finite() && slope != 0.0 && !inter.is_finite() {
        return Err(Error::invalid(
            path,
            "scl_inter",
            format!("{inter} with scl_slope {slope}: a scaling needs a finite intercept"),
        ));
    }
    let scaling = if slope.is_finite()
        && slope != 0.0
        && inter.is_finite()
        && !(slope == 1.0 && inter == 0.0)
    {
        Some((slope, inter))
    } else {
        None
    };

    let pixdim: Vec<f64> = (0..4).map(|i| real(pixdim_at, i)).collect();
    let check_pixdim = || -> Result<(), Error> {
        match (1..4).find(|&i| !(pixdim[i].is_finite() && pixdim[i] > 0.0)) {
            Some(i) => Err(Error::invalid(
                path,
                format!("pixdim[{i}]"),
                format!("{} is not a positive voxel size", pixdim[i]),
            )),
            None => Ok(()),
        }
    };
    let (qcode, scode) = if version == 1 {
        (i32::from(f.i16(qform_at)), i32::from(f.i16(qform_at + 2)))
    } else {
        (f.i32(qform_at), f.i32(qform_at + 4))
    };
    let space = crate::Space::from_nifti_code(if scode > 0 {
        scode
    } else if qcode > 0 {
        qcode
    } else {
        0
    });
    let ras = if scode > 0 {
        let row = |r: usize| -> [f64; 4] {
            std::array::from_fn(|c| real(srow_at + r * if version == 1 { 16 } else { 32 }, c))
        };
        let (x, y, z) = (row(0), row(1), row(2));
        let m = DMat3::from_cols(
            DVec3::new(x[0], y[0], z[0]),
            DVec3::new(x[1], y[1], z[1]),
            DVec3::new(x[2], y[2], z[2]),
        );
        (
            DAffine3::from_mat3_translation(m, DVec3::new(x[3], y[3], z[3])),
            "sform",
        )
    } else if qcode > 0 {
        check_pixdim()?;
        let q = |i: usize| real(quat_at, i);
        let r = quaternion(q(0), q(1), q(2));
        let qfac = if pixdim[0] < 0.0 { -1.0 } else { 1.0 };
        let zooms = DVec3::new(pixdim[1], pixdim[2], pixdim[3] * qfac);
        (
            DAffine3::from_mat3_translation(
                r * DMat3::from_diagonal(zooms),
                DVec3::new(q(3), q(4), q(5)),
            ),
            "qform",
        )
    } else {
        // nibabel's shape_zoom_affine: x flipped, the grid's centre at the origin.
        check_pixdim()?;
        let zooms = DVec3::new(-pixdim[1], pixdim[2], pixdim[3]);
        let centre = DVec3::new(
            dims[0] as f64 - 1.0,
            dims[1] as f64 - 1.0,
            dims[2] as f64 - 1.0,
        ) * 0.5;
        (
            DAffine3::from_mat3_translation(DMat3::from_diagonal(zooms), -centre * zooms),
            "pixdim (no sform or qform)",
        )
    };
    let (ras, source) = ras;
    // The spatial unit (xyzt_units' low 3 bits): 0 unknown (taken as mm, as nibabel does),
    // 1 metre, 2 mm, 3 micron; the affine is in it, sform or qform or pixdim alike.
    let units = if version == 1 {
        i32::from(b[123])
    } else {
        f.i32(500)
    };
    let (mm, units_note) = match units & 7 {
        1 => (
            1000.0,
            Some("xyzt_units: metres, converted to mm".to_string()),
        ),
        3 => (
            0.001,
            Some("xyzt_units: microns, converted to mm".to_string()),
        ),
        0 | 2 => (1.0, None),
        other => (
            1.0,
            Some(format!(
                "xyzt_units {units}: spatial code {other} is no unit; mm assumed"
            )),
        ),
    };
    let ras = DAffine3::from_mat3_translation(ras.matrix3 * mm, ras.translation * mm);
    let lps = crate::ras_lps(ras);
    if let Some(problem) = firsthit_core::affine_problem(&ras) {
        let field = match source {
            "sform" => "srow_x/y/z",
            "qform" => "quatern/qoffset/pixdim",
            _ => "pixdim",
        };
        return Err(Error::invalid(
            path,
            field,
            format!(
                "give an affine that {problem}: {} (RAS)",
                firsthit_core::affine_rows(&ras)
            ),
        ));
    }
    Ok(NiftiHeader {
        version,
        endian,
        scalar,
        dims,
        frames,
        vox_offset: vox as u64,
        scaling,
        voxel_to_world: lps,
        affine_source: source.into(),
        space,
        pair,
        units_note,
        notes: Vec::new(),
    })
}

/// A header's file name without its `.hdr` or `.hdr.gz` (in any case), once, in its own case.
fn pair_stem(path: &Path) -> String {
    let name = path
        .file_name()
        .unwrap_or_default()
        .to_string_lossy()
        .into_owned();
    let lower = name.to_lowercase();
    let cut = [".hdr.gz", ".hdr"]
        .iter()
        .find(|e| lower.ends_with(*e))
        .map_or(0, |e| e.len());
    // Lower-casing keeps an ASCII suffix's length, so the cut falls where it begins.
    name.get(..name.len() - cut).unwrap_or(&name).to_string()
}

/// Loads frame `frame` of a NIfTI file (`.nii`, `.nii.gz`, `.hdr`/`.img`, gzipped or not).
pub fn load_nifti(path: &Path, frame: usize) -> Result<Loaded, Error> {
    let name = path
        .file_name()
        .unwrap_or_default()
        .to_string_lossy()
        .to_lowercase();
    let is_hdr = name.ends_with(".hdr") || name.ends_with(".hdr.gz");
    // Of a plain file, its header, and for a single file its frames: what the header needs
    // (a header that cannot be read needs only itself, to say why).
    let need = |head: &[u8]| -> Option<u64> {
        let Ok(h) = parse_header(path, head, is_hdr) else {
            return Some(head.len() as u64);
        };
        if h.pair {
            return Some(if h.version == 2 { 540 } else { 348 });
        }
        h.data_end().or(Some(head.len() as u64))
    };
    let raw = crate::read_needed(path, 540, &need)?;
    load_nifti_bytes(path, raw, frame)
}

/// Loads frame `frame` of a NIfTI file whose bytes (gzipped or not) are given; `path` names
/// it in errors and, for a header and image pair, tells where the image file is. The fuzz
/// target's entry point.
pub fn load_nifti_bytes(path: &Path, raw: Vec<u8>, frame: usize) -> Result<Loaded, Error> {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().to_lowercase())
        .unwrap_or_default();
    // A file named .gz that is not gzip is read as it is (some are misnamed), aloud, and an
    // error says what it is not (found by a review: only the header's length was said).
    let hint = if name.ends_with(".gz") && !crate::gz::gzipped(&raw) {
        " (and the file is not gzip, though its name ends in .gz)"
    } else {
        ""
    };
    let mut loaded = load_nifti_named(path, &name, raw, frame).map_err(|e| e.with_hint(hint))?;
    if !hint.is_empty() {
        loaded
            .info
            .warnings
            .push("named .gz but not gzip: read as it is".into());
    }
    Ok(loaded)
}

/// [`load_nifti_bytes`], the file's name given in lower case.
fn load_nifti_named(path: &Path, name: &str, raw: Vec<u8>, frame: usize) -> Result<Loaded, Error> {
    let is_hdr = name.ends_with(".hdr") || name.ends_with(".hdr.gz");
    // The frame's start and bytes, and the bytes from the file's start to the last frame's
    // end: a file must hold every frame it says it has (found by a review: one holding
    // fewer was read for the frames it held; nibabel refuses it).
    let sizes = |h: &NiftiHeader| -> Result<(u64, u64, u64), Error> {
        let frame_bytes = data_bytes(h.dims, h.scalar.size())
            .ok_or_else(|| Error::invalid(path, "dim", format!("{:?} overflows", h.dims)))?;
        let all = h
            .data_end()
            .ok_or_else(|| Error::invalid(path, "dim", "overflows"))?;
        // The frame is one of them: no overflow.
        Ok((h.vox_offset + frame as u64 * frame_bytes, frame_bytes, all))
    };
    let in_file = |h: &NiftiHeader| {
        if frame < h.frames {
            Ok(())
        } else {
            Err(Error::invalid(
                path,
                "--frame",
                format!("{frame}: the file has {} frames", h.frames),
            ))
        }
    };
    let file = maybe_gunzip(path, raw, 540, "dim", |head| {
        let h = parse_header(path, head, is_hdr)?;
        // Before the frame's offset is worked out: a huge --frame would overflow it.
        in_file(&h)?;
        if h.pair {
            Ok(if h.version == 2 { 540 } else { 348 })
        } else {
            Ok(sizes(&h)?.2)
        }
    })?;
    let gz = matches!(file, FileBytes::Gzip { .. });
    let h = parse_header(path, file.head(), is_hdr)?;
    in_file(&h)?;
    if h.pair != is_hdr {
        let what = if h.pair {
            "ni1/ni2 (header and .img pair)"
        } else {
            "n+1/n+2 (single file)"
        };
        return Err(Error::invalid(
            path,
            "magic",
            format!("says {what}, but the file is named {name:?}"),
        ));
    }
    let (start, n, all) = sizes(&h)?;
    // A gzipped header of a pair is read to its end too, so that its CRC is checked (540
    // bytes of a NIfTI-2 header end exactly where the peek stopped).
    if let (true, FileBytes::Gzip { stream, .. }) = (h.pair, &file) {
        crate::gz::drain(&mut crate::gz::Members::new(stream))
            .map_err(|e| crate::gz::damaged(path, e))?;
    }
    let stem = pair_stem(path);
    let (data_path, data): (PathBuf, FileBytes) = if h.pair {
        let dir = path.parent().unwrap_or(Path::new("."));
        // The image's name is the header's, in its case (found by a review: `Brain.hdr`
        // looked for `brain.img`); an upper-case header's image is looked for in upper case
        // first, as nibabel looks for it.
        let upper = path
            .extension()
            .is_some_and(|e| e.to_string_lossy().chars().all(|c| c.is_ascii_uppercase()));
        let (first, second) = if upper {
            ("IMG", "img")
        } else {
            ("img", "IMG")
        };
        let candidates = [
            format!("{stem}.{first}"),
            format!("{stem}.{first}.gz"),
            format!("{stem}.{first}.GZ"),
            format!("{stem}.{second}"),
            format!("{stem}.{second}.gz"),
        ];
        let img = candidates
            .iter()
            .map(|c| dir.join(c))
            .find(|p| p.exists())
            .ok_or_else(|| {
                Error::invalid(
                    path,
                    "data file",
                    format!("neither {} nor {} exists", candidates[0], candidates[1]),
                )
            })?;
        (
            img.clone(),
            read_maybe_gz(&img, (540, all), "dim", |_| Ok(all))?,
        )
    } else {
        (path.to_path_buf(), file)
    };
    let short = |holds: u64| {
        Error::invalid(
            &data_path,
            "data",
            format!(
                "holds {holds} bytes; vox_offset {} + {} of {:?} {} {} {all}",
                h.vox_offset,
                match h.frames {
                    1 => "1 frame".to_string(),
                    f => format!("{f} frames"),
                },
                h.dims,
                h.scalar.name(),
                if h.frames == 1 { "needs" } else { "need" },
            ),
        )
    };
    if let FileBytes::Plain(bytes) = &data {
        if (bytes.len() as u64) < all {
            return Err(short(bytes.len() as u64));
        }
    }
    let (decoded, holds) = data.decode(
        path,
        &data_path,
        (start, n),
        (h.scalar, h.endian, h.dims, h.voxel_to_world),
        &short,
    )?;
    if holds < all {
        return Err(short(holds));
    }
    // The file's bytes are not needed past here (nor held while a scaled copy is made).
    drop(data);
    let mut warnings: Vec<String> = Vec::new();
    let volume = match h.scaling {
        None => {
            warnings.extend(samples::conversion_note(h.scalar));
            decoded
        }
        Some((slope, inter)) => {
            // An Analyze header's scaling is said in its notes, with where it came from.
            if h.version > 0 {
                warnings.push(format!("scl_slope {slope} and scl_inter {inter} applied"));
            }
            samples::rescale(path, &decoded, slope, inter)?
        }
    };
    if h.frames > 1 {
        warnings.push(format!("frame {frame} of {}", h.frames));
    }
    warnings.extend(h.units_note.clone());
    if h.version == 0 {
        // SPM may keep the affine in NAME.mat, a MATLAB file, which nibabel reads too.
        let dir = path.parent().unwrap_or(Path::new("."));
        let mat = ["mat", "mat.gz", "MAT"]
            .iter()
            .map(|e| dir.join(format!("{stem}.{e}")))
            .find(|m| m.exists());
        warnings.push(match mat {
            None => "Analyze 7.5 holds no orientation: placed as SPM and nibabel place it (i \
                     to the patient's left, j anterior, k superior), so left and right may be \
                     swapped"
                .into(),
            Some(mat) => format!(
                "Analyze 7.5 holds no orientation, and SPM's affine for it, {} beside it (a \
                 MATLAB file), is not read: placed by the header alone (i to the patient's \
                 left, j anterior, k superior), so likely not where SPM and nibabel place it",
                mat.display()
            ),
        });
    }
    warnings.extend(h.notes.iter().cloned());
    if h.affine_source.starts_with("pixdim") {
        // Found by a review: such a file was oriented without a word (DICOM says so).
        warnings.push(
            "neither sform nor qform is set (both codes 0): the orientation is unknown; \
             placed by pixdim as nibabel does (i to the patient's left, j anterior, k \
             superior), so left and right may be swapped"
                .into(),
        );
    }
    let format = format!(
        "{}{}{}",
        match h.version {
            0 => "Analyze 7.5".to_string(),
            v => format!("NIfTI-{v}"),
        },
        if h.pair {
            " (header and image pair)"
        } else {
            ""
        },
        if gz { ", gzip" } else { "" }
    );
    Ok(Loaded {
        volume,
        info: Info {
            format,
            file_type: h.scalar,
            affine_source: h.affine_source.clone(),
            voxel_to_world: h.voxel_to_world,
            warnings,
            space: h.space,
            frames: h.frames,
            window: None,
        },
    })
}
