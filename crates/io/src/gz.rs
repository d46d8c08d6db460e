//! Reading gzip streams the way `gzip -d` does: member after member, each checked against its
//! CRC and length as it ends, and the bytes after the last member (zero padding, or anything
//! that is not another member) ignored. flate2's `MultiGzDecoder` instead reads any trailing
//! bytes as the header of a further member and fails on the padding some writers add.

use std::io::Read;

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
