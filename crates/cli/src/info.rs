//! `firsthit info`.

use crate::args::InfoArgs;
use anyhow::Result;
use firsthit_core::{Sample, Volume, with_volume};

/// Value statistics of a volume's finite samples: range, mean and exact percentiles; NaN and
/// infinite samples are counted apart (None: no finite sample).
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

/// The percentiles `info` shows.
const PERCENTS: [f64; 5] = [1.0, 5.0, 50.0, 95.0, 99.0];

fn values<T: Sample>(v: &Volume<T>) -> Values {
    let finite = || {
        v.samples()
            .iter()
            .map(|s| f64::from(s.to_f32()))
            .filter(|x| x.is_finite())
    };
    let (mut lo, mut hi, mut sum, mut n) = (f64::INFINITY, f64::NEG_INFINITY, 0.0, 0u64);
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
            sum += x;
            n += 1;
        }
    }
    if n == 0 {
        return Values {
            finite: None,
            nan,
            infinite,
        };
    }
    let percentiles = percentiles(finite, (lo, hi), n, &PERCENTS);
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

/// The `percents` of `n` values (all in `range`, inclusive) by the nearest-rank method: the
/// value of rank ceil(p/100 n), exactly. Each pass counts the values into 4096 bins of the
/// range still searched, keeping each bin's least and greatest value; the bin that holds the
/// rank is searched next, until it holds one value (whole numbers spanning fewer than 4096:
/// the first pass; floats: a few more). The range's ends are values in different bins, so
/// each pass drops one at least and the search ends; values spread over every binary order
/// of f32 shed about a dozen orders a pass, and after 32 passes the values left in each range
/// are sorted instead.
fn percentiles<I: Iterator<Item = f64>>(
    values: impl Fn() -> I,
    range: (f64, f64),
    n: u64,
    percents: &[f64],
) -> Vec<(f64, f64)> {
    const BINS: usize = 4096;
    #[derive(Clone, Copy)]
    struct Bin {
        count: u64,
        min: f64,
        max: f64,
    }
    struct Search {
        lo: f64,
        hi: f64,
        /// 1-based, among the values in lo..=hi.
        rank: u64,
        found: Option<f64>,
    }
    let mut searches: Vec<Search> = percents
        .iter()
        .map(|p| Search {
            lo: range.0,
            hi: range.1,
            rank: ((p / 100.0 * n as f64).ceil() as u64).clamp(1, n),
            found: None,
        })
        .collect();
    const PASSES: usize = 32;
    for pass in 0.. {
        let pending: Vec<usize> = (0..searches.len())
            .filter(|&i| searches[i].found.is_none())
            .collect();
        if pending.is_empty() {
            break;
        }
        if pass == PASSES {
            for &i in &pending {
                let q = &mut searches[i];
                let mut left: Vec<f64> = values().filter(|x| (q.lo..=q.hi).contains(x)).collect();
                left.sort_by(f64::total_cmp);
                q.found = left.get(q.rank as usize - 1).copied();
            }
            break;
        }
        let empty = Bin {
            count: 0,
            min: f64::INFINITY,
            max: f64::NEG_INFINITY,
        };
        let mut bins = vec![vec![empty; BINS]; pending.len()];
        for x in values() {
            for (bins, &i) in bins.iter_mut().zip(&pending) {
                let q = &searches[i];
                if x < q.lo || x > q.hi {
                    continue;
                }
                let width = (q.hi - q.lo) / BINS as f64;
                // (A width that underflows to 0 puts every value in the first bin: the
                // search then ends by sorting.)
                let b = if width > 0.0 {
                    (((x - q.lo) / width) as usize).min(BINS - 1)
                } else {
                    0
                };
                let bin = &mut bins[b];
                bin.count += 1;
                bin.min = bin.min.min(x);
                bin.max = bin.max.max(x);
            }
        }
        for (bins, &i) in bins.iter().zip(&pending) {
            let q = &mut searches[i];
            let mut seen = 0;
            for bin in bins {
                if seen + bin.count >= q.rank {
                    // The bin index grows with the value, so the values in min..=max are
                    // exactly this bin's.
                    if bin.min == bin.max {
                        q.found = Some(bin.min);
                    } else {
                        (q.lo, q.hi, q.rank) = (bin.min, bin.max, q.rank - seen);
                    }
                    break;
                }
                seen += bin.count;
            }
        }
    }
    percents
        .iter()
        .zip(&searches)
        .map(|(&p, q)| (p, q.found.unwrap_or(q.lo)))
        .collect()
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
    let options = args.raw.options()?;
    // Read first: a bad table is said before a long load (found by a review).
    let table = match &args.label_names {
        Some(path) => Some(crate::labels::Table::read(path)?),
        None => None,
    };
    let loaded = crate::load::load(&args.input, &options)?;
    let v = &loaded.volume;
    let info = &loaded.info;
    let stats = with_volume!(v, vol => values(vol));
    let name = |l: i64| table.as_ref().and_then(|t| t.of(l)).map(|e| e.1.as_str());
    let labels = if args.labels { Some(labels(v)) } else { None };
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
            "frames": info.frames,
            "frame": options.frame,
            "spacing_mm": spacing.to_array(),
            "voxel_to_world_lps": rows,
            "affine_source": info.affine_source,
            "space": info.space.name(),
            "file_type": info.file_type.name(),
            "sample_type": v.sample_type().name(),
            "values": stats.finite.as_ref().map(|f| serde_json::json!({
                "min": f.min,
                "max": f.max,
                "mean": f.mean,
                "percentiles": f.percentiles.iter().map(|(p, x)| serde_json::json!({"percent": p, "value": x})).collect::<Vec<_>>(),
            })),
            "window": info.window.map(|(c, w)| serde_json::json!({"center": c, "width": w})),
            "nan_samples": stats.nan,
            "infinite_samples": stats.infinite,
            "warnings": info.warnings,
        });
        let mut json = json;
        match &labels {
            Some(Ok((list, rounded))) => {
                json["labels_rounded_by"] = serde_json::json!(rounded);
                json["labels"] = list
                    .iter()
                    .map(|(l, n)| serde_json::json!({"label": l, "name": name(*l), "voxels": n}))
                    .collect();
            }
            Some(Err(why)) => json["labels_refused"] = serde_json::json!(why),
            None => {}
        }
        say!("{}", serde_json::to_string_pretty(&json)?);
        return crate::print_out(&text);
    }
    let d = v.dims();
    say!("file          {}", args.input.display());
    say!("format        {}", info.format);
    say!("dimensions    {} x {} x {}", d[0], d[1], d[2]);
    if info.frames > 1 {
        say!(
            "frames        {} (frame {} described; --frame N, 0 first, for another)",
            info.frames,
            options.frame
        );
    }
    say!(
        "spacing       {} x {} x {} mm",
        short(spacing.x),
        short(spacing.y),
        short(spacing.z)
    );
    if let Some((c, w)) = info.window {
        say!("window        {c},{w} (the file's WindowCenter,WindowWidth; slice's default)");
    }
    say!(
        "sample type   {} in the file, {} in memory",
        info.file_type.name(),
        v.sample_type().name()
    );
    let space = match info.space {
        firsthit_io::Space::Scanner => String::new(),
        firsthit_io::Space::Unknown => ", orientation unknown".to_string(),
        other => format!(", {} space", other.name()),
    };
    say!(
        "affine        from {} (voxel index to LPS mm{space})",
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
                .map(|(p, x)| format!("p{p}: {}", brief(*x)))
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
    match &labels {
        Some(Ok((list, rounded))) => {
            say!(
                "labels        {} (label: voxels; `render --label N` draws label N)",
                list.len()
            );
            if *rounded > 0.0 {
                say!(
                    "              the values rounded to whole numbers, by up to {rounded}, as render --label rounds them"
                );
            }
            let items: Vec<String> = list
                .iter()
                .map(|(l, n)| match name(*l) {
                    Some(name) => format!("{l} {name}: {n}"),
                    None => format!("{l}: {n}"),
                })
                .collect();
            let mut line = String::new();
            for item in items {
                if !line.is_empty() && line.len() + item.len() + 2 > 76 {
                    say!("              {line}");
                    line.clear();
                }
                if !line.is_empty() {
                    line.push_str(", ");
                }
                line.push_str(&item);
            }
            if !line.is_empty() {
                say!("              {line}");
            }
        }
        Some(Err(why)) => say!("labels        none: {why}"),
        None => {}
    }
    for w in &info.warnings {
        say!("warning       {w}");
    }
    crate::print_out(&text)
}

/// The most distinct values [`labels`] lists.
const MAX_LABELS: usize = 65536;

/// The volume's values as labels, ascending, each with the voxels that hold it, a float
/// map's values rounded as `render --label` rounds them (halves to even), and by how much
/// at most; or why it is no label map: a value that is not finite, beyond the labels
/// `render --label` takes, or more than [`MAX_LABELS`] of them.
fn labels(v: &firsthit_core::AnyVolume) -> Result<(Vec<(i64, u64)>, f32), String> {
    use firsthit_core::AnyVolume;
    use rayon::prelude::*;
    // Integer samples counted in an array of every value their type holds (found by a
    // review: a map per voxel took 7 s for a 512 x 512 x 300 CT), in parallel.
    fn dense<T: Copy + Send + Sync>(
        samples: &[T],
        slots: usize,
        index: impl Fn(T) -> usize + Sync,
        offset: i64,
    ) -> Vec<(i64, u64)> {
        let counts = samples
            .par_chunks(1 << 16)
            .fold(
                || vec![0u64; slots],
                |mut c, chunk| {
                    for &s in chunk {
                        c[index(s)] += 1;
                    }
                    c
                },
            )
            .reduce(
                || vec![0u64; slots],
                |mut a, b| {
                    a.iter_mut().zip(b).for_each(|(x, y)| *x += y);
                    a
                },
            );
        counts
            .into_iter()
            .enumerate()
            .filter(|&(_, n)| n > 0)
            .map(|(i, n)| (i as i64 - offset, n))
            .collect()
    }
    let counted = match v {
        AnyVolume::U8(v) => dense(v.samples(), 256, usize::from, 0),
        AnyVolume::U16(v) => dense(v.samples(), 65536, usize::from, 0),
        AnyVolume::I16(v) => dense(
            v.samples(),
            65536,
            |s| (i32::from(s) + 32768) as usize,
            32768,
        ),
        AnyVolume::F32(v) => {
            let limit = crate::labels::MAX_LABEL as f32;
            let mut counts = std::collections::BTreeMap::<i64, u64>::new();
            let mut rounded = 0.0f32;
            for &x in v.samples() {
                if !x.is_finite() {
                    return Err(format!("it holds {x}, which is no label"));
                }
                // Found by a review: a map render --label takes, rounding it, was refused.
                let r = x.round_ties_even();
                rounded = rounded.max((x - r).abs());
                let x = r;
                // Found by a review: 1e19 was counted as i64::MAX, and above 2^24 an f32
                // no longer holds every whole number (an i32 map's 20000001 read as 2e7).
                if x.abs() > limit {
                    return Err(format!(
                        "it holds {x}, beyond the labels taken, -{limit}..={limit} (which single precision holds exactly)"
                    ));
                }
                *counts.entry(x as i64).or_default() += 1;
                if counts.len() > MAX_LABELS {
                    return Err(format!("it holds more than {MAX_LABELS} values"));
                }
            }
            return Ok((counts.into_iter().collect(), rounded));
        }
    };
    Ok((counted, 0.0))
}

/// `x` with `decimals` decimals, or in exponent form beyond 1e15 (where the digits would run
/// to hundreds: samples of 3e38, an origin of 1e300) and where the decimals would show a
/// value that is not zero as zero.
fn fixed(x: f64, decimals: usize) -> String {
    // A zero without its sign: affines printed -0.0000 (found by a review).
    let x = if x == 0.0 { 0.0 } else { x };
    let shown_as_zero = x != 0.0 && x.abs() < 0.5 * 10f64.powi(-(decimals as i32));
    if x.abs() >= 1e15 || shown_as_zero {
        format!("{x:.4e}")
    } else {
        format!("{x:.decimals$}")
    }
}

/// `x` as short as it reads back (`-1024`, `0.5`; a sample, which is an f32, as an f32:
/// `1052.7413`, not `1052.7413330078125`); in exponent form, to five digits, beyond 1e15 and
/// below 1e-4.
fn brief(x: f64) -> String {
    if x != 0.0 && !(1e-4..1e15).contains(&x.abs()) {
        format!("{x:.4e}")
    } else if f64::from(x as f32) == x {
        format!("{}", x as f32)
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

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// The nearest-rank percentile of `values` by sorting them.
    fn by_sorting(values: &[f64], p: f64) -> f64 {
        let mut v = values.to_vec();
        v.sort_by(f64::total_cmp);
        let rank = ((p / 100.0 * v.len() as f64).ceil() as usize).clamp(1, v.len());
        v[rank - 1]
    }

    fn check(values: &[f64]) {
        let lo = values.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let found = percentiles(
            || values.iter().copied(),
            (lo, hi),
            values.len() as u64,
            &PERCENTS,
        );
        for (p, x) in found {
            assert_eq!(x, by_sorting(values, p), "p{p} of {} values", values.len());
        }
    }

    #[test]
    fn fixed_shows_a_negative_zero_as_zero_and_tiny_values_in_exponent_form() {
        assert_eq!(fixed(-0.0, 4), "0.0000");
        assert_eq!(fixed(-1.5, 4), "-1.5000");
        assert_eq!(fixed(-1e-9, 4), "-1.0000e-9");
    }

    #[test]
    fn percentiles_of_constant_and_two_valued_volumes_are_their_values() {
        // Once the bins' centres: 0.5 for a volume of zeros, 0.1 for half 0, half 1000.
        check(&[0.0; 1000]);
        check(&[-1000.0; 7]);
        let half: Vec<f64> = (0..1000)
            .map(|i| if i < 500 { 0.0 } else { 1000.0 })
            .collect();
        check(&half);
        check(&[-1000.0, 1810.0]);
    }

    /// Every power of two an f32 holds, and their negatives: each pass sheds only a dozen
    /// binary orders (a search of 20 passes once gave 1.4e-45 for 5.6e-45).
    #[test]
    fn percentiles_of_values_over_every_order_of_f32_are_exact() {
        let powers: Vec<f64> = (-149..=127).map(|e| 2f64.powi(e)).collect();
        check(&powers);
        let both: Vec<f64> = powers.iter().flat_map(|&p| [p, -p]).collect();
        check(&both);
        // A range whose bins are narrower than an f64 can tell apart.
        check(&[5e-324, 1e-323, 1.5e-323, 5e-324]);
    }

    proptest! {
        #![proptest_config(firsthit_verify::config(500))]
        /// Floats spread over many magnitudes and clustered in a few (air at -1000 beside
        /// fine-grained tissue), whole numbers wider than the bins: exact every time.
        #[test]
        fn percentiles_equal_those_of_the_sorted_values(
            spread in prop::collection::vec(-1e6f64..1e6, 1..300),
            cluster in prop::collection::vec(-1000.0f64..-999.999, 0..300),
            whole in prop::collection::vec(-40000i32..40000, 0..300),
        ) {
            let mut values = spread;
            values.extend(cluster);
            values.extend(whole.iter().map(|&w| f64::from(w)));
            check(&values);
        }
    }
}

#[cfg(test)]
mod label_tests {
    #![allow(clippy::unwrap_used)]
    use super::labels;
    use firsthit_core::{AnyVolume, Volume, glam::DAffine3};

    fn f32s(values: &[f32]) -> AnyVolume {
        Volume::new([values.len(), 1, 1], values.to_vec(), DAffine3::IDENTITY)
            .unwrap()
            .into()
    }

    #[test]
    fn labels_are_counted_per_value_and_maps_they_cannot_be_refused() {
        let i16s: AnyVolume = Volume::new(
            [5, 1, 1],
            vec![-3i16, 7, 7, -32768, 32767],
            DAffine3::IDENTITY,
        )
        .unwrap()
        .into();
        assert_eq!(
            labels(&i16s).unwrap(),
            (vec![(-32768, 1), (-3, 1), (7, 2), (32767, 1)], 0.0)
        );
        assert_eq!(
            labels(&f32s(&[2.0, 0.0, 2.0])).unwrap(),
            (vec![(0, 1), (2, 2)], 0.0)
        );
        // Rounded as render --label rounds them, halves to even, and by how much said.
        assert_eq!(
            labels(&f32s(&[2.5, 3.5, 17.25, -0.5])).unwrap(),
            (vec![(0, 1), (2, 1), (4, 1), (17, 1)], 0.5)
        );
        // Found by a review: 1e19 was counted as i64::MAX; 20000001 is no f32.
        for (values, needle) in [
            (
                vec![1e19, 0.0],
                "it holds 10000000000000000000, beyond the labels taken",
            ),
            (vec![16777218.0], "beyond the labels taken"),
            (vec![f32::NAN], "it holds NaN, which is no label"),
            (vec![f32::INFINITY], "it holds inf"),
        ] {
            let e = labels(&f32s(&values)).unwrap_err();
            assert!(e.contains(needle), "{values:?}: {e}");
        }
    }
}
