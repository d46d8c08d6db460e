//! DICOM RLE Lossless (PS3.5 Annex G) for samples wider than 16 bits, which dicom-pixeldata's
//! RLE codec refuses ("BitsAllocated other than 8 or 16"): RT doses and 32-bit colour.
//!
//! A frame is one fragment: a 64-byte header (the number of segments, then up to 15 offsets,
//! little endian) and the segments, each a PackBits run of one byte of every pixel's sample:
//! the first sample's most significant byte first, then its next bytes, then the next
//! sample's.

/// The frame in `fragment` of `pixels` pixels of `samples` samples of `bytes` bytes each, as
/// native-endian samples, a pixel's samples together (planar configuration 0). An error
/// says what in the fragment is wrong.
pub fn decode(
    fragment: &[u8],
    pixels: usize,
    samples: usize,
    bytes: usize,
) -> Result<Vec<u8>, String> {
    if fragment.len() < 64 {
        return Err(format!(
            "an RLE fragment of {} bytes has no 64-byte header",
            fragment.len()
        ));
    }
    let word = |i: usize| {
        u32::from_le_bytes([
            fragment[4 * i],
            fragment[4 * i + 1],
            fragment[4 * i + 2],
            fragment[4 * i + 3],
        ]) as usize
    };
    let segments = word(0);
    if segments != samples * bytes {
        return Err(format!(
            "the RLE header declares {segments} segments; {samples} samples of {bytes} bytes \
             need {}",
            samples * bytes
        ));
    }
    let mut planes = Vec::with_capacity(segments);
    for i in 0..segments {
        let start = word(i + 1);
        let end = if i + 1 < segments {
            word(i + 2)
        } else {
            fragment.len()
        };
        if start < 64 || start > end || end > fragment.len() {
            return Err(format!(
                "RLE segment {} runs from byte {start} to {end} of a fragment of {}",
                i + 1,
                fragment.len()
            ));
        }
        let plane = unpack(&fragment[start..end], pixels);
        if plane.len() < pixels {
            return Err(format!(
                "RLE segment {} decodes to {} bytes; {pixels} pixels need {pixels}",
                i + 1,
                plane.len()
            ));
        }
        planes.push(plane);
    }
    let mut out = Vec::with_capacity(pixels * segments);
    let mut value = vec![0u8; bytes];
    #[allow(clippy::needless_range_loop, reason = "p indexes every plane")]
    for p in 0..pixels {
        for s in 0..samples {
            // The segments hold the sample most significant byte first.
            for (b, v) in value.iter_mut().enumerate() {
                *v = planes[s * bytes + b][p];
            }
            if cfg!(target_endian = "little") {
                out.extend(value.iter().rev());
            } else {
                out.extend(&value);
            }
        }
    }
    Ok(out)
}

/// PackBits: a header byte n of 0..=127 copies the n + 1 bytes that follow, one of
/// -127..=-1 repeats the next byte 1 - n times, -128 does nothing; up to `limit` bytes (a
/// segment may end in a padding byte).
fn unpack(mut data: &[u8], limit: usize) -> Vec<u8> {
    let mut out = Vec::with_capacity(limit);
    while let Some((&h, rest)) = data.split_first() {
        if out.len() >= limit {
            break;
        }
        let h = h as i8;
        data = rest;
        match h {
            0..=127 => {
                let n = (h as usize + 1).min(data.len());
                out.extend_from_slice(&data[..n]);
                data = &data[n..];
            }
            -127..=-1 => {
                let Some((&b, rest)) = data.split_first() else {
                    break;
                };
                out.extend(std::iter::repeat_n(b, (1 - i32::from(h)) as usize));
                data = rest;
            }
            -128 => {}
        }
    }
    out.truncate(limit);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// PackBits as a simple encoder writes it: runs of 3 or more repeated, the rest
    /// literal, at most 128 bytes a packet.
    fn pack(data: &[u8]) -> Vec<u8> {
        let mut out = Vec::new();
        let mut i = 0;
        while i < data.len() {
            let run = data[i..]
                .iter()
                .take(128)
                .take_while(|&&b| b == data[i])
                .count();
            if run >= 3 {
                out.extend([(1 - run as i32) as i8 as u8, data[i]]);
                i += run;
            } else {
                let start = i;
                while i < data.len()
                    && i - start < 128
                    && !(i + 2 < data.len() && data[i] == data[i + 1] && data[i] == data[i + 2])
                {
                    i += 1;
                }
                out.push((i - start - 1) as u8);
                out.extend_from_slice(&data[start..i]);
            }
        }
        out
    }

    /// A fragment of the planes `planes`, each packed, with a padding byte where odd.
    fn fragment(planes: &[Vec<u8>]) -> Vec<u8> {
        let mut header = vec![0u8; 64];
        header[..4].copy_from_slice(&(planes.len() as u32).to_le_bytes());
        let mut body = Vec::new();
        for (i, p) in planes.iter().enumerate() {
            let at = 64 + body.len() as u32;
            header[4 + 4 * i..8 + 4 * i].copy_from_slice(&at.to_le_bytes());
            body.extend(pack(p));
            if body.len() % 2 == 1 {
                body.push(0);
            }
        }
        [header, body].concat()
    }

    #[test]
    fn packed_planes_come_back_as_native_samples() {
        // 300 pixels of two 32-bit samples: runs, literals and both mixed.
        let (pixels, samples, bytes) = (300, 2, 4);
        let value = |p: usize, s: usize| -> u32 {
            if p < 100 {
                0x0102_0304
            } else {
                (p as u32)
                    .wrapping_mul(2_654_435_761)
                    .rotate_left(s as u32 * 7)
                    >> (p % 5)
            }
        };
        let planes: Vec<Vec<u8>> = (0..samples * bytes)
            .map(|seg| {
                let (s, b) = (seg / bytes, seg % bytes);
                (0..pixels).map(|p| value(p, s).to_be_bytes()[b]).collect()
            })
            .collect();
        let out = decode(&fragment(&planes), pixels, samples, bytes).expect("decodes");
        let want: Vec<u8> = (0..pixels)
            .flat_map(|p| (0..samples).flat_map(move |s| value(p, s).to_ne_bytes()))
            .collect();
        assert_eq!(out, want);
    }

    #[test]
    fn broken_fragments_are_refused_by_what_is_wrong() {
        let planes = vec![vec![7u8; 10]; 4];
        let good = fragment(&planes);
        let e = |f: &[u8], samples| decode(f, 10, samples, 4).unwrap_err();
        assert!(e(&good[..40], 1).contains("no 64-byte header"));
        assert!(e(&good, 2).contains("declares 4 segments; 2 samples of 4 bytes need 8"));
        // Too few pixels in a segment.
        assert!(
            decode(&good, 11, 1, 4)
                .unwrap_err()
                .contains("decodes to 10 bytes")
        );
        // An offset beyond the fragment.
        let mut far = good.clone();
        far[8..12].copy_from_slice(&10_000u32.to_le_bytes());
        assert!(e(&far, 1).contains("runs from byte"));
        // A literal run cut short by the end, and a repeat without its byte: no panic.
        assert_eq!(unpack(&[5, 1, 2], 10), vec![1, 2]);
        assert_eq!(unpack(&[0xFE], 10), Vec::<u8>::new());
        assert_eq!(unpack(&[0x80, 0xFE, 9], 10), vec![9, 9, 9]);
    }
}
