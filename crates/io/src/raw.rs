//! Raw blocks of voxels: the layout comes from the user, not the file.

use crate::{Error, Info, Loaded, ScalarType, samples};
use firsthit_core::glam::{DAffine3, DVec3};
use std::path::Path;

/// Byte order of multi-byte samples.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Endian {
    /// Least significant byte first.
    #[default]
    Little,
    /// Most significant byte first.
    Big,
}

/// The layout of a raw volume file: x fastest, identity directions.
#[derive(Debug, Clone, PartialEq)]
pub struct RawSpec {
    /// Voxels per axis.
    pub dims: [usize; 3],
    /// Sample type.
    pub scalar: ScalarType,
    /// Byte order.
    pub endian: Endian,
    /// Millimetres between voxel centres per axis.
    pub spacing: [f64; 3],
    /// Bytes to skip before the first sample.
    pub offset: u64,
    /// World position (LPS mm) of the centre of voxel (0, 0, 0).
    pub origin: [f64; 3],
}

/// Bytes a volume of `dims` samples of `size` bytes takes, if that fits a `u64`.
pub(crate) fn data_bytes(dims: [usize; 3], size: usize) -> Option<u64> {
    dims.iter()
        .try_fold(size as u64, |n, &d| n.checked_mul(d as u64))
}

/// Checks spacing is positive and finite; names `field` otherwise.
pub(crate) fn check_spacing(path: &Path, field: &str, spacing: [f64; 3]) -> Result<(), Error> {
    if spacing.iter().all(|s| s.is_finite() && *s > 0.0) {
        Ok(())
    } else {
        Err(Error::invalid(
            path,
            field,
            format!("{spacing:?} is not positive and finite"),
        ))
    }
}

/// Loads a raw volume. The file must hold at least `offset` + the volume's bytes; more is
/// allowed (and reported) so a header-plus-data file can be read by skipping the header.
pub fn load_raw(path: &Path, spec: &RawSpec) -> Result<Loaded, Error> {
    if spec.dims.contains(&0) {
        return Err(Error::invalid(
            path,
            "--raw-dims",
            format!("{:?} has a zero extent", spec.dims),
        ));
    }
    check_spacing(path, "--raw-spacing", spec.spacing)?;
    if !spec.origin.iter().all(|v| v.is_finite()) {
        return Err(Error::invalid(
            path,
            "--raw-origin",
            format!("{:?} is not finite", spec.origin),
        ));
    }
    let len = std::fs::metadata(path)
        .map_err(|e| Error::io(path, e))?
        .len();
    let need = data_bytes(spec.dims, spec.scalar.size())
        .and_then(|n| n.checked_add(spec.offset))
        .ok_or_else(|| {
            Error::invalid(
                path,
                "--raw-dims",
                format!("{:?} x {} bytes overflows", spec.dims, spec.scalar.size()),
            )
        })?;
    if need > len {
        return Err(Error::invalid(
            path,
            "--raw-dims",
            format!(
                "{:?} of {} at offset {} need {need} bytes; the file has {len}",
                spec.dims,
                spec.scalar.name(),
                spec.offset
            ),
        ));
    }
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let start = usize::try_from(spec.offset)
        .map_err(|_| Error::invalid(path, "--raw-offset", spec.offset.to_string()))?;
    let end =
        usize::try_from(need).map_err(|_| Error::invalid(path, "--raw-dims", need.to_string()))?;
    let data = bytes
        .get(start..end)
        .ok_or_else(|| Error::invalid(path, "data", "changed while being read"))?;
    let affine = DAffine3 {
        translation: DVec3::from(spec.origin),
        ..DAffine3::from_scale(DVec3::from(spec.spacing))
    };
    let volume = samples::decode(path, data, spec.scalar, spec.endian, spec.dims, affine)?;
    let mut warnings: Vec<String> = samples::conversion_note(spec.scalar).into_iter().collect();
    if need < len {
        warnings.push(format!("{} bytes after the volume ignored", len - need));
    }
    let info = Info {
        format: "raw".into(),
        file_type: spec.scalar,
        affine_source: "--raw-spacing and --raw-origin (identity directions)".into(),
        voxel_to_world: affine,
        warnings,
    };
    Ok(Loaded { volume, info })
}
