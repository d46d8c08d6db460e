//! A JPEG-LS decoder (ITU-T T.87, the LOCO-I algorithm): lossless and near-lossless, one
//! component (or several, each in a scan of its own), 2 to 16 bits, the default or a
//! preset coding parameter set, restart intervals. What DICOM's transfer syntaxes 1.2.840.10008.1.2.4.80 and
//! .81 hold, and what dicom-pixeldata's Rust codecs do not decode. Interleaved colour
//! scans, point transforms and mapping tables are refused.
//!
//! The stream is hostile: every length is checked against the bytes present, the image is
//! at most what the caller allows, and a coding error (a code longer than the limit, a run
//! past the line) is an error, not a panic.

/// Why a stream did not decode: a feature the decoder does not implement in a stream that
/// may well be valid, or a stream that is wrong (damaged, truncated, not conforming).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum DecodeError {
    /// A feature this decoder does not implement (interleaved colour, a point transform...).
    Unsupported(String),
    /// A damaged or non-conforming stream.
    Invalid(String),
}

impl std::fmt::Display for DecodeError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            DecodeError::Unsupported(m) | DecodeError::Invalid(m) => f.write_str(m),
        }
    }
}

impl std::error::Error for DecodeError {}

impl From<String> for DecodeError {
    fn from(m: String) -> DecodeError {
        DecodeError::Invalid(m)
    }
}

impl From<&str> for DecodeError {
    fn from(m: &str) -> DecodeError {
        DecodeError::Invalid(m.to_owned())
    }
}

/// A decoded image: `width x height` samples per component, component after component.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Image {
    /// Samples per line (X of the frame header).
    pub width: usize,
    /// Lines (Y).
    pub height: usize,
    /// Components (Nf).
    pub components: usize,
    /// Bits per sample (P of the frame header).
    pub precision: u8,
    /// `components` planes of `width * height` samples, rows top to bottom.
    pub samples: Vec<u16>,
}

/// The run lengths' orders (T.87, A.2.1: J).
const J: [u32; 32] = [
    0, 0, 0, 0, 1, 1, 1, 1, 2, 2, 2, 2, 3, 3, 3, 3, 4, 4, 5, 5, 6, 6, 7, 7, 8, 9, 10, 11, 12, 13,
    14, 15,
];

/// Bits read from entropy-coded data, a zero bit stuffed after each 0xFF byte taken out.
struct Bits<'a> {
    data: &'a [u8],
    at: usize,
    /// Bits not yet used, most significant first, `count` of them in the low bits.
    word: u64,
    count: u32,
    /// Of those, the zeros put in past the end of the data.
    padding: u32,
    /// The scan's data ended (a marker, or the end of the bytes): zeros from here on.
    ended: bool,
}

impl<'a> Bits<'a> {
    fn new(data: &'a [u8]) -> Self {
        Bits {
            data,
            at: 0,
            word: 0,
            count: 0,
            padding: 0,
            ended: false,
        }
    }

    fn fill(&mut self) {
        while self.count <= 56 {
            if self.ended || self.at >= self.data.len() {
                self.ended = true;
                // Past the end: zeros, so that a truncated stream ends in a coding error
                // or a wrong sample, never in a loop.
                self.word <<= 8;
                self.count += 8;
                self.padding = (self.padding + 8).min(self.count);
                continue;
            }
            let b = self.data[self.at];
            let after_ff = self.at > 0 && self.data[self.at - 1] == 0xFF;
            if after_ff && b & 0x80 != 0 {
                // A marker: the scan's data are over.
                self.ended = true;
                continue;
            }
            self.at += 1;
            if after_ff {
                self.word = (self.word << 7) | u64::from(b & 0x7F);
                self.count += 7;
            } else {
                self.word = (self.word << 8) | u64::from(b);
                self.count += 8;
            }
        }
    }

    fn bit(&mut self) -> bool {
        if self.count == 0 {
            self.fill();
        }
        self.count -= 1;
        (self.word >> self.count) & 1 == 1
    }

    /// `n <= 32` bits as a number.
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

    /// Zero bits before the next one, at most `max` (then `max + 1`: a code longer than the
    /// limit allows).
    fn zeros(&mut self, max: u32) -> u32 {
        let mut n = 0;
        while !self.bit() {
            n += 1;
            if n > max {
                return n;
            }
        }
        n
    }

    /// Whether more bits were used than the data hold (a truncated scan).
    fn past_end(&self) -> bool {
        self.ended && self.at >= self.data.len() && self.count < self.padding
    }
}

/// A regular-mode context (T.87, A.2.2): A, B, C, N.
#[derive(Debug, Clone, Copy)]
struct Context {
    a: i64,
    b: i64,
    c: i64,
    n: i64,
}

/// A run-interruption context (A.7.2): A, N, Nn, and its type.
#[derive(Debug, Clone, Copy)]
struct RunContext {
    a: i64,
    n: i64,
    nn: i64,
    kind: i64,
}

/// The coding parameters of a scan.
#[derive(Debug, Clone, Copy)]
struct Params {
    maxval: i32,
    near: i32,
    range: i32,
    qbpp: u32,
    limit: u32,
    t1: i32,
    t2: i32,
    t3: i32,
    reset: i32,
}

/// ceil(log2(x)) for x >= 1.
fn ceil_log2(x: i32) -> u32 {
    let mut n = 0;
    while (1i64 << n) < i64::from(x) {
        n += 1;
    }
    n
}

impl Params {
    /// The parameters for precision `p`, `near`, and the preset values (0: the default).
    fn new(p: u8, near: i32, preset: [i32; 5]) -> Result<Params, String> {
        let maxval = if preset[0] != 0 {
            preset[0]
        } else {
            (1 << p) - 1
        };
        if near < 0 || near > (maxval / 2).min(255) {
            return Err(format!("NEAR {near} for MAXVAL {maxval}"));
        }
        let range = (maxval + 2 * near) / (2 * near + 1) + 1;
        let qbpp = ceil_log2(range);
        let bpp = ceil_log2(maxval + 1).max(2);
        let limit = 2 * (bpp + bpp.max(8));
        let clamp = |i: i32, j: i32| if i > maxval || i < j { j } else { i };
        let (d1, d2, d3) = if maxval >= 128 {
            let factor = (maxval.min(4095) + 128) / 256;
            // BASIC_T1 - 2 = 1: the factor alone.
            let t1 = clamp(factor + 2 + 3 * near, near + 1);
            let t2 = clamp(factor * (7 - 3) + 3 + 5 * near, t1);
            (t1, t2, clamp(factor * (21 - 4) + 4 + 7 * near, t2))
        } else {
            let factor = 256 / (maxval + 1);
            // The NEAR terms inside the minimum (T.87, C.2.4.1.1.1; found by a review: they
            // were added after it).
            let t1 = clamp((3 / factor + 3 * near).max(2), near + 1);
            let t2 = clamp((7 / factor + 5 * near).max(3), t1);
            (t1, t2, clamp((21 / factor + 7 * near).max(4), t2))
        };
        let pick = |given: i32, default: i32| if given != 0 { given } else { default };
        let (t1, t2, t3) = (
            pick(preset[1], d1),
            pick(preset[2], d2),
            pick(preset[3], d3),
        );
        let reset = pick(preset[4], 64);
        // T.87, C.2.4.1.1: near < T1 <= T2 <= T3 <= MAXVAL, 3 <= RESET <= max(255, MAXVAL).
        if !(near < t1
            && t1 <= t2
            && t2 <= t3
            && t3 <= maxval
            && (3..=maxval.max(255)).contains(&reset))
        {
            return Err(format!(
                "thresholds {t1}, {t2}, {t3} and RESET {reset} for MAXVAL {maxval}, NEAR {near}"
            ));
        }
        Ok(Params {
            maxval,
            near,
            range,
            qbpp,
            limit,
            t1,
            t2,
            t3,
            reset,
        })
    }

    fn quantize(&self, d: i32) -> i32 {
        let (near, t1, t2, t3) = (self.near, self.t1, self.t2, self.t3);
        if d <= -t3 {
            -4
        } else if d <= -t2 {
            -3
        } else if d <= -t1 {
            -2
        } else if d < -near {
            -1
        } else if d <= near {
            0
        } else if d < t1 {
            1
        } else if d < t2 {
            2
        } else if d < t3 {
            3
        } else {
            4
        }
    }

    /// A prediction or reconstruction brought into `0..=MAXVAL`.
    fn clamp(&self, x: i32) -> i32 {
        x.clamp(0, self.maxval)
    }

    /// The sample from a prediction and a (quantised) error: modular reconstruction
    /// (A.4.5.2).
    fn reconstruct(&self, predicted: i32, error: i32) -> i32 {
        let step = 2 * self.near + 1;
        let mut x = predicted + error * step;
        if x < -self.near {
            x += self.range * step;
        } else if x > self.maxval + self.near {
            x -= self.range * step;
        }
        self.clamp(x)
    }
}

/// The limited-length Golomb code of a mapped error (A.5.3): `k`, the code's limit. A
/// mapped error is below twice the range (`range`): a larger one is a damaged stream.
fn golomb(bits: &mut Bits, k: u32, limit: u32, qbpp: u32, range: i32) -> Result<i32, String> {
    let escape = limit - qbpp - 1;
    let high = bits.zeros(escape);
    if high > escape {
        return Err("a code longer than the limit".into());
    }
    let m = if high == escape {
        i64::from(bits.value(qbpp)) + 1
    } else {
        (i64::from(high) << k) + i64::from(bits.value(k))
    };
    if m >= 2 * i64::from(range) {
        return Err(format!("a coded error of {m}, beyond the range {range}"));
    }
    Ok(m as i32)
}

/// The decoder's state for one scan of one component.
struct Scan<'p> {
    p: &'p Params,
    contexts: Vec<Context>,
    runs: [RunContext; 2],
    run_index: usize,
}

impl<'p> Scan<'p> {
    fn new(p: &'p Params) -> Self {
        // In i64: a crafted stream can push A past i32 (valid ones keep it below n 2^15).
        let a = i64::from(((p.range + 32) / 64).max(2));
        Scan {
            p,
            contexts: vec![
                Context {
                    a,
                    b: 0,
                    c: 0,
                    n: 1
                };
                365
            ],
            runs: [
                RunContext {
                    a,
                    n: 1,
                    nn: 0,
                    kind: 0,
                },
                RunContext {
                    a,
                    n: 1,
                    nn: 0,
                    kind: 1,
                },
            ],
            run_index: 0,
        }
    }

    /// A sample in regular mode (A.3 to A.6), context `q` (signed).
    fn regular(&mut self, bits: &mut Bits, q: i32, predicted: i32) -> Result<i32, String> {
        let p = self.p;
        let sign = if q < 0 { -1 } else { 1 };
        let ctx = &mut self.contexts[q.unsigned_abs() as usize];
        let px = p.clamp(predicted + sign * ctx.c as i32);
        let mut k = 0;
        while (ctx.n << k) < ctx.a {
            k += 1;
            if k > 24 {
                return Err("a Golomb parameter beyond 24".into());
            }
        }
        let m = golomb(bits, k, p.limit, p.qbpp, p.range)?;
        // The mapped error back to the error (A.5.2), with the special mapping of k = 0.
        let mut e = if m & 1 == 0 { m >> 1 } else { -((m + 1) >> 1) };
        if k == 0 && p.near == 0 && 2 * ctx.b + ctx.n - 1 < 0 {
            e = !e;
        }
        // Context update (A.6).
        ctx.b += i64::from(e * (2 * p.near + 1));
        ctx.a += i64::from(e.abs());
        if ctx.n == i64::from(p.reset) {
            ctx.a >>= 1;
            ctx.b >>= 1;
            ctx.n >>= 1;
        }
        ctx.n += 1;
        if ctx.b + ctx.n <= 0 {
            ctx.b += ctx.n;
            if ctx.b <= -ctx.n {
                ctx.b = -ctx.n + 1;
            }
            if ctx.c > -128 {
                ctx.c -= 1;
            }
        } else if ctx.b > 0 {
            ctx.b -= ctx.n;
            if ctx.b > 0 {
                ctx.b = 0;
            }
            if ctx.c < 127 {
                ctx.c += 1;
            }
        }
        Ok(p.reconstruct(px, sign * e))
    }

    /// A run and the sample that interrupts it (A.7), from `line[x]` on; `prev` is the line
    /// above (with one sample before and after). Returns the samples decoded.
    fn run(
        &mut self,
        bits: &mut Bits,
        line: &mut [i32],
        prev: &[i32],
        x: usize,
        ra: i32,
    ) -> Result<usize, String> {
        let width = line.len();
        let left = width - x;
        let mut count = 0usize;
        while bits.bit() {
            let step = 1usize << J[self.run_index];
            let n = step.min(left - count);
            count += n;
            if n == step {
                self.run_index = (self.run_index + 1).min(31);
            }
            if count == left {
                break;
            }
        }
        if count != left {
            count += bits.value(J[self.run_index]) as usize;
        }
        if count > left {
            return Err(format!(
                "a run of {count} samples where {left} are left in the line"
            ));
        }
        for s in &mut line[x..x + count] {
            *s = ra;
        }
        let end = x + count;
        if end == width {
            return Ok(count);
        }
        // The interruption sample (A.7.2).
        let p = self.p;
        let rb = prev[end + 1];
        let kind = usize::from((ra - rb).abs() <= p.near);
        let ctx = &mut self.runs[kind];
        let temp = ctx.a + (ctx.n >> 1) * ctx.kind;
        let mut k = 0;
        while (ctx.n << k) < temp {
            k += 1;
            if k > 24 {
                return Err("a Golomb parameter beyond 24".into());
            }
        }
        let limit = p
            .limit
            .checked_sub(J[self.run_index] + 1)
            .filter(|&l| l > p.qbpp)
            .ok_or("a run index past the code limit")?;
        let m = golomb(bits, k, limit, p.qbpp, p.range)?;
        let t = m + ctx.kind as i32;
        let map = t & 1 == 1;
        let abs = (t + i32::from(map)) / 2;
        let e = if (k != 0 || 2 * ctx.nn >= ctx.n) == map {
            -abs
        } else {
            abs
        };
        if e < 0 {
            ctx.nn += 1;
        }
        ctx.a += (i64::from(m) + 1 - ctx.kind) >> 1;
        if ctx.n == i64::from(p.reset) {
            ctx.a >>= 1;
            ctx.n >>= 1;
            ctx.nn >>= 1;
        }
        ctx.n += 1;
        line[end] = if kind == 1 {
            p.reconstruct(ra, e)
        } else {
            p.reconstruct(rb, if rb < ra { -e } else { e })
        };
        self.run_index = self.run_index.saturating_sub(1);
        Ok(count + 1)
    }

    /// The lines of one component from its scan's entropy-coded `data` (restart markers
    /// included, after every `restart` lines if not 0: there the coding restarts as at the
    /// scan's start, contexts, run index and line above reset); `out` gets `width * height`
    /// samples.
    fn decode(
        &mut self,
        data: &[u8],
        width: usize,
        height: usize,
        restart: usize,
        out: &mut Vec<u16>,
    ) -> Result<(), String> {
        let mut bits = Bits::new(data);
        let mut base = 0usize;
        // The line above, with a sample before (the line above it's first) and after (its
        // own last); the first line's is all zeros.
        let mut prev = vec![0i32; width + 2];
        let mut line = vec![0i32; width];
        for y in 0..height {
            if restart > 0 && y > 0 && y % restart == 0 {
                // The reader stops at a marker, its FF taken in as data: look from there.
                let from = base + bits.at.saturating_sub(1);
                let rst = (from..data.len().saturating_sub(1))
                    .find(|&i| data[i] == 0xFF && data[i + 1] >= 0x80)
                    .filter(|&i| (0xD0..=0xD7).contains(&data[i + 1]))
                    .ok_or_else(|| format!("no restart marker after line {y}"))?;
                base = rst + 2;
                bits = Bits::new(&data[base..]);
                let p = self.p;
                *self = Scan::new(p);
                prev.fill(0);
            }
            prev[width + 1] = prev[width];
            let mut x = 0;
            while x < width {
                let ra = if x == 0 { prev[1] } else { line[x - 1] };
                let (rc, rb, rd) = (prev[x], prev[x + 1], prev[x + 2]);
                let p = self.p;
                let q = 81 * p.quantize(rd - rb) + 9 * p.quantize(rb - rc) + p.quantize(rc - ra);
                if q == 0 {
                    x += self.run(&mut bits, &mut line, &prev, x, ra)?;
                } else {
                    let predicted = if rc >= ra.max(rb) {
                        ra.min(rb)
                    } else if rc <= ra.min(rb) {
                        ra.max(rb)
                    } else {
                        ra + rb - rc
                    };
                    line[x] = self.regular(&mut bits, q, predicted)?;
                    x += 1;
                }
            }
            if bits.past_end() {
                return Err("the scan's data end before its last line".into());
            }
            out.extend(line.iter().map(|&v| v as u16));
            // This line becomes the one above: its first sample also serves as the sample
            // before the next line's above.
            prev[0] = prev[1];
            prev[1..=width].copy_from_slice(&line);
        }
        Ok(())
    }
}

/// Decodes the JPEG-LS stream `data` (SOI to EOI) of an image of at most `max_samples`
/// samples; an error says what in the stream is wrong or not supported.
pub fn decode(data: &[u8], max_samples: u64) -> Result<Image, DecodeError> {
    let u16_at = |at: usize| -> Result<usize, String> {
        data.get(at..at + 2)
            .map(|b| usize::from(u16::from_be_bytes([b[0], b[1]])))
            .ok_or_else(|| format!("ends inside a marker segment at byte {at}"))
    };
    if data.get(..2) != Some(&[0xFF, 0xD8]) {
        return Err("does not begin with a JPEG start of image".into());
    }
    let mut at = 2;
    let mut frame: Option<(u8, usize, usize, usize)> = None;
    let mut preset = [0i32; 5];
    let mut restart = 0usize;
    let mut samples: Vec<u16> = Vec::new();
    let mut scans = 0usize;
    loop {
        // Fill bytes before a marker.
        while data.get(at) == Some(&0xFF) && data.get(at + 1) == Some(&0xFF) {
            at += 1;
        }
        let (Some(&0xFF), Some(&marker)) = (data.get(at), data.get(at + 1)) else {
            return Err(format!("expected a marker at byte {at}").into());
        };
        at += 2;
        match marker {
            0xD9 => break,
            0xF7 => {
                if frame.is_some() {
                    return Err("a second frame header".into());
                }
                let len = u16_at(at)?;
                let h = data
                    .get(at + 2..at + len)
                    .filter(|h| h.len() >= 6)
                    .ok_or("ends inside the frame header")?;
                let (p, y, x, nf) = (
                    h[0],
                    usize::from(u16::from_be_bytes([h[1], h[2]])),
                    usize::from(u16::from_be_bytes([h[3], h[4]])),
                    usize::from(h[5]),
                );
                if !(2..=16).contains(&p) || x == 0 || y == 0 || nf == 0 || len != 8 + 3 * nf {
                    return Err(format!(
                        "frame header declares {x}x{y}, {nf} components of {p} bits in {len} bytes"
                    )
                    .into());
                }
                if (x as u64) * (y as u64) * (nf as u64) > max_samples {
                    return Err(format!(
                        "frame header declares {x}x{y} with {nf} components, more than the {max_samples} samples the image holds"
                    ).into());
                }
                frame = Some((p, x, y, nf));
                at += len;
            }
            0xF8 => {
                let len = u16_at(at)?;
                let body = data
                    .get(at + 2..at + len)
                    .ok_or("ends inside an LSE segment")?;
                match body.first() {
                    Some(1) if body.len() == 11 => {
                        for (i, v) in preset.iter_mut().enumerate() {
                            *v = i32::from(u16::from_be_bytes([body[1 + 2 * i], body[2 + 2 * i]]));
                        }
                    }
                    Some(id) => {
                        return Err(DecodeError::Unsupported(format!(
                            "LSE segment of type {id} (mapping tables, or oversize images) is not supported"
                        )));
                    }
                    None => return Err("empty LSE segment".into()),
                }
                at += len;
            }
            0xDA => {
                let (p, width, height, nf) = frame.ok_or("a scan before the frame header")?;
                let len = u16_at(at)?;
                let h = data
                    .get(at + 2..at + len)
                    .ok_or("ends inside a scan header")?;
                let ns = usize::from(*h.first().ok_or("empty scan header")?);
                if ns == 0 || h.len() != 1 + 2 * ns + 3 {
                    return Err(format!("scan header of {ns} components in {len} bytes").into());
                }
                let (near, ilv, pt) = (h[1 + 2 * ns], h[2 + 2 * ns], h[3 + 2 * ns]);
                if ns != 1 {
                    return Err(DecodeError::Unsupported(format!(
                        "{ns} components interleaved in one scan (ILV {ilv}) are not supported"
                    )));
                }
                if pt & 0x0F != 0 {
                    return Err(DecodeError::Unsupported(format!(
                        "point transform {} is not supported",
                        pt & 0x0F
                    )));
                }
                if scans >= nf {
                    return Err(format!("more scans than the frame's {nf} components").into());
                }
                let params = Params::new(p, i32::from(near), preset)?;
                at += len;
                // The scan's data end at the next marker but a restart marker: FF followed by
                // a byte >= 0x80, not D0..D7.
                let end = (at..data.len().saturating_sub(1))
                    .find(|&i| {
                        data[i] == 0xFF
                            && data[i + 1] >= 0x80
                            && !(0xD0..=0xD7).contains(&data[i + 1])
                    })
                    .unwrap_or(data.len());
                Scan::new(&params).decode(&data[at..end], width, height, restart, &mut samples)?;
                scans += 1;
                at = end;
            }
            // Restart interval, in lines (T.87 C.2.5: Ri of 2, 3 or 4 bytes).
            0xDD => {
                let len = u16_at(at)?;
                let body = data
                    .get(at + 2..at + len)
                    .filter(|b| (2..=4).contains(&b.len()));
                let body = body.ok_or("a restart interval segment of the wrong length")?;
                restart = body.iter().fold(0usize, |r, &b| (r << 8) | usize::from(b));
                at += len;
            }
            // APPn, COM and other segments with a length: skipped.
            0xE0..=0xEF | 0xFE => {
                at += u16_at(at)?;
            }
            other => return Err(format!("marker FF{other:02X} is not JPEG-LS").into()),
        }
    }
    let (precision, width, height, components) = frame.ok_or("no frame header")?;
    if scans != components || samples.len() != width * height * components {
        return Err(format!("{scans} scans for {components} components").into());
    }
    Ok(Image {
        width,
        height,
        components,
        precision,
        samples,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_thresholds_are_the_standards() {
        // T.87, C.2.4.1.1.2, Table C.3: 8 bits 3, 7, 21; 12 bits 18, 67, 276; 16 bits 18,
        // 67, 276 (MAXVAL capped at 4095 for the factor).
        for (p, t) in [(8, [3, 7, 21]), (12, [18, 67, 276]), (16, [18, 67, 276])] {
            let q = Params::new(p, 0, [0; 5]).unwrap_or_else(|e| panic!("{e}"));
            assert_eq!([q.t1, q.t2, q.t3], t, "{p} bits");
            assert_eq!(q.reset, 64);
        }
        // Found by a review (a bug in the code): below MAXVAL 128 the NEAR terms are inside
        // the minimum. MAXVAL 63, NEAR 1: 3, 6, 12 (T.87 C.2.4.1.1.1, as CharLS computes).
        let q = Params::new(6, 1, [0; 5]).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!([q.t1, q.t2, q.t3], [3, 6, 12]);
        // 8 bits, NEAR 3: RANGE = (255 + 6) / 7 + 1 = 38.
        let q = Params::new(8, 3, [0; 5]).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!((q.range, q.qbpp, q.limit), (38, 6, 32));
        assert_eq!([q.t1, q.t2, q.t3], [12, 22, 42]);
    }

    #[test]
    fn bits_skip_the_zero_stuffed_after_ff() {
        // FF 7F: eight ones, then seven ones (the stuffed zero bit dropped).
        let mut b = Bits::new(&[0xFF, 0x7F, 0x80]);
        assert_eq!(b.value(8), 0xFF);
        assert_eq!(b.value(7), 0x7F);
        assert!(b.bit());
        // FF D9 (a marker) ends the data: zeros from there on.
        let mut b = Bits::new(&[0xA5, 0xFF, 0xD9]);
        assert_eq!(b.value(8), 0xA5);
        assert_eq!(b.value(8), 0xFF);
        assert_eq!(b.value(16), 0);
    }

    #[test]
    fn bad_streams_are_errors_not_panics() {
        let soi = [0xFF, 0xD8];
        for (data, needle, unsupported) in [
            (&[0u8, 1][..], "start of image", false),
            (&soi[..], "expected a marker", false),
            (
                &[
                    0xFF, 0xD8, 0xFF, 0xF7, 0x00, 0x0B, 1, 0, 1, 0, 1, 1, 1, 0x11, 0,
                ][..],
                "1 bits",
                false,
            ),
            (
                &[0xFF, 0xD8, 0xFF, 0xDA, 0x00, 0x08, 1, 1, 0, 0, 0, 0][..],
                "before the frame",
                false,
            ),
            (
                &[0xFF, 0xD8, 0xFF, 0xC4, 0x00, 0x02][..],
                "not JPEG-LS",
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
        // Declaring more samples than the caller allows.
        let big = [
            0xFF, 0xD8, 0xFF, 0xF7, 0x00, 0x0B, 8, 0x10, 0, 0x10, 0, 1, 1, 0x11, 0,
        ];
        assert!(
            decode(&big, 1000)
                .expect_err("too big")
                .to_string()
                .contains("more than the 1000")
        );
    }
}
