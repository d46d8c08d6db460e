//! Raw blocks of voxels: the layout comes from the user, not the file.

use crate::{Error, Info, Loaded, ScalarType, samples};
use firsthit_core::{
    AnyVolume, Volume,
    glam::{DAffine3, DVec3},
};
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

/// Fills `buf` from `file` at byte `offset`, in blocks read in parallel (positional reads
/// on Unix; elsewhere one seek and read).
fn read_at(path: &Path, file: &std::fs::File, buf: &mut [u8], offset: u64) -> Result<(), Error> {
    const BLOCK: usize = 8 << 20;
    #[cfg(unix)]
    {
        use rayon::prelude::*;
        use std::os::unix::fs::FileExt;
        buf.par_chunks_mut(BLOCK)
            .enumerate()
            .try_for_each(|(i, block)| file.read_exact_at(block, offset + (i * BLOCK) as u64))
            .map_err(|e| Error::io(path, e))
    }
    #[cfg(not(unix))]
    {
        use std::io::{Read, Seek, SeekFrom};
        let mut f = file;
        f.seek(SeekFrom::Start(offset))
            .and_then(|_| f.read_exact(buf))
            .map_err(|e| Error::io(path, e))
    }
}

/// A volume of a type kept as stored, read from the file straight into its samples (no copy
/// of the file), byte-swapped in place when the file's order is not the machine's.
fn direct<T>(
    path: &Path,
    file: &std::fs::File,
    spec: &RawSpec,
    affine: DAffine3,
) -> Result<AnyVolume, Error>
where
    T: firsthit_core::Sample + bytemuck::Pod + Swap + Send,
    AnyVolume: From<Volume<T>>,
{
    use rayon::prelude::*;
    let n: usize = spec.dims.iter().product();
    let mut data = samples::room(path, n)?;
    data.resize(n, T::zeroed());
    read_at(path, file, bytemuck::cast_slice_mut(&mut data), spec.offset)?;
    let native = if cfg!(target_endian = "little") {
        Endian::Little
    } else {
        Endian::Big
    };
    if spec.endian != native {
        data.par_iter_mut().for_each(|v| *v = v.swapped());
    }
    Volume::new(spec.dims, data, affine)
        .map(AnyVolume::from)
        .map_err(|e| Error::invalid(path, "geometry", e.to_string()))
}

/// Reversing a sample's byte order.
trait Swap: Copy {
    fn swapped(self) -> Self;
}
impl Swap for u8 {
    fn swapped(self) -> Self {
        self
    }
}
impl Swap for i16 {
    fn swapped(self) -> Self {
        self.swap_bytes()
    }
}
impl Swap for u16 {
    fn swapped(self) -> Self {
        self.swap_bytes()
    }
}
impl Swap for f32 {
    fn swapped(self) -> Self {
        f32::from_bits(self.to_bits().swap_bytes())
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
        .ok_or_else(|| {
            Error::invalid(
                path,
                "--raw-dims",
                format!("{:?} x {} bytes overflows", spec.dims, spec.scalar.size()),
            )
        })?
        .checked_add(spec.offset)
        .ok_or_else(|| {
            Error::invalid(
                path,
                "--raw-offset",
                format!("{} plus the data's size overflows", spec.offset),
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
    let affine = DAffine3 {
        translation: DVec3::from(spec.origin),
        ..DAffine3::from_scale(DVec3::from(spec.spacing))
    };
    let file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let volume = match spec.scalar {
        // Types a volume keeps as they are: read straight into its memory.
        ScalarType::U8 => direct::<u8>(path, &file, spec, affine)?,
        ScalarType::I16 => direct::<i16>(path, &file, spec, affine)?,
        ScalarType::U16 => direct::<u16>(path, &file, spec, affine)?,
        ScalarType::F32 => direct::<f32>(path, &file, spec, affine)?,
        // The others are converted: read the bytes, then decode.
        _ => {
            let len = usize::try_from(need - spec.offset)
                .map_err(|_| Error::invalid(path, "--raw-dims", need.to_string()))?;
            let mut bytes = samples::room(path, len)?;
            bytes.resize(len, 0u8);
            read_at(path, &file, &mut bytes, spec.offset)?;
            samples::decode(path, &bytes, spec.scalar, spec.endian, spec.dims, affine)?
        }
    };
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
        space: crate::Space::Scanner,
        frames: 1,
        window: None,
    };
    Ok(Loaded { volume, info })
}
