//! `firsthit bench`: the paper's experiments (tables 1 and 2, figure 9) in one run.

use crate::args::{BenchArgs, usage};
use crate::plot::{Curve, log_plot};
use anyhow::{Context, Result};
use firsthit_core::{AnyVolume, Camera, IsoSet, glam::DVec3};
use firsthit_pipeline::experiments::{
    Bench, Measured, Row, SweepRow, ablation_text, fly_through_text, sweep_text, table2_text,
};
use firsthit_pipeline::{Choice, Optimisations, RendererKind, prepare};
use indicatif::{ProgressBar, ProgressStyle};
use std::fmt::Write as _;
use std::{fs, path::Path, time::Instant};

/// The outside view's field of view (as `render`'s default).
const FOV_OUTSIDE: f64 = 30.0;

pub fn run(args: &BenchArgs) -> Result<()> {
    if let Some(dir) = &args.replot {
        return replot(dir);
    }
    let (w, h) = args.size;
    let layout = firsthit_phantom::chest_layout();
    let demo = args.input.is_none();
    let options = args.raw.options()?;
    if demo {
        crate::render::no_file_options(&args.raw, "the demo")?;
        // Its experiments are frames of the whole phantom (found by a review: cropped, the
        // inside frame's eye lay outside what was kept, and nothing said so).
        if let Some(crop) = &options.crop {
            return Err(usage(format!(
                "--crop {}: the demo's experiments are fixed frames of the whole phantom; crop \
                 a volume file, with its inside frame given by --eye and --look-at",
                crop.text()
            )));
        }
    }
    // The inside frame and the fly-through: given, or the demo's aorta.
    if !demo && args.eye.is_none() && args.look_at.is_none() {
        let inside_only = [
            ("--path-to", args.path_to.is_some()),
            ("--up", args.up.is_some()),
            ("--fov", args.fov.is_some()),
            ("--inside-iso", !args.inside_iso.is_empty()),
            ("--frames", args.frames.is_some()),
        ];
        if let Some((flag, _)) = inside_only.iter().find(|(_, given)| *given) {
            return Err(usage(format!(
                "{flag} places the inside frames (table 2 and the fly-through): with a volume file they need --eye and --look-at"
            )));
        }
    }
    // What a fly-through frame's error starts with: the flag that placed the path, if given.
    let path_label = || match args.path_to {
        Some(to) => format!("--path-to {:?}: ", to.to_array()),
        None => String::new(),
    };
    let fov = args.fov.unwrap_or(crate::render::FOV_ANGIOSCOPY);
    let frames = args.frames.unwrap_or(crate::render::DEFAULT_FRAMES);
    let inside = match (args.eye, args.look_at, demo) {
        (Some(eye), Some(at), _) => Some((
            eye,
            at,
            args.path_to.unwrap_or(at),
            args.up.unwrap_or(DVec3::Z),
        )),
        (Some(_), None, _) => return Err(usage("--eye needs --look-at")),
        (None, Some(_), _) => return Err(usage("--look-at needs --eye")),
        (None, None, true) => {
            let e = layout.angioscopy_eye;
            Some((
                e,
                layout.angioscopy_look_at,
                // Down the aorta, 80 mm from the table-2 frame, through the stent.
                args.path_to.unwrap_or(DVec3::new(e.x, e.y, e.z - 80.0)),
                args.up.unwrap_or(layout.angioscopy_up),
            ))
        }
        (None, None, false) => None,
    };
    let inside_values = if !args.inside_iso.is_empty() {
        args.inside_iso.clone()
    } else if demo {
        layout.angioscopy_iso.to_vec()
    } else if inside.is_some() {
        return Err(usage(
            "--eye needs --inside-iso: the thresholds of the inside frames",
        ));
    } else {
        Vec::new()
    };
    let inside_iso = if inside.is_some() {
        Some(IsoSet::new(&inside_values).map_err(|e| usage(format!("--inside-iso: {e}")))?)
    } else {
        None
    };
    // The sweep, with the two thresholds the paper quotes speed-ups for.
    let mut thresholds = args.sweep.0.clone();
    thresholds.extend([450.0, 1100.0]);
    thresholds.sort_by(f32::total_cmp);
    thresholds.dedup();
    let sweep: Vec<IsoSet> = thresholds
        .iter()
        .map(|&t| IsoSet::new(&[t]).map_err(|e| usage(format!("--sweep: {e}"))))
        .collect::<Result<_>>()?;
    let inside_cameras = match inside {
        Some((eye, at, to, up)) => {
            let frame = Camera::new(eye, at, up, fov, w, h).map_err(|e| match args.eye {
                Some(_) => crate::args::camera_usage(e, &|field| match field {
                    "up" => args.up.is_some(),
                    "fov" => args.fov.is_some(),
                    _ => true,
                }),
                None => usage(e),
            })?;
            if to == eye {
                return Err(usage(format!(
                    "--path-to {:?} is the eye: the fly-through has no length",
                    to.to_array()
                )));
            }
            let dir = at - eye;
            let n = frames;
            let path = (0..n)
                .map(|i| {
                    let p = eye + (to - eye) * (f64::from(i) / f64::from(n - 1));
                    Camera::new(p, p + dir, up, fov, w, h).map_err(|e| {
                        usage(format!(
                            "{}the fly-through's frame {i} (eye {:?} mm): {e}",
                            path_label(),
                            p.to_array()
                        ))
                    })
                })
                .collect::<Result<Vec<_>>>()?;
            Some((frame, path))
        }
        None => None,
    };

    if args.output.exists() && !args.output.is_dir() {
        return Err(usage(format!(
            "-o {}: is a file; bench writes a folder of results (report, CSVs, plot) there",
            args.output.display()
        )));
    }
    fs::create_dir_all(&args.output)
        .with_context(|| format!("creating {}", args.output.display()))?;
    let load_start = Instant::now();
    let (volume, source, hint): (AnyVolume, String, String) = match &args.input {
        None => {
            let spinner = ProgressBar::new_spinner().with_message("building the chest phantom");
            spinner.enable_steady_tick(std::time::Duration::from_millis(100));
            let v = firsthit_phantom::chest().into();
            spinner.finish_and_clear();
            let name = "demo chest phantom".to_string();
            (
                crate::render::crop_demo(v, &options, &name)?,
                name,
                String::new(),
            )
        }
        Some(path) => {
            let loaded = crate::load::load(path, &options)?;
            for w in &loaded.info.warnings {
                note!("warning: {}: {w}", path.display());
            }
            let hint = crate::render::thin_hint(path, &loaded.info);
            // A crop is part of what was measured, and so is a 4-D file's frame: named in
            // the report, the CSV rows and the plot (found by reviews: the report gave the
            // cropped size as the file's, and named no frame).
            let mut source = path.display().to_string();
            if loaded.info.frames > 1 {
                source.push_str(&format!(
                    " (frame {} of {})",
                    options.frame, loaded.info.frames
                ));
            }
            if let Some(crop) = &options.crop {
                source.push_str(&format!(" (--crop {})", crop.text()));
            }
            (loaded.volume, source, hint)
        }
    };
    let load_seconds = load_start.elapsed().as_secs_f64();
    crate::render::castable(&volume, &source, &hint)?;
    let outside = crate::render::front_view(&volume, &source, FOV_OUTSIDE, None, w, h)?;
    // Every camera's eye within the renderers' range, before the first frame is timed.
    crate::render::check_eyes(&volume, &source, &[outside], &|_, e| {
        format!("the outside view's eye {e:?} mm (a very narrow --size puts it far away)")
    })?;
    if let Some((frame, path)) = &inside_cameras {
        crate::render::check_eyes(&volume, &source, std::slice::from_ref(frame), &|_, e| {
            format!("--eye {e:?} mm")
        })?;
        crate::render::check_eyes(&volume, &source, path, &|i, e| {
            format!("{}the fly-through's frame {i} (eye {e:?} mm)", path_label())
        })?;
        // The inside frame is the paper's view from within a vessel: said when the eye is
        // not in the volume at all (found by a review: with a crop that left it out, the
        // experiment ran as if it were).
        let eye = frame.eye();
        if crate::render::value_at(&volume, eye).is_none() {
            note!(
                "note: {source}: --eye {:?} mm lies outside the volume: table 2's frame and the \
                 fly-through start outside it",
                eye.to_array()
            );
        }
    }

    let choice = Choice {
        renderer: RendererKind::Cell,
        intersection: args.intersection,
        macro_cell: args.macro_cell,
        trim: true,
        opt: Optimisations {
            est: args.est,
            ..Optimisations::default()
        },
    };
    let build = Instant::now();
    let octree = prepare(choice, &volume)?.ok_or_else(|| usage("no octree"))?;
    let octree_seconds = build.elapsed().as_secs_f64();
    let bench = Bench {
        volume: &volume,
        octree: &octree,
        choice,
        runs: args.runs as usize,
    };

    let runs = u64::from(args.runs);
    let frames_total = runs
        * (2 * sweep.len() as u64
            + 6
            + inside_cameras
                .as_ref()
                .map_or(0, |(_, p)| 10 + 2 * p.len() as u64));
    let bar = ProgressBar::new(frames_total).with_style(
        ProgressStyle::with_template("benchmark {bar:40} {pos}/{len} frames {elapsed}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );

    let mut table2: Option<Vec<Row>> = None;
    let mut ablation: Option<Vec<Row>> = None;
    let mut table1: Option<Vec<[Measured; 2]>> = None;
    if let (Some((frame, path)), Some(iso)) = (&inside_cameras, &inside_iso) {
        table2 = Some(bench.table2(iso, frame)?);
        bar.inc(4 * runs);
        ablation = Some(bench.ablation(iso, frame)?);
        bar.inc(6 * runs);
        let mut frames = Vec::with_capacity(path.len());
        for c in path {
            frames.extend(bench.fly_through(iso, std::slice::from_ref(c))?);
            bar.inc(2 * runs);
        }
        table1 = Some(frames);
    }
    let mut figure9: Vec<SweepRow> = Vec::with_capacity(sweep.len());
    for iso in &sweep {
        figure9.extend(bench.sweep(std::slice::from_ref(iso), &outside)?);
        bar.inc(2 * runs);
    }
    let iso450 = IsoSet::new(&[450.0]).map_err(usage)?;
    let outside_ablation = bench.ablation(&iso450, &outside)?;
    bar.inc(6 * runs);
    bar.finish_and_clear();

    // The report.
    let mut r = String::new();
    let d = volume.dims();
    let _ = writeln!(
        r,
        "firsthit bench: the paper's experiments (section 3) in one run"
    );
    let threads = rayon::current_num_threads();
    let profile = if cfg!(debug_assertions) {
        "debug"
    } else {
        "release"
    };
    let _ = writeln!(r, "machine      {}", machine());
    let _ = writeln!(
        r,
        "threads      {threads} (the rayon pool; the reference splits the image by rows, the cell-based renderer by bands of rows)"
    );
    let _ = writeln!(r, "build        {profile}");
    let _ = writeln!(
        r,
        "volume       {source}: {}x{}x{} {}, spacing {:?} mm (loaded in {load_seconds:.2} s; octree {octree_seconds:.3} s, {} bytes)",
        d[0],
        d[1],
        d[2],
        volume.sample_type().name(),
        {
            let m = volume.voxel_to_world().matrix3;
            [m.x_axis.length(), m.y_axis.length(), m.z_axis.length()]
                .map(|v| (v * 1e4).round() / 1e4)
        },
        octree.memory_bytes()
    );
    let _ = writeln!(
        r,
        "renderers    reference vs cell-based (macro-cells of {} cells, {}, trimming, est {}, hole recovery, screen regions, early end); image {w}x{h}; {} run(s) per frame, median",
        octree.edges().map(|e| e.to_string()).join("x"),
        args.intersection,
        args.est,
        args.runs
    );
    if let (Some(rows), Some((frame, path)), Some(iso)) = (&table2, &inside_cameras, &inside_iso) {
        let _ = writeln!(
            r,
            "\ntable 2: one frame inside (eye {:?} mm, looking along {:?}, fov {} deg, thresholds {:?})",
            frame.eye().to_array(),
            frame.forward().to_array(),
            fov,
            iso.values()
        );
        r.push_str(&table2_text(rows));
        let _ = writeln!(
            r,
            "(paper: conventional 1 / 35.494, cell-based 4.376 / 15.626, + mt + est 1.364 / 3.541)"
        );
        let _ = writeln!(
            r,
            "boundary/px: steps into cells with a corner beyond the start class, each of which a walk must test; the reference's {:.3} is the floor of any renderer's steps/px here but for boxes early termination proves empty",
            rows[0].measured.boundary_per_pixel
        );
        let last = &rows[rows.len() - 1].measured;
        let _ = writeln!(
            r,
            "from 1st b/px: the steps per pixel of the same (local) rays, had each started at its first boundary cell ({:.3} in the last row); b + gaps/px: had each also crossed every run of cells wholly in its start class between two boundary cells in one step ({:.3}): what walks told where these rays' boundary cells lie would take",
            last.from_first_boundary_per_pixel, last.boundary_and_gaps_per_pixel
        );
        let all = &rows[rows.len() - 1].measured;
        let _ = writeln!(
            r,
            "ratio reference / cell-based + mt + est: {:.2}x ({:.4} s / {:.4} s)",
            rows[0].measured.seconds / all.seconds,
            rows[0].measured.seconds,
            all.seconds
        );
        let _ = writeln!(
            r,
            "holes found {}, recovered {}; early termination dropped {} pixels on {} boxes ({} trigger rays verified clear); est {:.4} s, holes {:.4} s of the frame",
            all.stats.holes_found,
            all.stats.holes_recovered,
            all.stats.est_dropped,
            all.stats.est_boxes,
            all.stats.pixels_verified,
            all.stats.est_seconds,
            all.stats.holes_seconds
        );
        if let Some(rows) = &ablation {
            let _ = writeln!(
                r,
                "\nthe same frame, each optimisation of the cell-based renderer off in turn"
            );
            r.push_str(&ablation_text(rows));
        }
        if let Some(frames) = &table1 {
            let _ = writeln!(
                r,
                "\ntable 1: fly-through, {} frames from {:?} to {:?} mm",
                path.len(),
                path[0].eye().to_array(),
                path[path.len() - 1].eye().to_array()
            );
            r.push_str(&fly_through_text(frames));
            let _ = writeln!(
                r,
                "(paper: cell-based 1.032 / 1.289 / 1.228 s, conventional 1.783 / 2.271 / 2.119 s)"
            );
        }
    }
    let _ = writeln!(
        r,
        "\nfigure 9: view from outside (front, fov {FOV_OUTSIDE} deg), one threshold per frame"
    );
    r.push_str(&sweep_text(&figure9));
    for t in [450.0f32, 1100.0] {
        if let Some(row) = figure9.iter().find(|s| s.iso == t) {
            let _ = writeln!(
                r,
                "speed-up at {t} HU: {:.2}x (reference {:.4} s / cell-based {:.4} s){}",
                row.reference.seconds / row.cell.seconds,
                row.reference.seconds,
                row.cell.seconds,
                if t == 450.0 {
                    "; paper 4.38x"
                } else {
                    "; paper 20.98x"
                }
            );
        }
    }
    let _ = writeln!(
        r,
        "\nthe outside view at 450 HU, each optimisation of the cell-based renderer off in turn"
    );
    r.push_str(&ablation_text(&outside_ablation));
    crate::print_out(&r)?;

    let out = &args.output;
    write(&out.join("report.txt"), &r)?;
    // Every row says what it measured and how, as the report's head does.
    let run = Run {
        volume: source.clone(),
        threads,
        profile,
    };
    let tail = run.csv();
    let mut csv = String::from(
        "iso,reference_seconds,cell_seconds,ratio,cell_rays_per_pixel,cell_steps_per_pixel,reference_steps_per_pixel,volume,threads,build\n",
    );
    for s in &figure9 {
        let _ = writeln!(
            csv,
            "{},{},{},{},{},{},{},{tail}",
            s.iso,
            s.reference.seconds,
            s.cell.seconds,
            s.reference.seconds / s.cell.seconds,
            s.cell.rays_per_pixel,
            s.cell.steps_per_pixel,
            s.reference.steps_per_pixel
        );
    }
    write(&out.join("figure9.csv"), &csv)?;
    let points: Vec<(f64, f64, f64)> = figure9
        .iter()
        .map(|s| (f64::from(s.iso), s.reference.seconds, s.cell.seconds))
        .collect();
    plot_figure9(&out.join("figure9.png"), &points, &run.note(demo))?;
    if let Some(rows) = &table2 {
        let mut csv = String::from(
            "algorithm,rays_per_pixel,steps_per_pixel,boundary_steps_per_pixel,steps_from_first_boundary_per_pixel,boundary_and_gaps_per_pixel,seconds,pixels_hit,volume,threads,build\n",
        );
        for row in rows {
            let m = &row.measured;
            let _ = writeln!(
                csv,
                "{},{},{},{},{},{},{},{},{tail}",
                row.name,
                m.rays_per_pixel,
                m.steps_per_pixel,
                m.boundary_per_pixel,
                m.from_first_boundary_per_pixel,
                m.boundary_and_gaps_per_pixel,
                m.seconds,
                m.stats.pixels_hit
            );
        }
        write(&out.join("table2.csv"), &csv)?;
    }
    if let (Some(frames), Some((_, path))) = (&table1, &inside_cameras) {
        let mut csv = String::from(
            "frame,eye_x,eye_y,eye_z,reference_seconds,cell_seconds,cell_rays_per_pixel,cell_steps_per_pixel,volume,threads,build\n",
        );
        for (i, (f, c)) in frames.iter().zip(path).enumerate() {
            let e = c.eye();
            let _ = writeln!(
                csv,
                "{i},{},{},{},{},{},{},{},{tail}",
                e.x,
                e.y,
                e.z,
                f[0].seconds,
                f[1].seconds,
                f[1].rays_per_pixel,
                f[1].steps_per_pixel
            );
        }
        write(&out.join("table1.csv"), &csv)?;
    }
    note!("-> {}", out.display());
    Ok(())
}

/// What a bench measured and how: the last three columns of its CSVs.
struct Run {
    volume: String,
    threads: usize,
    profile: &'static str,
}

impl Run {
    /// The three columns, the volume quoted (a path may hold commas).
    fn csv(&self) -> String {
        format!(
            "\"{}\",{},{}",
            self.volume.replace('"', "\"\""),
            self.threads,
            self.profile
        )
    }

    /// The columns back from a CSV row (of at least `before` columns ahead of them).
    fn from_csv(row: &str, before: usize) -> Option<Run> {
        let fields: Vec<&str> = row.splitn(before + 1, ',').collect();
        let rest = fields.get(before)?;
        let (volume, rest) = rest.rsplit_once(',').and_then(|(a, profile)| {
            a.rsplit_once(',')
                .map(|(v, threads)| (v, (threads, profile)))
        })?;
        let volume = volume
            .strip_prefix('"')?
            .strip_suffix('"')?
            .replace("\"\"", "\"");
        Some(Run {
            volume,
            threads: rest.0.parse().ok()?,
            profile: match rest.1 {
                "debug" => "debug",
                "release" => "release",
                _ => return None,
            },
        })
    }

    /// The plot's note: the volume (a file by its name; the demo's thresholds are HU),
    /// threads and build.
    fn note(&self, demo: bool) -> String {
        let volume = if demo {
            format!("{} (HU)", self.volume)
        } else {
            Path::new(&self.volume)
                .file_name()
                .map_or_else(|| self.volume.clone(), |n| n.to_string_lossy().into_owned())
        };
        format!(
            "{volume}, {} thread{}, {} build",
            self.threads,
            if self.threads == 1 { "" } else { "s" },
            self.profile
        )
    }
}

/// Figure 9's plot from (threshold, reference seconds, cell-based seconds).
fn plot_figure9(path: &Path, points: &[(f64, f64, f64)], note: &str) -> Result<()> {
    log_plot(
        path,
        "frame time (s, log scale) against threshold",
        note,
        "threshold",
        &[
            Curve {
                label: "reference",
                color: [200, 50, 40],
                points: points.iter().map(|p| (p.0, p.1)).collect(),
            },
            Curve {
                label: "cell-based",
                color: [40, 90, 200],
                points: points.iter().map(|p| (p.0, p.2)).collect(),
            },
        ],
    )
}

/// Draws `DIR/figure9.png` again from `DIR/figure9.csv` of an earlier run.
fn replot(dir: &Path) -> Result<()> {
    let csv_path = dir.join("figure9.csv");
    // A sweep has at most 1000 thresholds, a row fewer than 200 bytes.
    let bytes = crate::load::read_small_file(&csv_path, 1 << 20, "a bench's figure9.csv")?;
    let text = String::from_utf8(bytes)
        .map_err(|_| anyhow::anyhow!("{}: is not UTF-8 text", csv_path.display()))?;
    let mut points = Vec::new();
    // Columns 8 to 10 (since 2026-12-20): the volume, threads and build of the run.
    let run = text.lines().nth(1).and_then(|row| Run::from_csv(row, 7));
    for (n, line) in text.lines().enumerate().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        let num = |i: usize| -> Result<f64> {
            f.get(i)
                .and_then(|v| v.trim().parse::<f64>().ok())
                .filter(|v| v.is_finite())
                .ok_or_else(|| {
                    anyhow::anyhow!(
                        "{}: line {}: column {} is not a number",
                        csv_path.display(),
                        n + 1,
                        i + 1
                    )
                })
        };
        points.push((num(0)?, num(1)?, num(2)?));
    }
    if points.is_empty() {
        anyhow::bail!("{}: holds no thresholds to plot", csv_path.display());
    }
    let note = run.map_or_else(String::new, |r| r.note(r.volume == "demo chest phantom"));
    plot_figure9(&dir.join("figure9.png"), &points, &note)?;
    note!("-> {}", dir.join("figure9.png").display());
    Ok(())
}

fn write(path: &Path, text: &str) -> Result<()> {
    fs::write(path, text).with_context(|| format!("writing {}", path.display()))
}

/// The CPU model and core count, as far as the system tells.
fn machine() -> String {
    let model = fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split_once(':'))
                .map(|(_, v)| v.trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".to_string());
    let cores = std::thread::available_parallelism().map_or(0, |n| n.get());
    format!("{model}, {cores} logical cores, {}", std::env::consts::OS)
}

#[cfg(test)]
mod tests {
    use super::Run;

    /// What a run measured comes back from its CSV row as written, a volume whose path holds
    /// commas and quotes included (so that `--replot` draws the same note).
    #[test]
    fn a_run_reads_back_from_its_csv_columns() {
        let run = Run {
            volume: r#"scans/a,b "c".nrrd"#.to_string(),
            threads: 2,
            profile: "release",
        };
        let row = format!("450,1.5,0.25,6,1.3,6.5,43.1,{}", run.csv());
        let back = Run::from_csv(&row, 7).expect("reads back");
        assert_eq!(
            (back.volume.as_str(), back.threads, back.profile),
            (run.volume.as_str(), 2, "release")
        );
        assert_eq!(
            back.note(false),
            r#"a,b "c".nrrd, 2 threads, release build"#
        );
        // A row of an older run, without the columns: no note.
        assert!(Run::from_csv("450,1.5,0.25,6,1.3,6.5,43.1", 7).is_none());
    }
}
