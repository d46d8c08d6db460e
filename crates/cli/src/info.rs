//! `firsthit info`.

use crate::args::InfoArgs;
use anyhow::Result;
use firsthit_core::{Sample, Volume, with_volume};

/// Value statistics of a volume's finite samples: range, mean and percentiles from a
/// 4096-bin histogram; NaN and infinite samples are counted apart (None: no finite sample).
struct Values {
    finite: Option<Finite>,
    nan: u64,
    infinite: u64,
}

struct Finite {
    min: f64,
    max: f64,
    mean: f64,
    /// (percent, value) pairs.
    percentiles: Vec<(f64, f64)>,
}

fn values<T: Sample>(v: &Volume<T>) -> Values {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    let (mut nan, mut infinite) = (0u64, 0u64);
    for s in v.samples() {
        let x = f64::from(s.to_f32());
        if x.is_nan() {
            nan += 1;
        } else if x.is_infinite() {
            infinite += 1;
        } else {
            lo = lo.min(x);
            hi = hi.max(x);
        }
    }
    if lo > hi {
        return Values {
            finite: None,
            nan,
            infinite,
        };
    }
    const BINS: usize = 4096;
    let mut hist = vec![0u64; BINS];
    let width = if hi > lo {
        (hi - lo) / BINS as f64
    } else {
        1.0
    };
    let mut sum = 0.0;
    let mut n = 0u64;
    for s in v.samples() {
        let x = f64::from(s.to_f32());
        if !x.is_finite() {
            continue;
        }
        sum += x;
        n += 1;
        hist[(((x - lo) / width) as usize).min(BINS - 1)] += 1;
    }
    let percentiles = [1.0, 5.0, 50.0, 95.0, 99.0]
        .iter()
        .map(|&p| {
            let target = (p / 100.0 * n as f64).ceil() as u64;
            let mut seen = 0;
            let bin = hist.iter().position(|&c| {
                seen += c;
                seen >= target.max(1)
            });
            (p, lo + (bin.unwrap_or(BINS - 1) as f64 + 0.5) * width)
        })
        .collect();
    Values {
        finite: Some(Finite {
            min: lo,
            max: hi,
            mean: sum / n as f64,
            percentiles,
        }),
        nan,
        infinite,
    }
}

pub fn run(args: &InfoArgs) -> Result<()> {
    // The description is written whole at the end, its failure (a closed pipe) an error.
    let mut text = String::new();
    macro_rules! say {
        ($($arg:tt)*) => {{
            text.push_str(&format!($($arg)*));
            text.push('\n');
        }};
    }
    let loaded = crate::load::load(&args.input, &args.raw.options()?)?;
    let v = &loaded.volume;
    let info = &loaded.info;
    let stats = with_volume!(v, vol => values(vol));
    let spacing = with_volume!(v, vol => vol.spacing());
    let a = info.voxel_to_world;
    let rows: Vec<[f64; 4]> = (0..3)
        .map(|r| {
            [
                a.matrix3.x_axis[r],
                a.matrix3.y_axis[r],
                a.matrix3.z_axis[r],
                a.translation[r],
            ]
        })
        .collect();
    if args.json {
        let json = serde_json::json!({
            "path": args.input.display().to_string(),
            "format": info.format,
            "dims": v.dims(),
            "spacing_mm": spacing.to_array(),
            "voxel_to_world_lps": rows,
            "affine_source": info.affine_source,
            "file_type": info.file_type.name(),
            "sample_type": v.sample_type().name(),
            "values": stats.finite.as_ref().map(|f| serde_json::json!({
                "min": f.min,
                "max": f.max,
                "mean": f.mean,
                "percentiles": f.percentiles.iter().map(|(p, x)| serde_json::json!({"percent": p, "value": x})).collect::<Vec<_>>(),
            })),
            "nan_samples": stats.nan,
            "infinite_samples": stats.infinite,
            "warnings": info.warnings,
        });
        say!("{}", serde_json::to_string_pretty(&json)?);
        return crate::print_out(&text);
    }
    let d = v.dims();
    say!("file          {}", args.input.display());
    say!("format        {}", info.format);
    say!("dimensions    {} x {} x {}", d[0], d[1], d[2]);
    say!(
        "spacing       {} x {} x {} mm",
        short(spacing.x),
        short(spacing.y),
        short(spacing.z)
    );
    say!(
        "sample type   {} in the file, {} in memory",
        info.file_type.name(),
        v.sample_type().name()
    );
    say!(
        "affine        from {} (voxel index to LPS mm)",
        info.affine_source
    );
    for r in &rows {
        say!(
            "              [{:>10} {:>10} {:>10} | {:>10}]",
            fixed(r[0], 4),
            fixed(r[1], 4),
            fixed(r[2], 4),
            fixed(r[3], 3)
        );
    }
    match &stats.finite {
        Some(f) => {
            say!(
                "values        {} .. {}, mean {}",
                brief(f.min),
                brief(f.max),
                fixed(f.mean, 2)
            );
            let p: Vec<String> = f
                .percentiles
                .iter()
                .map(|(p, x)| format!("p{p}: {}", fixed(*x, 1)))
                .collect();
            say!("percentiles   {}", p.join(", "));
        }
        None => say!("values        none finite"),
    }
    if stats.nan > 0 || stats.infinite > 0 {
        say!(
            "not finite    {} NaN and {} infinite of {} samples",
            stats.nan,
            stats.infinite,
            d.iter().product::<usize>()
        );
    }
    for w in &info.warnings {
        say!("warning       {w}");
    }
    crate::print_out(&text)
}

/// `x` with `decimals` decimals, or in exponent form beyond 1e15 (where the digits would run
/// to hundreds: samples of 3e38, an origin of 1e300) and where the decimals would show a
/// value that is not zero as zero.
fn fixed(x: f64, decimals: usize) -> String {
    let shown_as_zero = x != 0.0 && x.abs() < 0.5 * 10f64.powi(-(decimals as i32));
    if x.abs() >= 1e15 || shown_as_zero {
        format!("{x:.4e}")
    } else {
        format!("{x:.decimals$}")
    }
}

/// `x` as short as it reads back (`-1024`, `0.5`); in exponent form, to five digits, beyond
/// 1e15 and below 1e-4.
fn brief(x: f64) -> String {
    if x != 0.0 && !(1e-4..1e15).contains(&x.abs()) {
        format!("{x:.4e}")
    } else {
        format!("{x}")
    }
}

/// A spacing for people: four decimals, or in exponent form where those would show nothing
/// (or too much).
fn short(x: f64) -> String {
    if x != 0.0 && !(1e-3..1e6).contains(&x.abs()) {
        format!("{x:.4e}")
    } else {
        format!("{x:.4}")
    }
}
