//! Reading gzip streams the way `gzip -d` does: member after member, each checked against its
//! CRC and length as it ends, and the bytes after the last member (zero padding, or anything
//! that is not another member) ignored. flate2's `MultiGzDecoder` instead reads any trailing
//! bytes as the header of a further member and fails on the padding some writers add.

use crate::{Endian, Error, ScalarType, samples};
use firsthit_core::{AnyVolume, glam::DAffine3};
use std::io::Read;
use std::path::Path;

/// The gzip magic, which starts every member.
const MAGIC: [u8; 2] = [0x1f, 0x8b];

/// Whether `b` starts like a gzip stream.
pub(crate) fn gzipped(b: &[u8]) -> bool {
    b.starts_with(&MAGIC)
}

/// The inflated bytes of the gzip stream `b`, as a reader. Each member is read by flate2's
/// `bufread` decoder, which consumes exactly its member's bytes, so what follows is at hand.
pub(crate) struct Members<'a> {
    member: flate2::bufread::GzDecoder<&'a [u8]>,
}

impl<'a> Members<'a> {
    pub(crate) fn new(b: &'a [u8]) -> Self {
        Members {
            member: flate2::bufread::GzDecoder::new(b),
        }
    }
}

impl Read for Members<'_> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        loop {
            let k = self.member.read(buf)?;
            if k > 0 || buf.is_empty() {
                return Ok(k);
            }
            // This member has ended (its CRC and length checked by the decoder). Another
            // follows only where the magic does; anything else ends the stream.
            let rest: &[u8] = self.member.get_ref();
            if !gzipped(rest) {
                return Ok(0);
            }
            self.member = flate2::bufread::GzDecoder::new(rest);
        }
    }
}

/// Skips `n` inflated bytes; how many there were, if fewer.
pub(crate) fn skip(r: &mut dyn Read, n: u64) -> std::io::Result<u64> {
    std::io::copy(&mut r.take(n), &mut std::io::sink())
}

/// Reads `r` to its end into nothing: for a gzip stream, so that every member's CRC and
/// length are checked.
pub(crate) fn drain(r: &mut dyn Read) -> std::io::Result<u64> {
    std::io::copy(r, &mut std::io::sink())
}

/// At most this many bytes are taken to inflate from one byte of a gzip stream (deflate's
/// limit is about 1032): a header claiming more than its stream can hold is refused before
/// anything is allocated.
const MAX_GZIP_RATIO: u64 = 1032;

/// Decompresses at most `limit` bytes of a gzip stream (a header's worth).
fn gunzip(path: &Path, b: &[u8], limit: u64) -> Result<Vec<u8>, Error> {
    let mut out = Vec::new();
    Members::new(b)
        .take(limit)
        .read_to_end(&mut out)
        .map_err(|e| damaged(path, e))?;
    Ok(out)
}

/// The error of a gzip stream that cannot be read to its end.
pub(crate) fn damaged(path: &Path, e: std::io::Error) -> Error {
    Error::invalid(path, "data", format!("gzip stream is damaged: {e}"))
}

/// A file's bytes as read, for formats that gzip a whole file, header and all (NIfTI, MGH):
/// plain, or a gzip stream, kept compressed (its samples are inflated straight into the
/// volume), with the first bytes it inflates to (the header).
pub(crate) enum FileBytes {
    Plain(Vec<u8>),
    Gzip { stream: Vec<u8>, head: Vec<u8> },
}

impl FileBytes {
    /// The header's bytes (of a plain file, all of them).
    pub(crate) fn head(&self) -> &[u8] {
        match self {
            FileBytes::Plain(b) => b,
            FileBytes::Gzip { head, .. } => head,
        }
    }

    /// Decodes the `n` bytes from `start` (a frame of `layout`: type, byte order, dims,
    /// affine) of the file at `data_path` (a volume named `path` in errors); `short` is the
    /// error of a file that ends after the given number of bytes. A gzip stream is inflated
    /// a block at a time into the volume, then read to its end into nothing, so that its
    /// CRC and length are checked (a damaged member is refused, not loaded with wrong
    /// voxels). Returns the volume and how many bytes the file holds (inflated).
    pub(crate) fn decode(
        &self,
        path: &Path,
        data_path: &Path,
        (start, n): (u64, u64),
        (ty, endian, dims, affine): (ScalarType, Endian, [usize; 3], DAffine3),
        short: &dyn Fn(u64) -> Error,
    ) -> Result<(AnyVolume, u64), Error> {
        let end = start.saturating_add(n);
        match self {
            FileBytes::Plain(bytes) => {
                if (bytes.len() as u64) < end {
                    return Err(short(bytes.len() as u64));
                }
                let body = &bytes[start as usize..end as usize];
                let v = samples::decode(path, body, ty, endian, dims, affine)?;
                Ok((v, bytes.len() as u64))
            }
            FileBytes::Gzip { stream, .. } => {
                let damaged = |e| damaged(data_path, e);
                let mut inflate = Members::new(stream);
                let skipped = skip(&mut inflate, start).map_err(damaged)?;
                if skipped < start {
                    return Err(short(skipped));
                }
                let mut body = (&mut inflate).take(n);
                let v = samples::decode_stream(
                    path,
                    &mut body,
                    ty,
                    endian,
                    dims,
                    affine,
                    stream.len().saturating_mul(4),
                    &damaged,
                )?
                .map_err(|got| short(start + got))?;
                let rest = drain(&mut inflate).map_err(damaged)?;
                Ok((v, end + rest))
            }
        }
    }
}

/// The file's bytes (of a plain file, at most its first `plain`); when gzipped, with the
/// stream checked to be able to hold what its header says is needed ([`maybe_gunzip`]).
pub(crate) fn read_maybe_gz(
    path: &Path,
    (head, plain): (u64, u64),
    field: &str,
    need_from_header: impl Fn(&[u8]) -> Result<u64, Error>,
) -> Result<FileBytes, Error> {
    let raw = crate::read_needed(path, 2, &|_| Some(plain))?;
    maybe_gunzip(path, raw, head, field, need_from_header)
}

/// `raw` as it is, or, if it is a gzip stream, with its first `head` inflated bytes at hand;
/// then `need_from_header` of them, the bytes the header says the file holds, must not be
/// more than the stream can inflate to (else an error naming `field`, the header's size
/// field).
pub(crate) fn maybe_gunzip(
    path: &Path,
    raw: Vec<u8>,
    head: u64,
    field: &str,
    need_from_header: impl Fn(&[u8]) -> Result<u64, Error>,
) -> Result<FileBytes, Error> {
    if !gzipped(&raw) {
        return Ok(FileBytes::Plain(raw));
    }
    let head = gunzip(path, &raw, head)?;
    let need = need_from_header(&head)?;
    if need > (raw.len() as u64).saturating_mul(MAX_GZIP_RATIO) {
        return Err(Error::invalid(
            path,
            field,
            format!(
                "the header needs {need} bytes; a gzip stream of {} bytes cannot hold that \
                 (the header is wrong, or the file cut short)",
                raw.len()
            ),
        ));
    }
    Ok(FileBytes::Gzip { stream: raw, head })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;

    fn gzip(bytes: &[u8]) -> Vec<u8> {
        let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
        e.write_all(bytes).unwrap();
        e.finish().unwrap()
    }

    fn inflate(b: &[u8]) -> std::io::Result<Vec<u8>> {
        let mut out = Vec::new();
        Members::new(b).read_to_end(&mut out)?;
        Ok(out)
    }

    #[test]
    fn members_are_read_in_turn_and_trailing_bytes_ignored_as_gzip_does() {
        let (a, b) = (b"first member ".repeat(100), b"and the second".repeat(50));
        let mut two = gzip(&a);
        two.extend(gzip(&b));
        let both = [a.clone(), b.clone()].concat();
        assert_eq!(inflate(&two).unwrap(), both);
        // Zero padding after the last member (tape blocks, some writers), or other bytes.
        for tail in [vec![0u8; 512], b"not gzip".to_vec()] {
            let mut padded = two.clone();
            padded.extend(&tail);
            assert_eq!(inflate(&padded).unwrap(), both);
        }
        // A damaged CRC in either member, or a member cut short, is an error.
        let n = gzip(&a).len();
        for at in [n - 8, two.len() - 8] {
            let mut bad = two.clone();
            bad[at] ^= 0x5a;
            assert!(inflate(&bad).is_err(), "CRC at {at}");
        }
        assert!(inflate(&two[..two.len() - 3]).is_err());
        // Skipping and draining count what they pass.
        let mut r = Members::new(&two);
        assert_eq!(skip(&mut r, 10).unwrap(), 10);
        assert_eq!(drain(&mut r).unwrap(), both.len() as u64 - 10);
    }
}
