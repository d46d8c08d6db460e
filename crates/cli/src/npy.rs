//! A writer for NumPy's `.npy` format (version 1.0), little-endian `f32`, C order.
//!
//! The format is a magic string, a header dictionary padded to a multiple of 64 bytes, and
//! the raw array; 30 lines do not justify a dependency.

use std::io::{self, Write};

/// Writes a 2-D `f32` array of `rows x cols` values, row-major.
pub fn write_f32_2d(mut out: impl Write, rows: usize, cols: usize, data: &[f32]) -> io::Result<()> {
    assert_eq!(data.len(), rows * cols, "array shape and data disagree");
    let mut header =
        format!("{{'descr': '<f4', 'fortran_order': False, 'shape': ({rows}, {cols}), }}");
    // magic (6) + version (2) + header length (2) + header, padded with spaces, ending in '\n'.
    let unpadded = 10 + header.len() + 1;
    header.push_str(&" ".repeat(unpadded.next_multiple_of(64) - unpadded));
    header.push('\n');
    out.write_all(b"\x93NUMPY\x01\x00")?;
    let len = u16::try_from(header.len()).map_err(io::Error::other)?;
    out.write_all(&len.to_le_bytes())?;
    out.write_all(header.as_bytes())?;
    let mut bytes = Vec::with_capacity(data.len() * 4);
    for v in data {
        bytes.extend_from_slice(&v.to_le_bytes());
    }
    out.write_all(&bytes)?;
    out.flush()
}

/// Reads a 2-D little-endian `f32` array in C order, as [`write_f32_2d`] writes it (and
/// NumPy, for such an array): `(rows, cols, data)`. The error says what is wrong.
pub fn read_f32_2d(bytes: &[u8]) -> Result<(usize, usize, Vec<f32>), String> {
    if bytes.len() < 10 || &bytes[..6] != b"\x93NUMPY" {
        return Err("is not a .npy file (no \\x93NUMPY magic)".into());
    }
    let (major, header_at) = (bytes[6], 10usize);
    let len = match major {
        1 => usize::from(u16::from_le_bytes([bytes[8], bytes[9]])),
        other => return Err(format!("is .npy version {other}.x; version 1.0 is read")),
    };
    let header = bytes
        .get(header_at..header_at + len)
        .and_then(|h| std::str::from_utf8(h).ok())
        .ok_or("has a truncated or non-text header")?;
    // NumPy writes `{'descr': '<f4', ...}`, others without the spaces (or with more, or
    // with double quotes): the keys are looked for in the header without its white space.
    let compact: String = header
        .chars()
        .filter(|c| !c.is_whitespace())
        .map(|c| if c == '"' { '\'' } else { c })
        .collect();
    if !compact.contains("'descr':'<f4'") {
        // Its descr alone, not the whole header with its padding and newline (found by a
        // review).
        let descr = compact
            .split("'descr':")
            .nth(1)
            .and_then(|d| d.split(',').next())
            .unwrap_or("none");
        return Err(format!(
            "holds samples of type {descr}; little-endian f32 ('<f4') is read"
        ));
    }
    if compact.contains("'fortran_order':True") {
        return Err("is in Fortran order; C order is read".into());
    }
    let shape = compact
        .split("'shape':(")
        .nth(1)
        .and_then(|s| s.split(')').next())
        .ok_or("has no shape")?;
    let dims: Vec<usize> = shape
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|s| {
            s.parse::<usize>()
                .map_err(|_| format!("has shape ({shape})"))
        })
        .collect::<Result<_, _>>()?;
    let [rows, cols] = dims[..] else {
        return Err(format!("has shape ({shape}); a 2-D array is read"));
    };
    if rows == 0 || cols == 0 {
        return Err(format!("has shape ({shape}): no pixels"));
    }
    let body = &bytes[header_at + len..];
    let n = rows
        .checked_mul(cols)
        .filter(|&n| n.checked_mul(4) == Some(body.len()))
        .ok_or_else(|| format!("has shape ({shape}) but {} bytes of data", body.len()))?;
    let data = body
        .chunks_exact(4)
        .take(n)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect();
    Ok((rows, cols, data))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_is_aligned_and_data_follows() {
        let mut buf = Vec::new();
        write_f32_2d(&mut buf, 2, 3, &[0.0, 1.0, 2.0, 3.0, 4.0, f32::INFINITY]).unwrap();
        assert_eq!(&buf[..8], b"\x93NUMPY\x01\x00");
        let hlen = u16::from_le_bytes([buf[8], buf[9]]) as usize;
        assert_eq!((10 + hlen) % 64, 0);
        let header = std::str::from_utf8(&buf[10..10 + hlen]).unwrap();
        assert!(header.starts_with("{'descr': '<f4', 'fortran_order': False, 'shape': (2, 3), }"));
        assert!(header.ends_with('\n'));
        assert_eq!(buf.len(), 10 + hlen + 24);
        assert_eq!(&buf[buf.len() - 4..], &f32::INFINITY.to_le_bytes());
        let (r, c, d) = read_f32_2d(&buf).unwrap();
        assert_eq!((r, c), (2, 3));
        assert_eq!(d, [0.0, 1.0, 2.0, 3.0, 4.0, f32::INFINITY]);
        // The same array with the header written without spaces and with double quotes.
        let terse = "{\"descr\":\"<f4\",\"fortran_order\":False,\"shape\":(2,3)}";
        let mut other = b"\x93NUMPY\x01\x00".to_vec();
        other.extend((terse.len() as u16).to_le_bytes());
        other.extend(terse.as_bytes());
        other.extend(&buf[10 + hlen..]);
        assert_eq!(read_f32_2d(&other).unwrap(), (r, c, d));
        assert!(read_f32_2d(&buf[..buf.len() - 1]).is_err());
        assert!(read_f32_2d(b"not numpy").is_err());
        // Another dtype: named by its descr alone, on one line.
        let f8 = "{'descr': '<f8', 'fortran_order': False, 'shape': (2, 3), }          \n";
        let mut wide = b"\x93NUMPY\x01\x00".to_vec();
        wide.extend((f8.len() as u16).to_le_bytes());
        wide.extend(f8.as_bytes());
        wide.extend([0u8; 48]);
        assert_eq!(
            read_f32_2d(&wide),
            Err("holds samples of type '<f8'; little-endian f32 ('<f4') is read".to_string())
        );
    }
}
