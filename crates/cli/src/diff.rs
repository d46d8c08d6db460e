//! `firsthit diff`: the depth error map between two renderings (the paper's figure 4).

use crate::args::DiffArgs;
use crate::npy::read_f32_2d;
use anyhow::{Context, Result, anyhow};
use firsthit_core::MAX_PIXELS;
use std::path::Path;

/// The largest depth map `render --depth` writes: a version-1 header (at most 10 + 65535
/// bytes) and an f32 per pixel of the largest image.
const MAX_NPY_BYTES: u64 = 10 + 65_535 + 4 * MAX_PIXELS;

fn read(path: &Path) -> Result<(usize, usize, Vec<f32>)> {
    let what = format!("a depth map of at most {MAX_PIXELS} pixels");
    let bytes = crate::load::read_small_file(path, MAX_NPY_BYTES, &what)?;
    let (rows, cols, depth) =
        read_f32_2d(&bytes).map_err(|e| anyhow!("{}: {e}", path.display()))?;
    // What render --depth writes: distances from the eye, +inf where nothing was hit.
    if let Some(i) = depth.iter().position(|d| d.is_nan() || *d < 0.0) {
        return Err(anyhow!(
            "{}: {} at row {}, column {}: a depth map holds distances >= 0 (+inf where nothing was hit)",
            path.display(),
            depth[i],
            i / cols.max(1),
            i % cols.max(1)
        ));
    }
    Ok((rows, cols, depth))
}

/// Black through red and yellow to white as `t` goes from 0 to 1.
fn heat(t: f32) -> [u8; 3] {
    let t = t.clamp(0.0, 1.0) * 3.0;
    let c = |x: f32| (x.clamp(0.0, 1.0) * 255.0).round() as u8;
    [c(t), c(t - 1.0), c(t - 2.0)]
}

pub fn run(args: &DiffArgs) -> Result<()> {
    crate::render::check_output("-o", &args.output, crate::render::Written::Png)?;
    if let Some(s) = args.scale {
        if !(s.is_finite() && s > 0.0) {
            return Err(crate::args::usage(format!(
                "--scale {s}: must be a positive number of mm"
            )));
        }
    }
    let (ra, ca, a) = read(&args.a)?;
    let (rb, cb, b) = read(&args.b)?;
    if (ra, ca) != (rb, cb) {
        return Err(anyhow!(
            "{} is {ca}x{ra} but {} is {cb}x{rb}: render both with the same --size",
            args.a.display(),
            args.b.display()
        ));
    }
    // Depths are finite and >= 0 (or +inf): their differences fit in f32.
    let mut sorted = Vec::new();
    let mut only_one = 0usize;
    for (x, y) in a.iter().zip(&b) {
        match (x.is_finite(), y.is_finite()) {
            (true, true) => sorted.push((x - y).abs()),
            (false, false) => {}
            _ => only_one += 1,
        }
    }
    sorted.sort_unstable_by(f32::total_cmp);
    let at = |q: f64| {
        sorted
            .get(((sorted.len().saturating_sub(1)) as f64 * q).round() as usize)
            .copied()
            .unwrap_or(0.0)
    };
    let (median, p99, max) = (at(0.5), at(0.99), at(1.0));
    let scale = args.scale.unwrap_or(if max > 0.0 { max } else { 1.0 });
    let mut png = Vec::with_capacity(a.len() * 3);
    for (x, y) in a.iter().zip(&b) {
        png.extend(match (x.is_finite(), y.is_finite()) {
            (true, true) => heat((x - y).abs() / scale),
            (false, false) => [38, 40, 52],
            _ => [255, 0, 255],
        });
    }
    image::save_buffer(
        &args.output,
        &png,
        ca as u32,
        ra as u32,
        image::ExtendedColorType::Rgb8,
    )
    .with_context(|| format!("{}", args.output.display()))?;
    let out = args.output.display();
    crate::print_out(&if sorted.is_empty() {
        format!("no pixel hit in both, {only_one} in only one -> {out}\n")
    } else {
        format!(
            "{} pixels hit in both, {only_one} in only one; depth difference median {} mm, p99 {} mm, max {} mm (white: {} mm) -> {out}\n",
            sorted.len(),
            mm(median),
            mm(p99),
            mm(max),
            mm(scale)
        )
    })
}

/// A depth difference in mm to four significant digits (`1.113`, `0.0004217`), in exponent
/// form beyond 1e6 and below 1e-6.
fn mm(x: f32) -> String {
    let x = f64::from(x);
    if x == 0.0 {
        "0".to_string()
    } else if (1e-6..1e6).contains(&x.abs()) {
        let decimals = (3 - x.abs().log10().floor() as i32).max(0) as usize;
        format!("{x:.decimals$}")
    } else {
        format!("{x:.3e}")
    }
}

#[cfg(test)]
mod tests {
    use super::mm;

    #[test]
    fn differences_read_to_four_significant_digits() {
        assert_eq!(mm(0.0), "0");
        assert_eq!(mm(1.11349), "1.113");
        assert_eq!(mm(0.000421749), "0.0004217");
        assert_eq!(mm(152.26), "152.3");
        assert_eq!(mm(4321.7), "4322");
        assert_eq!(mm(3e-9), "3.000e-9");
        assert_eq!(mm(2.5e7), "2.500e7");
    }
}
