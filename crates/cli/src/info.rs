//! `firsthit info`.

use crate::args::InfoArgs;
use anyhow::Result;
use firsthit_core::{Sample, Volume, with_volume};

/// Value statistics of a volume: range, mean and percentiles from a 4096-bin histogram.
struct Values {
    min: f64,
    max: f64,
    mean: f64,
    /// (percent, value) pairs.
    percentiles: Vec<(f64, f64)>,
}

fn values<T: Sample>(v: &Volume<T>) -> Values {
    let (lo, hi) = v.value_range();
    let (lo, hi) = (f64::from(lo), f64::from(hi));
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
        if x.is_nan() {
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
        min: lo,
        max: hi,
        mean: if n > 0 { sum / n as f64 } else { f64::NAN },
        percentiles,
    }
}

pub fn run(args: &InfoArgs) -> Result<()> {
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
            "values": {
                "min": stats.min,
                "max": stats.max,
                "mean": stats.mean,
                "percentiles": stats.percentiles.iter().map(|(p, x)| serde_json::json!({"percent": p, "value": x})).collect::<Vec<_>>(),
            },
            "warnings": info.warnings,
        });
        println!("{}", serde_json::to_string_pretty(&json)?);
        return Ok(());
    }
    let d = v.dims();
    println!("file          {}", args.input.display());
    println!("format        {}", info.format);
    println!("dimensions    {} x {} x {}", d[0], d[1], d[2]);
    println!(
        "spacing       {:.4} x {:.4} x {:.4} mm",
        spacing.x, spacing.y, spacing.z
    );
    println!(
        "sample type   {} in the file, {} in memory",
        info.file_type.name(),
        v.sample_type().name()
    );
    println!(
        "affine        from {} (voxel index to LPS mm)",
        info.affine_source
    );
    for r in &rows {
        println!(
            "              [{:>10.4} {:>10.4} {:>10.4} | {:>10.3}]",
            r[0], r[1], r[2], r[3]
        );
    }
    println!(
        "values        {} .. {}, mean {:.2}",
        stats.min, stats.max, stats.mean
    );
    let p: Vec<String> = stats
        .percentiles
        .iter()
        .map(|(p, x)| format!("p{p}: {x:.1}"))
        .collect();
    println!("percentiles   {}", p.join(", "));
    for w in &info.warnings {
        println!("warning       {w}");
    }
    Ok(())
}
