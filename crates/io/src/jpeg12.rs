//! A decoder for 12-bit sequential DCT JPEG (ITU-T T.81, the extended process, Huffman
//! coded, one component): DICOM's JPEG Extended (transfer syntax 1.2.840.10008.1.2.4.51)
//! as CT archives hold it, which jpeg-decoder refuses (it decodes 8-bit DCT only). 8-bit
//! streams are left to jpeg-decoder; colour, progressive, hierarchical and arithmetic-coded
//! streams are refused.
//!
//! The inverse DCT is computed in f64 and rounded, so it is nearer the exact transform than
//! libjpeg's integer one: on CT data within a grey level of it, on full-contrast patterns
//! up to a few levels apart (libjpeg's the farther from the source). The stream
//! is hostile: lengths are checked against the bytes present, the image is at most the
//! samples the caller allows, and every coding error is an error, not a panic.

use crate::jpegls::{DecodeError, Image};

/// Zig-zag position `k` to row-major position in the 8x8 block.
const ZIGZAG: [usize; 64] = [
    0, 1, 8, 16, 9, 2, 3, 10, 17, 24, 32, 25, 18, 11, 4, 5, 12, 19, 26, 33, 40, 48, 41, 34, 27, 20,
    13, 6, 7, 14, 21, 28, 35, 42, 49, 56, 57, 50, 43, 36, 29, 22, 15, 23, 30, 37, 44, 51, 58, 59,
    52, 45, 38, 31, 39, 46, 53, 60, 61, 54, 47, 55, 62, 63,
];

/// A Huffman table (T.81, F.2.2.3): per code length, the largest code, and where its
/// symbols start.
#[derive(Debug, Clone)]
struct Huffman {
    maxcode: [i32; 17],
    valptr: [i32; 17],
    mincode: [i32; 17],
    symbols: Vec<u8>,
}

impl Huffman {
    fn new(counts: &[u8; 16], symbols: Vec<u8>) -> Result<Huffman, String> {
        let (mut maxcode, mut valptr, mut mincode) = ([-1i32; 17], [0i32; 17], [0i32; 17]);
        let (mut code, mut k) = (0i32, 0i32);
        for l in 1..=16 {
            let n = i32::from(counts[l - 1]);
            if n > 0 {
                valptr[l] = k;
                mincode[l] = code;
                code += n;
                k += n;
                maxcode[l] = code - 1;
            }
            // A code of this length beyond all codes of it: the counts overfill the tree.
            if code > (1 << l) {
                return Err("a Huffman table with more codes than its lengths allow".into());
            }
            code <<= 1;
        }
        Ok(Huffman {
            maxcode,
            valptr,
            mincode,
            symbols,
        })
    }
}

/// Entropy-coded bits: FF 00 read as FF, a marker ends the data (zeros after it).
struct Bits<'a> {
    data: &'a [u8],
    at: usize,
    word: u64,
    count: u32,
    /// Zero bits put in past the end of the data.
    padding: u32,
}

impl<'a> Bits<'a> {
    fn new(data: &'a [u8]) -> Self {
        Bits {
            data,
            at: 0,
            word: 0,
            count: 0,
            padding: 0,
        }
    }

    fn fill(&mut self) {
        while self.count <= 56 {
            let byte = match self.data.get(self.at) {
                Some(0xFF) if self.data.get(self.at + 1) == Some(&0x00) => {
                    self.at += 2;
                    0xFF
                }
                // A marker (or the end): zeros from here on.
                Some(0xFF) | None => {
                    self.word <<= 8;
                    self.count += 8;
                    self.padding = (self.padding + 8).min(self.count);
                    continue;
                }
                Some(&b) => {
                    self.at += 1;
                    b
                }
            };
            self.word = (self.word << 8) | u64::from(byte);
            self.count += 8;
        }
    }

    fn bit(&mut self) -> u32 {
        if self.count == 0 {
            self.fill();
        }
        self.count -= 1;
        ((self.word >> self.count) & 1) as u32
    }

    fn value(&mut self, n: u32) -> u32 {
        if n == 0 {
            return 0;
        }
        if self.count < n {
            self.fill();
        }
        self.count -= n;
        ((self.word >> self.count) & ((1u64 << n) - 1)) as u32
    }

    /// Whether bits past the end of the data were used.
    fn past_end(&self) -> bool {
        self.count < self.padding
    }

    /// A symbol of `table` (T.81, F.2.2.3 DECODE).
    fn symbol(&mut self, table: &Huffman) -> Result<u8, String> {
        let mut code = self.bit() as i32;
        for l in 1..=16 {
            if table.maxcode[l] >= 0 && code <= table.maxcode[l] && code >= table.mincode[l] {
                let i = table.valptr[l] + code - table.mincode[l];
                return table
                    .symbols
                    .get(i as usize)
                    .copied()
                    .ok_or_else(|| "a Huffman code past the table's symbols".into());
            }
            code = (code << 1) | self.bit() as i32;
        }
        Err("a bit string that is no Huffman code of the table".into())
    }

    /// `s` bits as a signed coefficient (T.81, F.2.2.1 RECEIVE and EXTEND).
    fn extend(&mut self, s: u32) -> i32 {
        if s == 0 {
            return 0;
        }
        let v = self.value(s) as i32;
        if v < 1 << (s - 1) {
            v - (1 << s) + 1
        } else {
            v
        }
    }
}

/// The inverse DCT's factors `C(u) cos((2x + 1) u pi / 16)`, indexed `[x][u]`.
fn cosines() -> [[f64; 8]; 8] {
    let mut cos = [[0f64; 8]; 8];
    for (x, row) in cos.iter_mut().enumerate() {
        for (u, c) in row.iter_mut().enumerate() {
            let cu = if u == 0 {
                std::f64::consts::FRAC_1_SQRT_2
            } else {
                1.0
            };
            *c = cu * ((2 * x + 1) as f64 * u as f64 * std::f64::consts::PI / 16.0).cos();
        }
    }
    cos
}

/// The 8x8 inverse DCT (T.81, A.3.3) of `coef` (dequantised, row-major), level-shifted by
/// `2^(p-1)`, rounded and clamped to `p` bits, into `out` at row stride `stride`.
fn idct(coef: &[i32; 64], cos: &[[f64; 8]; 8], p: u8, out: &mut [u16], stride: usize) {
    let mut rows = [[0f64; 8]; 8];
    // Along u for every row v of coefficients, then along v.
    for v in 0..8 {
        for x in 0..8 {
            rows[v][x] = (0..8).map(|u| cos[x][u] * f64::from(coef[v * 8 + u])).sum();
        }
    }
    let shift = f64::from(1u32 << (p - 1));
    let max = f64::from((1u32 << p) - 1);
    for y in 0..8 {
        for x in 0..8 {
            let s: f64 = (0..8).map(|v| cos[y][v] * rows[v][x]).sum();
            out[y * stride + x] = (s / 4.0 + shift).round().clamp(0.0, max) as u16;
        }
    }
}

/// Whether the JPEG stream `data` is a 12-bit DCT one (its first frame header is SOF0, SOF1,
/// SOF2, SOF9 or SOF10 with precision 12): the streams this module is for (it decodes SOF0
/// and SOF1 and refuses the others by name).
pub fn is_12_bit_dct(data: &[u8]) -> bool {
    let mut at = 2;
    while at + 4 < data.len() && data[at] == 0xFF {
        // Fill bytes before a marker (found by a review: read as a marker, they sent a
        // 12-bit stream to jpeg-decoder, which refuses it).
        if data[at + 1] == 0xFF {
            at += 1;
            continue;
        }
        let marker = data[at + 1];
        let len = usize::from(u16::from_be_bytes([data[at + 2], data[at + 3]]));
        if matches!(marker, 0xC0..=0xC2 | 0xC9 | 0xCA) {
            return data.get(at + 4) == Some(&12);
        }
        if marker == 0xDA || len < 2 {
            return false;
        }
        at += 2 + len;
    }
    false
}

/// Decodes the 12-bit (or 8-bit) sequential DCT JPEG stream `data` of one component and at
/// most `max_samples` samples; an error says what in the stream is wrong or not supported.
pub fn decode(data: &[u8], max_samples: u64) -> Result<Image, DecodeError> {
    if data.get(..2) != Some(&[0xFF, 0xD8]) {
        return Err("does not begin with a JPEG start of image".into());
    }
    let segment = |at: usize| -> Result<&[u8], String> {
        let len = data
            .get(at..at + 2)
            .map(|b| usize::from(u16::from_be_bytes([b[0], b[1]])))
            .ok_or_else(|| format!("ends inside a marker segment at byte {at}"))?;
        if len < 2 {
            return Err(format!("a marker segment of length {len} at byte {at}"));
        }
        data.get(at + 2..at + len)
            .ok_or_else(|| format!("ends inside a marker segment at byte {at}"))
    };
    let mut quant: [Option<[i32; 64]>; 4] = [None; 4];
    let mut dc: [Option<Huffman>; 4] = [None, None, None, None];
    let mut ac: [Option<Huffman>; 4] = [None, None, None, None];
    let mut frame: Option<(u8, usize, usize, usize)> = None;
    let mut restart = 0usize;
    let mut at = 2;
    loop {
        while data.get(at) == Some(&0xFF) && data.get(at + 1) == Some(&0xFF) {
            at += 1;
        }
        let (Some(&0xFF), Some(&marker)) = (data.get(at), data.get(at + 1)) else {
            return Err(format!("expected a marker at byte {at}").into());
        };
        at += 2;
        match marker {
            0xD9 => return Err("no scan before the end of the image".into()),
            0xDB => {
                let mut s = segment(at)?;
                at += s.len() + 2;
                while let Some((&pq_tq, rest)) = s.split_first() {
                    let (pq, tq) = (pq_tq >> 4, usize::from(pq_tq & 15));
                    let size = if pq == 0 { 64 } else { 128 };
                    if pq > 1 || tq > 3 || rest.len() < size {
                        return Err(format!(
                            "a quantisation table {pq_tq:#04x} of {} bytes",
                            rest.len()
                        )
                        .into());
                    }
                    let mut q = [0i32; 64];
                    for (k, v) in q.iter_mut().enumerate() {
                        *v = if pq == 0 {
                            i32::from(rest[k])
                        } else {
                            i32::from(u16::from_be_bytes([rest[2 * k], rest[2 * k + 1]]))
                        };
                    }
                    quant[tq] = Some(q);
                    s = &rest[size..];
                }
            }
            0xC4 => {
                let mut s = segment(at)?;
                at += s.len() + 2;
                while s.len() >= 17 {
                    let (tc, th) = (s[0] >> 4, usize::from(s[0] & 15));
                    let mut counts = [0u8; 16];
                    counts.copy_from_slice(&s[1..17]);
                    let n: usize = counts.iter().map(|&c| usize::from(c)).sum();
                    let symbols = s
                        .get(17..17 + n)
                        .ok_or("a Huffman table longer than its segment")?
                        .to_vec();
                    if tc > 1 || th > 3 {
                        return Err(format!("a Huffman table of class {tc}, number {th}").into());
                    }
                    let table = Huffman::new(&counts, symbols)?;
                    if tc == 0 {
                        dc[th] = Some(table);
                    } else {
                        ac[th] = Some(table);
                    }
                    s = &s[17 + n..];
                }
                if !s.is_empty() {
                    return Err("a Huffman table segment with bytes left over".into());
                }
            }
            0xDD => {
                let s = segment(at)?;
                at += s.len() + 2;
                let [a, b] = s else {
                    return Err("a restart interval segment that is not 2 bytes".into());
                };
                restart = usize::from(u16::from_be_bytes([*a, *b]));
            }
            0xC0 | 0xC1 => {
                let s = segment(at)?;
                at += s.len() + 2;
                if s.len() < 6 {
                    return Err("a frame header too short".into());
                }
                let (p, y, x, nf) = (
                    s[0],
                    usize::from(u16::from_be_bytes([s[1], s[2]])),
                    usize::from(u16::from_be_bytes([s[3], s[4]])),
                    usize::from(s[5]),
                );
                if nf != 1 || s.len() != 9 {
                    return Err(DecodeError::Unsupported(format!(
                        "{nf} components (one, a grey image, is supported)"
                    )));
                }
                if !matches!(p, 8 | 12) || x == 0 || y == 0 {
                    return Err(format!("a frame header declaring {x}x{y} of {p} bits").into());
                }
                if (x as u64) * (y as u64) > max_samples {
                    return Err(format!(
                        "a frame header declaring {x}x{y}, more than the {max_samples} samples the image holds"
                    ).into());
                }
                let tq = usize::from(s[8]);
                if tq > 3 {
                    return Err(format!("quantisation table {tq}").into());
                }
                frame = Some((p, x, y, tq));
            }
            0xC2 | 0xC3 | 0xC5..=0xC7 | 0xC9..=0xCB | 0xCD..=0xCF => {
                return Err(DecodeError::Unsupported(format!(
                    "frame type FF{marker:02X} (progressive, lossless, hierarchical or arithmetic-coded) is not supported"
                )));
            }
            0xDA => {
                let (p, width, height, tq) = frame.ok_or("a scan before the frame header")?;
                let s = segment(at)?;
                at += s.len() + 2;
                if s.len() != 6 || s[0] != 1 {
                    return Err("a scan header not of one component".into());
                }
                let (td, ta) = (usize::from(s[2] >> 4), usize::from(s[2] & 15));
                if (s[3], s[4], s[5]) != (0, 63, 0) {
                    return Err(format!(
                        "scan start {}, stop {}, approximation {:#04x}: sequential scans run from 0 to 63",
                        s[3], s[4], s[5]
                    ).into());
                }
                let q = quant[tq].ok_or(format!("quantisation table {tq} is not defined"))?;
                let dct = dc
                    .get(td)
                    .and_then(Option::as_ref)
                    .ok_or(format!("DC table {td} is not defined"))?;
                let act = ac
                    .get(ta)
                    .and_then(Option::as_ref)
                    .ok_or(format!("AC table {ta} is not defined"))?;
                let samples = scan(&data[at..], p, width, height, restart, &q, dct, act)?;
                return Ok(Image {
                    width,
                    height,
                    components: 1,
                    precision: p,
                    samples,
                });
            }
            0xE0..=0xEF | 0xFE | 0xDC | 0xDE | 0xDF | 0xF0..=0xFD => {
                at += segment(at)?.len() + 2;
            }
            other => return Err(format!("unexpected marker FF{other:02X}").into()),
        }
    }
}

/// The blocks of a one-component scan, from its first entropy-coded byte.
#[allow(clippy::too_many_arguments)]
fn scan(
    data: &[u8],
    p: u8,
    width: usize,
    height: usize,
    restart: usize,
    q: &[i32; 64],
    dct: &Huffman,
    act: &Huffman,
) -> Result<Vec<u16>, String> {
    let (bw, bh) = (width.div_ceil(8), height.div_ceil(8));
    let stride = bw * 8;
    let mut plane = vec![0u16; stride * bh * 8];
    let cos = cosines();
    // The scan's segments: between restart markers, each decoded from a byte boundary.
    let mut start = 0usize;
    let mut bits = Bits::new(data);
    let mut pred = 0i32;
    let max_dc = 1i64 << (p + 3);
    for n in 0..bw * bh {
        if restart > 0 && n > 0 && n % restart == 0 {
            // The next RSTn marker, after the bytes this segment used.
            // The reader stops before a marker, on a byte boundary (never inside FF 00).
            let from = start + bits.at;
            let rst = (from..data.len().saturating_sub(1))
                .find(|&i| data[i] == 0xFF && (0xD0..=0xD7).contains(&data[i + 1]))
                .ok_or("a restart marker missing")?;
            start = rst + 2;
            bits = Bits::new(&data[start..]);
            pred = 0;
        }
        let mut coef = [0i32; 64];
        let t = u32::from(bits.symbol(dct)?);
        if t > 16 {
            return Err(format!("a DC difference of category {t}"));
        }
        pred += bits.extend(t);
        if i64::from(pred).abs() > max_dc {
            return Err(format!("a DC value of {pred}, beyond {p}-bit samples"));
        }
        let scaled =
            |v: i32, q: i32| (i64::from(v) * i64::from(q)).clamp(-(1 << 30), 1 << 30) as i32;
        coef[0] = scaled(pred, q[0]);
        let mut k = 1;
        while k < 64 {
            let rs = bits.symbol(act)?;
            let (r, s) = (usize::from(rs >> 4), u32::from(rs & 15));
            if s == 0 {
                if r != 15 {
                    break; // end of block
                }
                k += 16;
                continue;
            }
            k += r;
            if k > 63 {
                return Err("an AC run past the end of the block".into());
            }
            coef[ZIGZAG[k]] = scaled(bits.extend(s), q[k]);
            k += 1;
        }
        if k > 64 {
            return Err("an AC run past the end of the block".into());
        }
        let (bx, by) = (n % bw, n / bw);
        idct(
            &coef,
            &cos,
            p,
            &mut plane[by * 8 * stride + bx * 8..],
            stride,
        );
        if bits.past_end() {
            return Err("the scan's data end before its last block".into());
        }
    }
    let mut out = Vec::with_capacity(width * height);
    for y in 0..height {
        out.extend_from_slice(&plane[y * stride..y * stride + width]);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_inverse_dct_of_a_dc_block_is_flat_and_of_one_cosine_is_that_cosine() {
        let cos = cosines();
        // DC 80: every sample 80 / 8 above the 12-bit level shift of 2048.
        let mut coef = [0i32; 64];
        coef[0] = 80;
        let mut out = [0u16; 64];
        idct(&coef, &cos, 12, &mut out, 8);
        assert!(out.iter().all(|&v| v == 2058), "{out:?}");
        // F(0, 1) = 400: 400 / 4 * C(0) * C(1) cos((2x + 1) pi / 16) along x, alike in y.
        coef = [0; 64];
        coef[1] = 400;
        idct(&coef, &cos, 12, &mut out, 8);
        for y in 0..8 {
            for x in 0..8 {
                let want = 2048.0
                    + 100.0
                        * std::f64::consts::FRAC_1_SQRT_2
                        * ((2 * x + 1) as f64 * std::f64::consts::PI / 16.0).cos();
                assert_eq!(f64::from(out[y * 8 + x]), want.round(), "({x}, {y})");
            }
        }
    }

    #[test]
    fn huffman_codes_are_assigned_canonically() {
        // Two codes of length 2 (00, 01), one of length 3 (100).
        let mut counts = [0u8; 16];
        counts[1] = 2;
        counts[2] = 1;
        let t = Huffman::new(&counts, vec![7, 8, 9]).unwrap_or_else(|e| panic!("{e}"));
        let mut b = Bits::new(&[0b0001_1000]);
        assert_eq!(b.symbol(&t), Ok(7));
        assert_eq!(b.symbol(&t), Ok(8));
        assert_eq!(b.symbol(&t), Ok(9));
        // Three codes of length 1 cannot exist.
        counts = [0; 16];
        counts[0] = 3;
        assert!(Huffman::new(&counts, vec![1, 2, 3]).is_err());
    }

    #[test]
    fn bad_streams_are_errors_not_panics() {
        for (data, needle, unsupported) in [
            (&[0u8, 1][..], "start of image", false),
            (&[0xFF, 0xD8, 0xFF, 0xD9][..], "no scan", false),
            (
                &[
                    0xFF, 0xD8, 0xFF, 0xC1, 0x00, 0x0B, 12, 0, 8, 0, 8, 3, 1, 0x11, 0,
                ][..],
                "3 components",
                true,
            ),
            (
                &[0xFF, 0xD8, 0xFF, 0xC2, 0x00, 0x02][..],
                "not supported",
                true,
            ),
            (
                &[0xFF, 0xD8, 0xFF, 0xDA, 0x00, 0x08, 1, 1, 0, 0, 63, 0][..],
                "before the frame",
                false,
            ),
            (
                &[0xFF, 0xD8, 0xFF, 0xDB, 0x00, 0x04, 0x00, 1][..],
                "quantisation table",
                false,
            ),
        ] {
            let e = decode(data, 1 << 20).expect_err("a bad stream decoded");
            assert!(e.to_string().contains(needle), "{e}");
            assert_eq!(
                matches!(e, DecodeError::Unsupported(_)),
                unsupported,
                "{e:?}"
            );
        }
        let big = [
            0xFF, 0xD8, 0xFF, 0xC1, 0x00, 0x0B, 12, 0x10, 0, 0x10, 0, 1, 1, 0x11, 0,
        ];
        assert!(
            decode(&big, 1000)
                .expect_err("too big")
                .to_string()
                .contains("more than the 1000")
        );
        assert!(!is_12_bit_dct(&[
            0xFF, 0xD8, 0xFF, 0xC0, 0x00, 0x0B, 8, 0, 8, 0, 8, 1, 1, 0x11, 0
        ]));
        assert!(is_12_bit_dct(&[
            0xFF, 0xD8, 0xFF, 0xC1, 0x00, 0x0B, 12, 0, 8, 0, 8, 1, 1, 0x11, 0
        ]));
    }
}
