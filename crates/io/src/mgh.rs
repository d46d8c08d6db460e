//! FreeSurfer's MGH volumes (`.mgh`; gzipped whole, `.mgz` and `.mgh.gz`), read as
//! FreeSurfer's own `mghRead` reads them.
//!
//! The format is a 284-byte big-endian header, the samples (x fastest, then y, z and the
//! frame), and an optional footer of scan parameters and tags, which is not needed here:
//!
//! | bytes | field | |
//! |---|---|---|
//! | 0 | version | 1 in its low byte; FreeSurfer 8 keeps an intent code above it |
//! | 4 | width, height, depth, nframes | four i32 |
//! | 20 | type | 0 u8, 1 i32, 3 f32, 4 i16, 10 u16 (FreeSurfer's MRI_UCHAR ... MRI_USHRT) |
//! | 24 | dof | not needed |
//! | 28 | goodRASFlag | i16: the geometry below is read only when it is above 0 |
//! | 30 | delta | three f32: the voxel's size along each axis, mm |
//! | 42 | Mdc | nine f32: each axis's direction in RAS, x's first (`x_r x_a x_s y_r ...`) |
//! | 78 | Pxyz_c | three f32: the RAS point at voxel (width/2, height/2, depth/2), `c_ras` |
//!
//! The voxel-to-RAS affine is FreeSurfer's (`MRIxfmCRS2XYZ`; nibabel's `get_affine` is the
//! same): `M = Mdc' diag(delta)` and `P0 = c_ras - M (width, height, depth) / 2`, the centre at
//! half the dims, not half of one less. A goodRASFlag of 0 or below means no geometry: like
//! FreeSurfer, the grid is taken as coronal (x to the right, y inferior, z anterior), 1 mm,
//! centred at 0, aloud. RAS is turned into LPS by negating x and y.

use crate::gz::{FileBytes, maybe_gunzip};
use crate::raw::data_bytes;
use crate::{Endian, Error, Info, Loaded, ScalarType};
use firsthit_core::glam::{DAffine3, DMat3, DVec3};
use std::path::Path;

/// Bytes before the samples.
pub(crate) const HEADER: usize = 284;

/// What an MGH header says, validated.
#[derive(Debug, Clone, PartialEq)]
pub struct MghHeader {
    /// Voxels along x, y and z (width, height, depth).
    pub dims: [usize; 3],
    /// Volumes in the file (nframes).
    pub frames: usize,
    /// The samples' type.
    pub scalar: ScalarType,
    /// FreeSurfer 8's intent code (the version's bits above its low byte): 0 for a volume.
    pub intent: u32,
    /// The voxel-to-world affine, LPS mm.
    pub voxel_to_world: DAffine3,
    /// Where the affine came from, for `firsthit info`.
    pub affine_source: String,
    /// What was read oddly, aloud.
    pub warnings: Vec<String>,
}

impl MghHeader {
    /// Where the last frame's samples end (the footer's start); `None` if that overflows.
    fn data_end(&self) -> Option<u64> {
        data_bytes(self.dims, self.scalar.size())
            .and_then(|n| n.checked_mul(self.frames as u64))
            .and_then(|n| n.checked_add(HEADER as u64))
    }
}

fn be_i32(b: &[u8], at: usize) -> i32 {
    i32::from_be_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]])
}

fn be_f32(b: &[u8], at: usize) -> f64 {
    f64::from(f32::from_be_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]]))
}

/// FreeSurfer's names of its types, the ones read here and the ones refused by name.
fn scalar(path: &Path, code: i32) -> Result<ScalarType, Error> {
    let refused = |name: &str, why: &str| {
        Err(Error::unsupported(
            path,
            "type",
            format!("{code} ({name}): {why}"),
        ))
    };
    match code {
        0 => Ok(ScalarType::U8),
        1 => Ok(ScalarType::I32),
        3 => Ok(ScalarType::F32),
        4 => Ok(ScalarType::I16),
        10 => Ok(ScalarType::U16),
        2 => refused(
            "MRI_LONG",
            "as wide as the writing machine's C long, 4 or 8 bytes; not read",
        ),
        5 => refused("MRI_BITMAP", "not a volume of samples firsthit reads"),
        6 => refused("MRI_TENSOR", "a tensor per voxel, not a scalar volume"),
        7 | 8 => refused("complex", "complex samples, not a scalar volume"),
        9 => refused("MRI_RGB", "colour, not a scalar volume"),
        _ => Err(Error::invalid(
            path,
            "type",
            format!(
                "{code} is not an MGH sample type (0 uchar, 1 int, 3 float, 4 short, 10 ushort)"
            ),
        )),
    }
}

/// Parses and validates the header at the start of `b` (at least [`HEADER`] bytes of the
/// file, inflated if it is gzipped).
pub fn parse_mgh_header(path: &Path, b: &[u8]) -> Result<MghHeader, Error> {
    if b.len() < HEADER {
        return Err(Error::invalid(
            path,
            "header",
            format!(
                "the file holds {} bytes; an MGH header is {HEADER}",
                b.len()
            ),
        ));
    }
    let version = be_i32(b, 0);
    if version & 0xff != 1 {
        let hint = if i32::from_le_bytes([b[0], b[1], b[2], b[3]]) & 0xff == 1 {
            " (its bytes read little-endian say 1: MGH is big-endian, this file is not MGH \
             as FreeSurfer writes it)"
        } else {
            ""
        };
        return Err(Error::invalid(
            path,
            "version",
            format!("{version}: an MGH file's is 1{hint}"),
        ));
    }
    let mut warnings = Vec::new();
    let intent = (version as u32 >> 8) & 0xffff;
    if intent != 0 {
        warnings.push(format!(
            "version {version}: FreeSurfer intent {intent} (not a plain volume: a shape or a \
             warp's samples, say); read as a volume"
        ));
    }
    let mut dims = [0usize; 4];
    for (i, name) in ["width", "height", "depth", "nframes"].iter().enumerate() {
        let d = be_i32(b, 4 + 4 * i);
        if d < 1 {
            return Err(Error::invalid(
                path,
                "dims",
                format!("{name} {d}: each of width, height, depth and nframes is at least 1"),
            ));
        }
        dims[i] = d as usize;
    }
    let scalar = scalar(path, be_i32(b, 20))?;
    let good_ras = i16::from_be_bytes([b[28], b[29]]);
    let (delta, mdc, c_ras, affine_source) = if good_ras > 0 {
        let floats =
            |at: usize, n: usize| -> Vec<f64> { (0..n).map(|i| be_f32(b, at + 4 * i)).collect() };
        let (delta, mdc, c) = (floats(30, 3), floats(42, 9), floats(78, 3));
        for (name, values) in [("delta", &delta), ("Mdc", &mdc), ("Pxyz_c", &c)] {
            if let Some(v) = values.iter().find(|v| !v.is_finite()) {
                return Err(Error::invalid(
                    path,
                    name,
                    format!("holds {v} (of {values:?})"),
                ));
            }
        }
        let lengths: Vec<f64> = mdc
            .chunks(3)
            .map(|a| DVec3::from_slice(a).length())
            .collect();
        if lengths.iter().any(|l| (l - 1.0).abs() > 1e-3) {
            warnings.push(format!(
                "Mdc's directions are not unit vectors (lengths {:.4} {:.4} {:.4}): used as \
                 they are, as FreeSurfer and nibabel use them",
                lengths[0], lengths[1], lengths[2]
            ));
        }
        (
            DVec3::from_slice(&delta),
            [
                DVec3::from_slice(&mdc[0..3]),
                DVec3::from_slice(&mdc[3..6]),
                DVec3::from_slice(&mdc[6..9]),
            ],
            DVec3::from_slice(&c),
            format!("Mdc, delta and Pxyz_c (goodRASFlag {good_ras})"),
        )
    } else {
        warnings.push(format!(
            "goodRASFlag {good_ras}: the file has no geometry; placed as FreeSurfer places \
             it, coronal (x to the right, y inferior, z anterior), 1 mm voxels, centred at 0, \
             so left and right may be swapped"
        ));
        (
            DVec3::ONE,
            [DVec3::NEG_X, DVec3::NEG_Z, DVec3::Y],
            DVec3::ZERO,
            format!("FreeSurfer's default, coronal (goodRASFlag {good_ras})"),
        )
    };
    let m = DMat3::from_cols(mdc[0] * delta.x, mdc[1] * delta.y, mdc[2] * delta.z);
    let half = DVec3::new(dims[0] as f64, dims[1] as f64, dims[2] as f64) / 2.0;
    let ras = DAffine3::from_mat3_translation(m, c_ras - m * half);
    if let Some(problem) = firsthit_core::affine_problem(&ras) {
        return Err(Error::invalid(
            path,
            "Mdc and delta",
            format!(
                "the voxel-to-RAS affine {} {problem}",
                firsthit_core::affine_rows(&ras)
            ),
        ));
    }
    Ok(MghHeader {
        dims: [dims[0], dims[1], dims[2]],
        frames: dims[3],
        scalar,
        intent,
        voxel_to_world: crate::ras_lps(ras),
        affine_source,
        warnings,
    })
}

/// Loads frame `frame` of an MGH file (`.mgh`, `.mgz`, `.mgh.gz`).
pub fn load_mgh(path: &Path, frame: usize) -> Result<Loaded, Error> {
    // Of a plain file, the header and the frames it says it has (a header that cannot be
    // read needs only itself, to say why); the footer is not needed.
    let need = |head: &[u8]| -> Option<u64> {
        let Ok(h) = parse_mgh_header(path, head) else {
            return Some(head.len() as u64);
        };
        h.data_end().or(Some(head.len() as u64))
    };
    let raw = crate::read_needed(path, HEADER as u64, &need)?;
    load_mgh_bytes(path, raw, frame)
}

/// Loads frame `frame` of an MGH file whose bytes (gzipped or not, whatever its name says)
/// are given; `path` names it in errors. The fuzz target's entry point.
pub fn load_mgh_bytes(path: &Path, raw: Vec<u8>, frame: usize) -> Result<Loaded, Error> {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().to_lowercase())
        .unwrap_or_default();
    let named_gz = name.ends_with(".mgz") || name.ends_with(".gz");
    let gz = crate::gz::gzipped(&raw);
    // FreeSurfer goes by the name; a file misnamed is read as what it is, aloud, and an error
    // says what it is not.
    let misnamed = match (named_gz, gz) {
        (true, false) => Some("named as gzipped (.mgz, .gz) but not gzip: read as it is"),
        (false, true) => Some("gzipped though named .mgh: inflated"),
        _ => None,
    };
    let hint = match misnamed {
        Some(_) if !gz => " (and the file is not gzip, though its name says so)",
        _ => "",
    };
    let mut loaded = load(path, raw, frame).map_err(|e| e.with_hint(hint))?;
    loaded.info.warnings.extend(misnamed.map(String::from));
    Ok(loaded)
}

/// [`load_mgh_bytes`] but for what its name says.
fn load(path: &Path, raw: Vec<u8>, frame: usize) -> Result<Loaded, Error> {
    let in_file = |h: &MghHeader| {
        if frame < h.frames {
            Ok(())
        } else if h.frames == 1 {
            Err(Error::invalid(
                path,
                "--frame",
                format!("{frame}: the file is 3-D, a single frame"),
            ))
        } else {
            Err(Error::invalid(
                path,
                "--frame",
                format!(
                    "{frame}: the file has {} frames (axis 3, nframes)",
                    h.frames
                ),
            ))
        }
    };
    // A frame's bytes, and the file's from its start to the last frame's end (the frame
    // asked for is before it).
    let span = |h: &MghHeader| -> Result<(u64, u64), Error> {
        let overflows = || {
            Error::invalid(
                path,
                "dims",
                format!("{:?} of {} frames overflow", h.dims, h.frames),
            )
        };
        let n = data_bytes(h.dims, h.scalar.size()).ok_or_else(overflows)?;
        Ok((n, h.data_end().ok_or_else(overflows)?))
    };
    let file = maybe_gunzip(path, raw, HEADER as u64, "dims", |head| {
        let h = parse_mgh_header(path, head)?;
        in_file(&h)?;
        Ok(span(&h)?.1)
    })?;
    let h = parse_mgh_header(path, file.head())?;
    in_file(&h)?;
    let (n, all) = span(&h)?;
    // Found by a review: a file holding fewer frames than it says was read for those it has;
    // FreeSurfer and nibabel refuse it.
    let short = |holds: u64| {
        Error::invalid(
            path,
            "data",
            format!(
                "holds {holds} bytes; nframes {} of {}x{}x{} {} need {all}",
                h.frames,
                h.dims[0],
                h.dims[1],
                h.dims[2],
                h.scalar.name(),
            ),
        )
    };
    if let FileBytes::Plain(bytes) = &file {
        if (bytes.len() as u64) < all {
            return Err(short(bytes.len() as u64));
        }
    }
    // `all` holds without overflow, and the frame is one of them.
    let start = HEADER as u64 + frame as u64 * n;
    let (volume, holds) = file.decode(
        path,
        path,
        (start, n),
        (h.scalar, Endian::Big, h.dims, h.voxel_to_world),
        &short,
    )?;
    if holds < all {
        return Err(short(holds));
    }
    let mut warnings = h.warnings.clone();
    warnings.extend(crate::samples::conversion_note(h.scalar));
    if h.frames > 1 {
        warnings.push(format!(
            "frame {frame} of {} (along axis 3, nframes)",
            h.frames
        ));
    }
    let gz = matches!(file, FileBytes::Gzip { .. });
    Ok(Loaded {
        volume,
        info: Info {
            format: if gz { "MGH (gzip)" } else { "MGH" }.into(),
            file_type: h.scalar,
            affine_source: h.affine_source,
            voxel_to_world: h.voxel_to_world,
            warnings,
            space: crate::Space::Scanner,
            frames: h.frames,
            window: None,
        },
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A header of `dims` (and `frames`) samples of `code`, with `geometry` (delta, Mdc and
    /// Pxyz_c, fifteen floats) if given, the flag 1, else the flag 0.
    pub(crate) fn header(dims: [i32; 4], code: i32, geometry: Option<[f32; 15]>) -> Vec<u8> {
        let mut b = vec![0u8; HEADER];
        b[0..4].copy_from_slice(&1i32.to_be_bytes());
        for (i, d) in dims.iter().enumerate() {
            b[4 + 4 * i..8 + 4 * i].copy_from_slice(&d.to_be_bytes());
        }
        b[20..24].copy_from_slice(&code.to_be_bytes());
        if let Some(g) = geometry {
            b[28..30].copy_from_slice(&1i16.to_be_bytes());
            for (i, v) in g.iter().enumerate() {
                b[30 + 4 * i..34 + 4 * i].copy_from_slice(&v.to_be_bytes());
            }
        }
        b
    }

    /// FreeSurfer's conformed space, 256^3 1 mm LIA (`mri_convert --conform`), centred at
    /// `c`: voxel (128, 128, 128) is at `c`, and voxel (0, 0, 0) 128 mm to the left, above
    /// and behind it: RAS (c_r + 128, c_a - 128, c_s + 128).
    #[test]
    fn the_affine_centres_c_ras_at_half_the_dims() {
        let g = [
            1.0, 1.0, 1.0, -1.0, 0.0, 0.0, 0.0, 0.0, -1.0, 0.0, 1.0, 0.0, 5.0, -7.0, 11.0,
        ];
        let h =
            parse_mgh_header(Path::new("t.mgh"), &header([256, 256, 256, 1], 0, Some(g))).unwrap();
        let a = h.voxel_to_world;
        let ras = |p: DVec3| DVec3::new(-p.x, -p.y, p.z);
        assert_eq!(
            ras(a.transform_point3(DVec3::splat(128.0))),
            DVec3::new(5.0, -7.0, 11.0)
        );
        assert_eq!(
            ras(a.transform_point3(DVec3::ZERO)),
            DVec3::new(133.0, -135.0, 139.0)
        );
        // i runs to the right (R falls), j down (S falls), k forward (A rises).
        assert_eq!(ras(a.matrix3.x_axis), DVec3::new(-1.0, 0.0, 0.0));
        assert_eq!(ras(a.matrix3.y_axis), DVec3::new(0.0, 0.0, -1.0));
        assert_eq!(ras(a.matrix3.z_axis), DVec3::new(0.0, 1.0, 0.0));
        assert!(h.warnings.is_empty(), "{:?}", h.warnings);
        // Without the flag the same grid, centred at 0, is FreeSurfer's default.
        let d = parse_mgh_header(Path::new("t.mgh"), &header([256, 256, 256, 1], 0, None)).unwrap();
        assert_eq!(d.voxel_to_world.matrix3, a.matrix3);
        assert_eq!(
            ras(d.voxel_to_world.transform_point3(DVec3::splat(128.0))),
            DVec3::ZERO
        );
        assert!(
            d.warnings[0].starts_with("goodRASFlag 0: "),
            "{:?}",
            d.warnings
        );
    }

    #[test]
    fn an_intent_above_the_version_is_read_aloud_and_other_versions_refused() {
        let mut b = header([2, 2, 2, 1], 3, None);
        b[0..4].copy_from_slice(&0x0101i32.to_be_bytes());
        let h = parse_mgh_header(Path::new("t.mgz"), &b).unwrap();
        assert_eq!(h.intent, 1);
        assert!(h.warnings.iter().any(|w| w.contains("intent 1")));
        b[0..4].copy_from_slice(&1i32.to_le_bytes());
        let e = parse_mgh_header(Path::new("t.mgz"), &b)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("version 16777216") && e.contains("little-endian"),
            "{e}"
        );
    }
}
