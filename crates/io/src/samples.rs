//! Scalar types as files store them, and their conversion to a volume's stored type.

use crate::{Endian, Error};
use firsthit_core::{AnyVolume, Volume, glam::DAffine3};
use std::path::Path;

/// A scalar sample type as a file stores it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ScalarType {
    /// Signed 8-bit.
    I8,
    /// Unsigned 8-bit.
    U8,
    /// Signed 16-bit.
    I16,
    /// Unsigned 16-bit.
    U16,
    /// Signed 32-bit.
    I32,
    /// Unsigned 32-bit.
    U32,
    /// 32-bit float.
    F32,
    /// 64-bit float.
    F64,
}

impl ScalarType {
    /// Bytes per sample.
    pub fn size(self) -> usize {
        match self {
            ScalarType::I8 | ScalarType::U8 => 1,
            ScalarType::I16 | ScalarType::U16 => 2,
            ScalarType::I32 | ScalarType::U32 | ScalarType::F32 => 4,
            ScalarType::F64 => 8,
        }
    }

    /// The short name (`u8`, `i16`, ...).
    pub fn name(self) -> &'static str {
        match self {
            ScalarType::I8 => "i8",
            ScalarType::U8 => "u8",
            ScalarType::I16 => "i16",
            ScalarType::U16 => "u16",
            ScalarType::I32 => "i32",
            ScalarType::U32 => "u32",
            ScalarType::F32 => "f32",
            ScalarType::F64 => "f64",
        }
    }

    /// Parses a short name as `--raw-type` takes it.
    pub fn from_name(s: &str) -> Option<Self> {
        Some(match s {
            "i8" | "int8" => ScalarType::I8,
            "u8" | "uint8" => ScalarType::U8,
            "i16" | "int16" => ScalarType::I16,
            "u16" | "uint16" => ScalarType::U16,
            "i32" | "int32" => ScalarType::I32,
            "u32" | "uint32" => ScalarType::U32,
            "f32" | "float32" | "float" => ScalarType::F32,
            "f64" | "float64" | "double" => ScalarType::F64,
            _ => return None,
        })
    }
}

/// How a decoded volume differs from the file's type, for the warnings list.
pub(crate) fn conversion_note(ty: ScalarType) -> Option<String> {
    match ty {
        ScalarType::I8 => Some("i8 samples widened to i16".into()),
        ScalarType::I32 | ScalarType::U32 => Some(format!(
            "{} samples stored as f32 (exact up to 2^24)",
            ty.name()
        )),
        ScalarType::F64 => Some("f64 samples stored as f32".into()),
        _ => None,
    }
}

fn volume<T: firsthit_core::Sample>(
    path: &Path,
    dims: [usize; 3],
    data: Vec<T>,
    affine: DAffine3,
) -> Result<AnyVolume, Error>
where
    AnyVolume: From<Volume<T>>,
{
    Volume::new(dims, data, affine)
        .map(AnyVolume::from)
        .map_err(|e| Error::invalid(path, "geometry", e.to_string()))
}

/// Whether a finite value becomes an infinity as f32: what a rescale beyond f32's range
/// would store.
pub(crate) fn overflows_f32(x: f64) -> bool {
    x.is_finite() && !(x as f32).is_finite()
}

/// Samples decoded so far, in the type the volume keeps for the file's type.
enum Decoded {
    U8(Vec<u8>),
    I16(Vec<i16>),
    U16(Vec<u16>),
    F32(Vec<f32>),
}

/// An empty `Vec` with room for `n` values, or an error naming the file when the memory cannot
/// be had: a volume's size comes from its header (or the command line), and an allocation
/// that fails must say so rather than abort.
pub(crate) fn room<T>(path: &Path, n: usize) -> Result<Vec<T>, Error> {
    let mut v = Vec::new();
    more_room(path, &mut v, n)?;
    Ok(v)
}

/// Room for `more` values beyond the length of `v`, as [`room`].
fn more_room<T>(path: &Path, v: &mut Vec<T>, more: usize) -> Result<(), Error> {
    v.try_reserve_exact(more).map_err(|_| {
        Error::invalid(
            path,
            "data",
            format!(
                "of {} bytes does not fit in this machine's memory",
                (v.len() as u128 + more as u128) * size_of::<T>() as u128
            ),
        )
    })
}

impl Decoded {
    /// Room for `n` samples of the type kept for `ty`.
    fn with_capacity(path: &Path, ty: ScalarType, n: usize) -> Result<Self, Error> {
        Ok(match ty {
            ScalarType::U8 => Decoded::U8(room(path, n)?),
            ScalarType::I8 | ScalarType::I16 => Decoded::I16(room(path, n)?),
            ScalarType::U16 => Decoded::U16(room(path, n)?),
            _ => Decoded::F32(room(path, n)?),
        })
    }

    /// Appends the samples of `bytes` (whole samples of `ty` in `endian` order).
    fn append(&mut self, bytes: &[u8], ty: ScalarType, endian: Endian) {
        macro_rules! words {
            ($t:ty, $n:literal) => {
                bytes.chunks_exact($n).map(|c| {
                    let mut a = [0u8; $n];
                    a.copy_from_slice(c);
                    match endian {
                        Endian::Little => <$t>::from_le_bytes(a),
                        Endian::Big => <$t>::from_be_bytes(a),
                    }
                })
            };
        }
        match (self, ty) {
            (Decoded::U8(v), ScalarType::U8) => v.extend_from_slice(bytes),
            (Decoded::I16(v), ScalarType::I8) => {
                v.extend(bytes.iter().map(|&b| i16::from(b as i8)))
            }
            (Decoded::I16(v), ScalarType::I16) => v.extend(words!(i16, 2)),
            (Decoded::U16(v), ScalarType::U16) => v.extend(words!(u16, 2)),
            (Decoded::F32(v), ScalarType::I32) => v.extend(words!(i32, 4).map(|x| x as f32)),
            (Decoded::F32(v), ScalarType::U32) => v.extend(words!(u32, 4).map(|x| x as f32)),
            (Decoded::F32(v), ScalarType::F32) => v.extend(words!(f32, 4)),
            (Decoded::F32(v), ScalarType::F64) => v.extend(words!(f64, 8).map(|x| x as f32)),
            _ => unreachable!("Decoded::with_capacity picks the kept type of every file type"),
        }
    }

    /// Makes room for `more` samples, doubling the room (but to no more than `total`) when
    /// it runs out: amortised like `Vec`'s own growth, without passing the volume's size.
    fn grow_for(&mut self, path: &Path, more: usize, total: usize) -> Result<(), Error> {
        fn grow<T>(path: &Path, v: &mut Vec<T>, more: usize, total: usize) -> Result<(), Error> {
            if v.len() + more > v.capacity() {
                let want = (v.capacity() * 2).max(v.len() + more).min(total);
                more_room(path, v, want - v.len())?;
            }
            Ok(())
        }
        match self {
            Decoded::U8(v) => grow(path, v, more, total),
            Decoded::I16(v) => grow(path, v, more, total),
            Decoded::U16(v) => grow(path, v, more, total),
            Decoded::F32(v) => grow(path, v, more, total),
        }
    }

    fn into_volume(
        self,
        path: &Path,
        dims: [usize; 3],
        affine: DAffine3,
    ) -> Result<AnyVolume, Error> {
        match self {
            Decoded::U8(v) => volume(path, dims, v, affine),
            Decoded::I16(v) => volume(path, dims, v, affine),
            Decoded::U16(v) => volume(path, dims, v, affine),
            Decoded::F32(v) => volume(path, dims, v, affine),
        }
    }
}

/// Decodes `bytes` (exactly `dims` samples of `ty` in `endian` order, x fastest) into a
/// volume. The caller has checked the length.
pub(crate) fn decode(
    path: &Path,
    bytes: &[u8],
    ty: ScalarType,
    endian: Endian,
    dims: [usize; 3],
    affine: DAffine3,
) -> Result<AnyVolume, Error> {
    debug_assert_eq!(bytes.len(), dims.iter().product::<usize>() * ty.size());
    let mut out = Decoded::with_capacity(path, ty, bytes.len() / ty.size())?;
    out.append(bytes, ty, endian);
    out.into_volume(path, dims, affine)
}

/// As [`decode`], the samples read from `r` a block at a time, so that an inflating stream is
/// never held whole beside the volume. Room for at most `guess` samples is made at first, then
/// doubled (up to the volume's size) as they arrive: a damaged stream that claims a large
/// volume and ends early never has the claim allocated. `Ok(Err(got))`: `r` ended after `got`
/// bytes; an error reading it (a damaged stream) is `Err`, named by `damaged`.
#[allow(clippy::too_many_arguments)]
pub(crate) fn decode_stream(
    path: &Path,
    r: &mut dyn std::io::Read,
    ty: ScalarType,
    endian: Endian,
    dims: [usize; 3],
    affine: DAffine3,
    guess: usize,
    damaged: &dyn Fn(std::io::Error) -> Error,
) -> Result<Result<AnyVolume, u64>, Error> {
    const BLOCK: usize = 1 << 16;
    let n: usize = dims.iter().product();
    let size = ty.size();
    let mut out = Decoded::with_capacity(path, ty, guess.clamp(BLOCK.min(n), n))?;
    let mut block = vec![0u8; BLOCK.min(n) * size];
    let (mut left, mut got) = (n, 0u64);
    while left > 0 {
        let chunk = &mut block[..left.min(BLOCK) * size];
        let mut filled = 0;
        while filled < chunk.len() {
            match r.read(&mut chunk[filled..]) {
                Ok(0) => return Ok(Err(got + filled as u64)),
                Ok(k) => filled += k,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => return Err(damaged(e)),
            }
        }
        out.grow_for(path, chunk.len() / size, n)?;
        out.append(chunk, ty, endian);
        got += chunk.len() as u64;
        left -= chunk.len() / size;
    }
    Ok(Ok(out.into_volume(path, dims, affine)?))
}

/// Builds a volume from text values already parsed as f64, checking each fits `ty`.
pub(crate) fn from_values(
    path: &Path,
    values: &[f64],
    ty: ScalarType,
    dims: [usize; 3],
    affine: DAffine3,
) -> Result<AnyVolume, Error> {
    let fits = |lo: f64, hi: f64| {
        values
            .iter()
            .position(|&v| !(v >= lo && v <= hi && v.fract() == 0.0))
    };
    let bad = match ty {
        ScalarType::I8 => fits(-128.0, 127.0),
        ScalarType::U8 => fits(0.0, 255.0),
        ScalarType::I16 => fits(-32768.0, 32767.0),
        ScalarType::U16 => fits(0.0, 65535.0),
        ScalarType::I32 => fits(-2147483648.0, 2147483647.0),
        ScalarType::U32 => fits(0.0, 4294967295.0),
        ScalarType::F32 | ScalarType::F64 => None,
    };
    if let Some(i) = bad {
        return Err(Error::invalid(
            path,
            "data",
            format!(
                "value {} at sample {i} does not fit {}",
                values[i],
                ty.name()
            ),
        ));
    }
    match ty {
        ScalarType::U8 => volume(
            path,
            dims,
            values.iter().map(|&v| v as u8).collect::<Vec<_>>(),
            affine,
        ),
        ScalarType::I8 | ScalarType::I16 => volume(
            path,
            dims,
            values.iter().map(|&v| v as i16).collect::<Vec<_>>(),
            affine,
        ),
        ScalarType::U16 => volume(
            path,
            dims,
            values.iter().map(|&v| v as u16).collect::<Vec<_>>(),
            affine,
        ),
        _ => volume(
            path,
            dims,
            values.iter().map(|&v| v as f32).collect::<Vec<_>>(),
            affine,
        ),
    }
}

/// Applies `v * slope + inter` to every sample: kept as `i16` when every result is a whole
/// number in its range (CT stored with an intercept), else stored as `f32`. Two passes over
/// the samples (one to decide, one to store), so no f64 copy of the volume is held.
pub(crate) fn rescale(
    path: &Path,
    v: &AnyVolume,
    slope: f64,
    inter: f64,
) -> Result<AnyVolume, Error> {
    fn scaled<T: firsthit_core::Sample>(
        vol: &Volume<T>,
        slope: f64,
        inter: f64,
    ) -> impl Iterator<Item = f64> + '_ {
        vol.samples()
            .iter()
            .map(move |s| f64::from(s.to_f32()) * slope + inter)
    }
    // A scaling that takes a finite sample beyond f32 would store infinities.
    let beyond = firsthit_core::with_volume!(v, vol => scaled(vol, slope, inter).find(|&x| overflows_f32(x)));
    if let Some(x) = beyond {
        return Err(Error::invalid(
            path,
            "scl_slope",
            format!(
                "{slope:?} with scl_inter {inter:?} takes a sample to {x:e}, beyond the range of f32"
            ),
        ));
    }
    let integral = firsthit_core::with_volume!(v, vol => scaled(vol, slope, inter).all(|x| x.fract() == 0.0 && (-32768.0..=32767.0).contains(&x)));
    let (dims, affine) = (v.dims(), v.voxel_to_world());
    if integral {
        let data: Vec<i16> = firsthit_core::with_volume!(v, vol => scaled(vol, slope, inter).map(|x| x as i16).collect());
        volume(path, dims, data, affine)
    } else {
        let data: Vec<f32> = firsthit_core::with_volume!(v, vol => scaled(vol, slope, inter).map(|x| x as f32).collect());
        volume(path, dims, data, affine)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use firsthit_core::with_volume;

    /// Hands out at most 7 bytes per read: blocks arrive in pieces, as from an inflater.
    struct Trickle<'a>(&'a [u8]);
    impl std::io::Read for Trickle<'_> {
        fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
            let k = buf.len().min(7).min(self.0.len());
            buf[..k].copy_from_slice(&self.0[..k]);
            self.0 = &self.0[k..];
            Ok(k)
        }
    }

    fn bits(v: &AnyVolume) -> Vec<u32> {
        with_volume!(v, vol => vol.samples().iter().map(|s| firsthit_core::Sample::to_f32(*s).to_bits()).collect())
    }

    /// Memory that cannot be had is an error naming the file and the bytes, not an abort
    /// (raw voxels of 3000 x 3000 x 2000 under a 4 GB limit once aborted the process).
    #[test]
    fn room_that_cannot_be_had_is_an_error_naming_the_file() {
        let path = Path::new("huge.raw");
        let e = room::<u16>(path, usize::MAX / 4).expect_err("no such room");
        let msg = e.to_string();
        assert!(
            msg.starts_with("huge.raw: data of ")
                && msg.contains(&(u128::from(u64::MAX / 4) * 2).to_string())
                && msg.contains("does not fit"),
            "{msg}"
        );
        let mut v = room::<u16>(path, 10).expect("room for 10");
        assert!(v.capacity() >= 10 && v.is_empty());
        v.push(1);
        assert!(more_room(path, &mut v, usize::MAX / 2).is_err());
        assert_eq!(v, [1]);
    }

    #[test]
    fn a_stream_decodes_as_the_bytes_do_and_a_short_one_says_how_short() {
        let path = Path::new("t.nii.gz");
        let dims = [70, 50, 40]; // 140 000 samples: three blocks of 65 536, the last short
        let n: usize = dims.iter().product();
        let damaged = |e: std::io::Error| Error::invalid(path, "data", e.to_string());
        for ty in [
            ScalarType::I8,
            ScalarType::U8,
            ScalarType::I16,
            ScalarType::U16,
            ScalarType::I32,
            ScalarType::U32,
            ScalarType::F32,
            ScalarType::F64,
        ] {
            let mut seed = 0x2545_f491_4f6c_dd1du64;
            let bytes: Vec<u8> = (0..n * ty.size())
                .map(|_| {
                    seed ^= seed << 13;
                    seed ^= seed >> 7;
                    seed ^= seed << 17;
                    (seed >> 24) as u8
                })
                .collect();
            for endian in [Endian::Little, Endian::Big] {
                let want = decode(path, &bytes, ty, endian, dims, DAffine3::IDENTITY).unwrap();
                let got = decode_stream(
                    path,
                    &mut Trickle(&bytes),
                    ty,
                    endian,
                    dims,
                    DAffine3::IDENTITY,
                    1000,
                    &damaged,
                )
                .unwrap()
                .unwrap();
                assert_eq!(got.sample_type(), want.sample_type(), "{ty:?}");
                assert_eq!(bits(&got), bits(&want), "{ty:?} {endian:?}");
            }
            let cut = n * ty.size() - 3;
            let short = decode_stream(
                path,
                &mut Trickle(&bytes[..cut]),
                ty,
                Endian::Little,
                dims,
                DAffine3::IDENTITY,
                1000,
                &damaged,
            )
            .unwrap();
            assert_eq!(short.err(), Some(cut as u64), "{ty:?}");
        }
    }
}
