//! `firsthit render`.

use crate::args::usage;
use crate::args::{Demo, RenderArgs};
use anyhow::{Context, Result, bail};
use firsthit_core::{AnyVolume, Camera, IsoSet, glam::DVec3};
use firsthit_pipeline::{
    Choice, NoProgress, Palette, Progress, RendererKind, depth, prepare, render_prepared, shade,
};
use indicatif::{ProgressBar, ProgressStyle};
use std::{fs, io::BufWriter, path::Path, time::Instant};

/// Default vertical field of view from outside.
pub(crate) const FOV_OUTSIDE: f64 = 30.0;
/// Default vertical field of view for the angioscopy demo.
pub(crate) const FOV_ANGIOSCOPY: f64 = 90.0;

/// A frame's progress drawn as a bar of rows.
pub(crate) struct Bar(pub(crate) ProgressBar);

impl Progress for Bar {
    fn rows_done(&self, rows: u32) {
        self.0.inc(u64::from(rows));
    }
}

/// A display window a file suggests: centre and width.
pub(crate) type Window = Option<(f64, f64)>;

/// Where the volume comes from.
#[derive(Clone, Copy)]
pub(crate) enum Source<'a> {
    Demo(Demo),
    File(&'a Path),
}

/// Refuses, for a demo (`what`), the options that describe a volume file (found by a review:
/// --series and --frame were ignored with --demo without a word, where --raw-* were refused).
pub(crate) fn no_file_options(raw: &crate::args::InputArgs, what: &str) -> Result<()> {
    let given = [
        ("--raw-*", raw.raw_dims.is_some() || raw.raw_type.is_some()),
        ("--series", raw.series.is_some()),
        ("--frame", raw.frame.is_some()),
    ];
    match given.iter().find(|g| g.1) {
        Some((name, _)) => Err(usage(format!(
            "{name} describes a volume file; {what} needs none"
        ))),
        None => Ok(()),
    }
}

impl<'a> Source<'a> {
    /// The volume file or the demo the arguments name (one, not both), and the options to
    /// read it with (raw layout only for a file); `verb` is what the command does with it.
    pub(crate) fn of(
        input: &'a Option<std::path::PathBuf>,
        demo: Option<Demo>,
        raw: &crate::args::InputArgs,
        verb: &str,
    ) -> Result<(Self, firsthit_io::Options)> {
        let source = match (input, demo) {
            (Some(_), Some(_)) => return Err(usage("give a volume file or --demo, not both")),
            (Some(path), None) => Source::File(path),
            (None, Some(demo)) => Source::Demo(demo),
            (None, None) => {
                return Err(usage(format!(
                    "nothing to {verb}: give a volume file or --demo chest|angioscopy"
                )));
            }
        };
        let options = raw.options()?;
        if matches!(source, Source::Demo(_)) {
            no_file_options(raw, "--demo")?;
        }
        Ok((source, options))
    }

    /// The demo, if it is one.
    pub(crate) fn demo(self) -> Option<Demo> {
        match self {
            Source::Demo(d) => Some(d),
            Source::File(_) => None,
        }
    }

    /// The volume (the phantom built, or the file read, its warnings printed) and the name
    /// messages call it by; refused if it has no cells to cast through.
    pub(crate) fn load(self, options: &firsthit_io::Options) -> Result<(AnyVolume, String)> {
        self.load_telling(options, &mut |text| note!("{text}"))
    }

    /// [`Source::load`], the file's warnings handed to `tell` (a served view's reply) rather
    /// than printed.
    pub(crate) fn load_telling(
        self,
        options: &firsthit_io::Options,
        tell: &mut dyn FnMut(String),
    ) -> Result<(AnyVolume, String)> {
        let (volume, name, _) = self.load_window(options, tell)?;
        Ok((volume, name))
    }

    /// [`Source::load_telling`], with the display window the file suggests.
    pub(crate) fn load_window(
        self,
        options: &firsthit_io::Options,
        tell: &mut dyn FnMut(String),
    ) -> Result<(AnyVolume, String, Window)> {
        let (volume, name, hint, window) = self.read(options, tell)?;
        castable(&volume, &name, &hint)?;
        Ok((volume, name, window))
    }

    /// The volume as [`Source::load`] reads it, its name and the display window the file
    /// suggests, however thin (`slice` draws a lone image).
    pub(crate) fn load_thin(
        self,
        options: &firsthit_io::Options,
    ) -> Result<(AnyVolume, String, Window)> {
        let (volume, name, _, window) = self.read(options, &mut |text| note!("{text}"))?;
        Ok((volume, name, window))
    }

    /// The volume, its name, a hint for a volume too thin to render, and the file's window.
    fn read(
        self,
        options: &firsthit_io::Options,
        tell: &mut dyn FnMut(String),
    ) -> Result<(AnyVolume, String, String, Window)> {
        Ok(match self {
            Source::Demo(d) => {
                let spinner = ProgressBar::new_spinner().with_message("building the chest phantom");
                spinner.enable_steady_tick(std::time::Duration::from_millis(100));
                let volume = firsthit_phantom::chest().into();
                spinner.finish_and_clear();
                let name = format!("demo:{}", demo_name(d));
                (
                    crop_demo(volume, options, &name)?,
                    name,
                    String::new(),
                    None,
                )
            }
            Source::File(path) => {
                let loaded = crate::load::load(path, options)?;
                for w in &loaded.info.warnings {
                    tell(format!("warning: {}: {w}", path.display()));
                }
                let hint = thin_hint(path, &loaded.info);
                let name = path.display().to_string();
                (loaded.volume, name, hint, loaded.info.window)
            }
        })
    }
}

/// The demo volume `volume` cut to `options`' crop, if any (as a file's is when loaded).
pub(crate) fn crop_demo(
    volume: AnyVolume,
    options: &firsthit_io::Options,
    name: &str,
) -> Result<AnyVolume> {
    let Some(crop) = &options.crop else {
        return Ok(volume);
    };
    let (cut, kept) = crop
        .cut(&volume)
        .map_err(|e| anyhow::anyhow!("{name}: --crop {} {e}", crop.text()))?;
    note!("note: {name}: {kept}");
    Ok(cut)
}

/// The surface colours: `colors` if given, else the angioscopy demo's wall and stent colours
/// for its own thresholds (no `--iso` given), else the default palette.
pub(crate) fn palette(demo: Option<Demo>, iso_given: bool, colors: &[[f32; 3]]) -> Palette {
    let mut palette = Palette::default();
    if demo == Some(Demo::Angioscopy) && !iso_given {
        palette.surfaces = vec![[0.78, 0.30, 0.24], [0.80, 0.86, 0.95]];
    }
    if !colors.is_empty() {
        palette.surfaces = colors.to_vec();
    }
    palette
}

pub fn run(args: &RenderArgs) -> Result<()> {
    let (source, options) = Source::of(&args.input, args.demo, &args.raw, "render")?;
    let demo = source.demo();

    // Validate everything the user typed before spending time on the volume.
    let layout = firsthit_phantom::chest_layout();
    let labelled = !args.labels.is_empty();
    let (groups, table) = crate::labels::checked(
        &args.labels,
        args.smooth,
        args.label_names.as_deref(),
        false,
    )?;
    let iso_values = match (args.iso.is_empty(), demo) {
        _ if args.iso_sweep.is_some() => vec![0.0],
        // Each group's mask is drawn at 0.5.
        _ if labelled => vec![0.5],
        (false, _) => args.iso.clone(),
        (true, Some(Demo::Chest)) => vec![200.0],
        (true, Some(Demo::Angioscopy)) => layout.angioscopy_iso.to_vec(),
        (true, None) => {
            return Err(usage(
                "--iso is needed to render a volume file (e.g. --iso 300 for bone in CT; --label 17 for a label map's label 17)",
            ));
        }
    };
    let iso = IsoSet::new(&iso_values).map_err(|e| usage(format!("--iso: {e}")))?;
    let surfaces = if labelled {
        args.labels.len()
    } else {
        iso.values().len()
    };
    if args.colors.len() > surfaces {
        let per = if args.iso_sweep.is_some() {
            "but each frame of --iso-sweep has one threshold".to_string()
        } else if labelled {
            format!("for {surfaces} --label group(s)")
        } else {
            format!("for {surfaces} threshold(s) {:?}", iso.values())
        };
        return Err(usage(format!(
            "--color given {} times, {per}: the extra colours would never be used",
            args.colors.len()
        )));
    }
    let movie = crate::anim::Format::of(&args.output);
    let sweep: Option<Vec<IsoSet>> = match &args.iso_sweep {
        Some(s) => {
            for (flag, given) in [
                ("--depth", args.depth.is_some()),
                ("--heatmap", args.heatmap.is_some()),
            ] {
                if given {
                    return Err(usage(format!(
                        "{flag} with --iso-sweep: the sweep writes one contact sheet; render the threshold you choose with --iso for {flag}"
                    )));
                }
            }
            let (w, h) = args.size;
            let (sw, sh) = crate::plot::sheet_size(s.0.len(), w, h);
            if movie.is_none() && sw * sh > firsthit_core::MAX_PIXELS {
                return Err(usage(format!(
                    "--iso-sweep: {} tiles of {w}x{h} make a sheet of {sw}x{sh} pixels, over the limit of {}; give a smaller --size or fewer thresholds",
                    s.0.len(),
                    firsthit_core::MAX_PIXELS
                )));
            }
            Some(
                s.0.iter()
                    .map(|&t| IsoSet::new(&[t]).map_err(|e| usage(format!("--iso-sweep: {e}"))))
                    .collect::<Result<_>>()?,
            )
        }
        None => None,
    };
    check_outputs(args)?;
    if let (Some(flag), false) = (args.cell_only_given(), args.renderer == RendererKind::Cell) {
        return Err(usage(if flag == "--heatmap" {
            "--heatmap counts local rays: it needs --renderer cell".to_string()
        } else {
            format!("{flag} sets the cell-based renderer: it needs --renderer cell")
        }));
    }
    let (w, h) = args.size;
    let fly = fly_path(args, demo, &layout)?;
    if movie.is_some() && fly.is_none() && args.turntable.is_none() && sweep.is_none() {
        return Err(usage(format!(
            "-o {}: an animation needs several frames (--fly-through, --turntable or --iso-sweep); name a single picture .png",
            args.output.display()
        )));
    }
    if args.fps.is_some() && movie.is_none() {
        return Err(usage(
            "--fps sets the speed of an animation: it needs -o OUT.gif or OUT.apng (with --fly-through, --turntable or --iso-sweep)",
        ));
    }
    if let (Some(_), Some(sets)) = (movie, &sweep)
        && sets.len() < 2
    {
        return Err(usage(format!(
            "-o {}: an animation needs several frames, and --iso-sweep gives one threshold; name a single picture .png",
            args.output.display()
        )));
    }
    if let Some(n) = args.turntable {
        check_numbered_outputs(args, n as usize)?;
    }
    let mut steep_up = None;
    let explicit = match (args.eye, args.look_at) {
        _ if fly.is_some() => None,
        (Some(eye), Some(look_at)) => {
            let up = args.up.unwrap_or(DVec3::Z);
            steep_up = near_parallel_up(up, look_at - eye, args.up.is_some());
            let fov = args.fov.unwrap_or(FOV_OUTSIDE);
            let given = |field: &str| match field {
                "up" => args.up.is_some(),
                "fov" => args.fov.is_some(),
                _ => true,
            };
            let camera = Camera::new(eye, look_at, up, fov, w, h);
            Some(camera.map_err(|e| crate::args::camera_usage(e, &given))?)
        }
        (Some(_), None) => return Err(usage("--eye needs --look-at")),
        (None, Some(_)) => return Err(usage("--look-at needs --eye")),
        (None, None) => None,
    };
    // What the turntable's default views need of the image up, known before the volume is.
    if args.turntable.is_some() && explicit.is_none() {
        let up = args.up.unwrap_or(DVec3::Z);
        if !up.is_finite() || up.abs().max_element() == 0.0 {
            return Err(usage(format!(
                "--up {}: an image up needs a finite direction",
                firsthit_core::xyz(up)
            )));
        }
        if demo != Some(Demo::Angioscopy) && crate::fly::turntable_axes(up).is_none() {
            return Err(usage(turntable_along_y(up)));
        }
    }
    if fly.is_none() && args.follow_lumen {
        return Err(usage(
            "--follow-lumen follows a vessel in a fly-through: it needs --eye and --fly-through (or --frames with --demo angioscopy)",
        ));
    }
    if fly.is_none() && args.look_ahead.is_some() {
        return Err(usage(
            "--look-ahead sets where a fly-through looks: it needs --fly-through (or --frames with --demo angioscopy)",
        ));
    }
    let fly_label = if args.fly_through.is_empty() {
        "the demo's fly-through (--demo angioscopy --frames)"
    } else {
        "--fly-through"
    };
    let fly_along = |points: &[DVec3], up: Option<DVec3>| {
        crate::fly::flight(
            points,
            args.frames.unwrap_or(DEFAULT_FRAMES),
            args.look_ahead.unwrap_or(DEFAULT_LOOK_AHEAD),
            up,
            args.fov.unwrap_or(FOV_ANGIOSCOPY),
            args.size,
            fly_label,
            args.follow_lumen,
        )
    };
    // With --follow-lumen, flown straight first all the same: what the path's arguments
    // get wrong is said before the volume is loaded.
    let fly_cameras = match &fly {
        Some((points, up)) => Some(fly_along(points, *up)?),
        None => None,
    };
    if let Some((path, _)) = &fly_cameras {
        check_numbered_outputs(args, path.len())?;
    }

    let load_start = Instant::now();
    let (volume, source_name) = source.load(&options)?;
    let load_seconds = load_start.elapsed().as_secs_f64();
    // A label map's groups, found (and a group no voxel holds refused) before anything is
    // framed or built: the default views frame the groups, not the whole volume.
    let labels_start = Instant::now();
    let label_masks = if labelled {
        Some(label_masks(&volume, &source_name, &groups)?)
    } else {
        None
    };
    // Finding the groups' voxels, apart from the load (smoothing them is in the octrees').
    let labels_seconds = labels_start.elapsed().as_secs_f64();

    let mut lumen_json = None;
    let fly_cameras = match (&fly, fly_cameras) {
        (Some((points, up)), Some(_)) if args.follow_lumen => {
            let way = follow_lumen(&volume, &source_name, &iso, points)?;
            lumen_json = Some(serde_json::json!({
                "length_mm": way.length(),
                "class": way.class,
                "values": firsthit_lumen::class_range(&iso, way.class),
                "lumen_voxels": way.lumen_voxels,
                "narrowest_mm": way.narrowest.map(|n| n.0),
                "narrowest_at": way.narrowest.map(|n| n.1.to_array()),
                "moved_mm": way.moved,
                "points": way.points.len(),
            }));
            let flown = fly_along(&way.points, *up).context("--follow-lumen: along the lumen")?;
            lumen_eyes(&volume, &iso, way.class, &flown.0);
            Some(flown)
        }
        (_, flown) => flown,
    };
    let chosen_up = fly_cameras.as_ref().and_then(|f| f.1);
    let fly_cameras = fly_cameras.map(|(path, _)| path);

    let cameras = match (fly_cameras, explicit) {
        (Some(path), _) => path,
        (None, _) if let Some(frames) = args.turntable => {
            let framed = label_masks.as_ref().map(|m| m.1);
            turntable_cameras(args, demo, &layout, &volume, framed.as_ref(), frames)?
        }
        (None, Some(camera)) => vec![camera],
        (None, None) if demo == Some(Demo::Angioscopy) => vec![
            Camera::new(
                layout.angioscopy_eye,
                layout.angioscopy_look_at,
                args.up.unwrap_or(layout.angioscopy_up),
                args.fov.unwrap_or(FOV_ANGIOSCOPY),
                w,
                h,
            )
            .map_err(usage)?,
        ],
        (None, None) => match &label_masks {
            Some((_, corners)) => vec![front_view_of(
                corners,
                &format!("{source_name}'s --label groups"),
                args.fov.unwrap_or(FOV_OUTSIDE),
                args.up,
                w,
                h,
            )?],
            None => vec![front_view(
                &volume,
                &source_name,
                args.fov.unwrap_or(FOV_OUTSIDE),
                args.up,
                w,
                h,
            )?],
        },
    };

    let what = |i: usize, e: [f64; 3]| match (&fly, explicit) {
        // The default view's far eye hinted at; from --eye, or from the angioscopy demo's
        // inside view, none.
        (_, None) if args.turntable.is_some() && demo != Some(Demo::Angioscopy) => format!(
            "--turntable: frame {i}'s eye {e:?} mm (a very narrow --size or --fov puts the default view's eye far away; give --eye and --look-at)"
        ),
        _ if args.turntable.is_some() => format!("--turntable: frame {i} (eye {e:?} mm)"),
        (Some(_), _) if args.fly_through.is_empty() => {
            format!("the demo's fly-through: frame {i} (eye {e:?} mm)")
        }
        (Some(_), _) => format!("--fly-through: frame {i} (eye {e:?} mm)"),
        (None, Some(_)) => format!("--eye {e:?} mm"),
        (None, None) => format!(
            "the default view's eye {e:?} mm (a very narrow --size or --fov puts it far away; give --eye and --look-at)"
        ),
    };
    check_eyes(&volume, &source_name, &cameras, &what)?;
    // What each frame renders: a camera of the path with the thresholds, or the one camera
    // with each threshold of the sweep.
    let shots: Vec<(&Camera, &IsoSet)> = match &sweep {
        Some(sets) => sets.iter().map(|set| (&cameras[0], set)).collect(),
        None => cameras.iter().map(|c| (c, &iso)).collect(),
    };

    let mut palette = palette(demo, !args.iso.is_empty() || labelled, &args.colors);
    if labelled {
        palette.surfaces = crate::labels::colors(&groups, table.as_ref(), &args.colors);
    }

    let choice = Choice {
        renderer: args.renderer,
        intersection: args.intersection,
        macro_cell: args
            .macro_cell
            .unwrap_or(firsthit_pipeline::DEFAULT_MACRO_CELL),
        trim: !args.no_trim,
        opt: args.optimisations(),
    };
    let build_start = Instant::now();
    let (octree, layers) = if let Some((found, _)) = label_masks {
        let layers = label_layers(choice, found, &groups, args.smooth)?;
        (None, Some(layers))
    } else {
        (prepare(choice, &volume)?, None)
    };
    // Said once nothing can fail any more but the frames.
    if let Some(n) = steep_up {
        note!("{n}");
    }
    if let Some(up) = chosen_up {
        let name = match up.to_array() {
            [0.0, -1.0, 0.0] => "anterior",
            [0.0, 0.0, 1.0] => "superior",
            _ => "left",
        };
        let (when, then) = if args.follow_lumen {
            (
                " at its first frame",
                ", then turned with the view along the lumen",
            )
        } else {
            ("", "")
        };
        note!(
            "note: the fly-through's image up{when}: {name} ({}; --up chooses another){then}",
            firsthit_core::xyz(up)
        );
    }

    let octree_build_seconds = build_start.elapsed().as_secs_f64();
    let flying = fly.is_some();
    // Frames written under numbered names: a fly-through's and a turntable's (but for an
    // animation's -o).
    let numbered = flying || args.turntable.is_some();
    let many = numbered || sweep.is_some();
    let digits = crate::fly::digits(cameras.len());
    let name = |path: &Path, i: usize| {
        if numbered {
            crate::fly::numbered(path, i, digits)
        } else {
            path.to_path_buf()
        }
    };
    let bar = if many {
        ProgressBar::new(shots.len() as u64).with_style(
            ProgressStyle::with_template(
                "rendering {bar:40} {pos}/{len} frames {elapsed} (eta {eta})",
            )
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
        )
    } else {
        // Each label group's frame is rendered in turn.
        let passes = layers.as_ref().map_or(1, |(l, _)| l.len() as u64);
        ProgressBar::new(u64::from(h) * passes).with_style(
            ProgressStyle::with_template("rendering {bar:40} {pos}/{len} rows {elapsed}")
                .unwrap_or_else(|_| ProgressStyle::default_bar()),
        )
    };
    let fps = args.fps.unwrap_or(crate::anim::DEFAULT_FPS);
    let frames_start = Instant::now();
    let mut animation = match movie {
        Some(format) => Some(crate::anim::Writer::create(
            &args.output,
            format,
            shots.len(),
            (w, h),
            fps,
        )?),
        None => None,
    };
    let mut frames_json = Vec::with_capacity(shots.len());
    let mut tiles = Vec::new();
    let mut total = FrameTotals::default();
    for (i, &(camera, iso)) in shots.iter().enumerate() {
        let row_bar = Bar(bar.clone());
        let progress: &dyn Progress = if many { &NoProgress } else { &row_bar };
        let frame = match &layers {
            Some((layers, _)) => crate::labels::render_layers(choice, layers, camera, progress)?,
            None => render_prepared(choice, &volume, octree.as_ref(), iso, camera, progress)?,
        };
        let png = match movie {
            Some(_) => args.output.clone(),
            None => name(&args.output, i),
        };
        let image = shade(&frame.hits, camera, &palette);
        let mut bytes: Vec<u8> = image.pixels().iter().flatten().copied().collect();
        if args.orientation {
            let (right, up) = (camera.right().to_array(), camera.up().to_array());
            bytes = crate::plot::orientation_labels(bytes, w, h, right, up);
        }
        if let Some(path) = &args.depth {
            let path = name(path, i);
            let d = depth(&frame.hits);
            write_file(&path, |f| {
                crate::npy::write_f32_2d(f, h as usize, w as usize, d.pixels())
            })?;
        }
        if let (Some(path), Some(counts)) = (&args.heatmap, &frame.rays_per_pixel) {
            let path = name(path, i);
            let bytes: Vec<u8> = counts.pixels().iter().flat_map(|&n| heat(n)).collect();
            image::save_buffer(&path, &bytes, w, h, image::ExtendedColorType::Rgb8)
                .with_context(|| format!("writing {}", path.display()))?;
        }
        // The picture last: a frame whose depth map could not be written leaves no PNG.
        let label = || crate::plot::number_label(iso.values()[0]);
        match (animation.as_mut(), sweep.is_some()) {
            (Some(a), true) => a.push(&crate::plot::labelled(bytes, w, h, &label()))?,
            (Some(a), false) => a.push(&bytes)?,
            (None, true) => tiles.push((label(), bytes)),
            (None, false) => {
                image::save_buffer(&png, &bytes, w, h, image::ExtendedColorType::Rgb8)
                    .with_context(|| format!("writing {}", png.display()))?;
            }
        }
        total.add(&frame);
        if args.stats.is_some() {
            let mut json = frame_json(&frame, camera);
            if sweep.is_some() {
                json["iso"] = serde_json::json!(iso.values());
            }
            if numbered {
                if movie.is_none() {
                    json["png"] = serde_json::json!(png.display().to_string());
                }
                for (key, path) in [("depth", &args.depth), ("heatmap", &args.heatmap)] {
                    if let Some(path) = path {
                        json[key] = serde_json::json!(name(path, i).display().to_string());
                    }
                }
            }
            frames_json.push(json);
        }
        if many {
            bar.inc(1);
        }
    }
    bar.finish_and_clear();
    // Rendering, shading and writing all the frames (the frames' own times are the renders').
    let frames_wall = frames_start.elapsed().as_secs_f64();
    if let Some(a) = animation {
        a.finish()?;
    } else if sweep.is_some() {
        crate::plot::contact_sheet(&args.output, &tiles, w, h)?;
    }
    if numbered {
        // Frames of an earlier, longer run would pass for this run's in a glob.
        for path in [
            movie.is_none().then_some(&args.output),
            args.depth.as_ref(),
            args.heatmap.as_ref(),
        ]
        .into_iter()
        .flatten()
        {
            let stale = stale_frames(path, cameras.len());
            if let (Some(first), Some(last)) = (stale.first(), stale.last()) {
                note!(
                    "warning: {} frame{} of an earlier run remain beside this run's {} ({} .. {})",
                    stale.len(),
                    if stale.len() == 1 { "" } else { "s" },
                    cameras.len(),
                    first.display(),
                    last.display()
                );
            }
        }
    }

    if let Some(path) = &args.stats {
        let mut json = serde_json::json!({
            "load_seconds": load_seconds,
            "width": w,
            "height": h,
            "threads": rayon::current_num_threads(),
            "renderer": choice.renderer.to_string(),
            "macro_cell": choice.macro_cell,
            "trim": choice.trim,
            "octree_build_seconds": (choice.renderer == RendererKind::Cell)
                .then_some(octree_build_seconds),
            "octree_bytes": octree.as_ref().map(|t| t.memory_bytes()).or_else(|| {
                let (layers, _) = layers.as_ref()?;
                layers.iter().map(|l| l.octree.as_ref().map(|t| t.memory_bytes())).sum()
            }),
            "macro_cell_edges": octree.as_ref().or_else(|| {
                layers.as_ref()?.0.first()?.octree.as_ref()
            }).map(|t| t.edges()),
            "est": choice.opt.est.to_string(),
            "holes": choice.opt.holes,
            "screen_regions": choice.opt.screen_regions,
            "early_end": choice.opt.early_end,
            "intersection": choice.intersection.to_string(),
            "iso": iso.values(),
            "volume": {
                "source": source_name,
                "dims": volume.dims(),
                "sample_type": volume.sample_type().name(),
            },
            "build_profile": if cfg!(debug_assertions) { "debug" } else { "release" },
        });
        if many {
            json["frames"] = serde_json::Value::Array(frames_json);
            json["seconds_total"] = serde_json::json!(total.seconds);
            json["frame_seconds_min"] = serde_json::json!(total.min_seconds);
            json["frame_seconds_mean"] = serde_json::json!(total.seconds / shots.len() as f64);
            json["frame_seconds_max"] = serde_json::json!(total.max_seconds);
        } else if let Some(serde_json::Value::Object(frame)) = frames_json.pop() {
            // One frame: its fields at the top level.
            for (k, v) in frame {
                json[k] = v;
            }
        }
        if let Some(n) = args.turntable {
            json["turntable_frames"] = serde_json::json!(n);
        }
        if let Some((_, voxels)) = &layers {
            json["iso"] = serde_json::Value::Null;
            let texts: Vec<&str> = args.labels.iter().map(|g| g.text.as_str()).collect();
            json["labels"] = serde_json::json!(texts);
            json["label_voxels"] = serde_json::json!(voxels);
            json["smooth"] = serde_json::json!(args.smooth);
            json["label_masks_seconds"] = serde_json::json!(labels_seconds);
            if let Some(table) = &table {
                // Each group's labels' names, where the table names them.
                let names: Vec<Vec<&str>> = groups
                    .iter()
                    .map(|g| crate::labels::names(table, g))
                    .collect();
                json["label_names"] = serde_json::json!(names);
            }
        }
        if let Some(format) = movie {
            json["animation"] = serde_json::json!({
                "format": format.name(),
                "fps": fps,
                "frame_seconds": format.frame_seconds(fps),
            });
        }
        if flying {
            json["look_ahead_mm"] =
                serde_json::json!(args.look_ahead.unwrap_or(DEFAULT_LOOK_AHEAD));
        }
        if let Some(lumen) = lumen_json.take() {
            json["follow_lumen"] = lumen;
        }
        if let Some(sets) = &sweep {
            // Each frame has its own threshold.
            json["iso"] = serde_json::Value::Null;
            if movie.is_none() {
                let (sw, sh) = crate::plot::sheet_size(sets.len(), w, h);
                json["sheet_width"] = serde_json::json!(sw);
                json["sheet_height"] = serde_json::json!(sh);
            }
        }
        let text = serde_json::to_string_pretty(&json)?;
        fs::write(path, text + "\n").with_context(|| format!("writing {}", path.display()))?;
    }
    let threads = rayon::current_num_threads();
    let plural = if threads == 1 { "" } else { "s" };
    let destination = |first: &Path, last: &Path| match movie {
        Some(format) => {
            let played = 1.0 / format.frame_seconds(fps);
            let speed = if (played - f64::from(fps)).abs() < 1e-9 {
                format!("at {fps} fps")
            } else {
                format!("at {played:.1} fps: a GIF holds whole hundredths of a second")
            };
            format!(
                "{} ({}, {} frames {speed}; {frames_wall:.1} s with writing)",
                args.output.display(),
                format.name(),
                shots.len()
            )
        }
        None if many && sweep.is_none() => format!("{} .. {}", first.display(), last.display()),
        None => args.output.display().to_string(),
    };
    if let Some(sets) = &sweep {
        note!(
            "{} threshold{} from {} to {}, {}x{} each, in {:.3} s ({} thread{}) -> {}",
            sets.len(),
            if sets.len() == 1 { "" } else { "s" },
            crate::plot::number_label(sets[0].values()[0]),
            crate::plot::number_label(sets[sets.len() - 1].values()[0]),
            w,
            h,
            total.seconds,
            threads,
            plural,
            destination(&args.output, &args.output)
        );
    } else if numbered {
        note!(
            "{} frames {}x{} in {:.3} s ({} thread{}; frame times {:.3} to {:.3} s, mean {:.3} s), {:.2} ray steps per pixel -> {}",
            cameras.len(),
            w,
            h,
            total.seconds,
            threads,
            plural,
            total.min_seconds,
            total.max_seconds,
            total.seconds / cameras.len() as f64,
            total.ray_steps as f64 / total.pixels as f64,
            destination(
                &name(&args.output, 0),
                &name(&args.output, cameras.len() - 1)
            ),
        );
    } else {
        note!(
            "{}x{} in {:.3} s ({} thread{}): {} pixels hit, {:.2} ray steps per pixel -> {}",
            w,
            h,
            total.seconds,
            threads,
            plural,
            total.pixels_hit,
            total.ray_steps as f64 / total.pixels as f64,
            args.output.display()
        );
        if let Some((layers, _)) = &layers {
            if total.pixels_hit == 0 {
                note!(
                    "note: no ray met the {} label group(s): does the camera look at them? (`firsthit info` gives the volume's affine and size)",
                    layers.len()
                );
            }
            for (layer, group) in layers.iter().zip(&groups) {
                // Found by a review: label 0, the background, drew the volume's box unsaid;
                // the eye inside a structure, a wall.
                if layer.holds_corners() {
                    note!(
                        "note: --label {} holds the volume's corners (the background?): what is drawn is much of the volume's own box",
                        group.text
                    );
                }
                if layer.holds(cameras[0].eye()) {
                    note!(
                        "note: the eye is inside --label {}: its rays start within it, and what is drawn of it is its inside",
                        group.text
                    );
                }
            }
            return Ok(());
        }
        // Say why a picture shows nothing, or only the volume's box.
        let (lo, hi) = firsthit_core::with_volume!(&volume, v => v.value_range());
        let range = || {
            format!(
                "{} .. {}",
                crate::plot::number_label(lo),
                crate::plot::number_label(hi)
            )
        };
        if total.pixels_hit == 0 {
            if iso.values().iter().all(|&t| t < lo || t > hi) {
                note!(
                    "note: no threshold lies within the volume's values, {}",
                    range()
                );
            } else {
                note!(
                    "note: no ray met a surface: does the camera look at the volume? (`firsthit \
                     info` gives its affine and size)"
                );
            }
        } else if iso.values().iter().all(|&t| t <= lo) {
            note!(
                "note: every value of the volume ({}) lies at or above the threshold(s): \
                 what is drawn is the volume's own box",
                range()
            );
        } else if total.pixels_hit == total.pixels {
            // Found by a review: with the eye inside bone every pixel hits, and nothing said
            // why the picture is a wall.
            if let Some(n) = eye_note(&volume, &iso, cameras[0].eye()) {
                note!("{n}");
            }
        }
    }
    Ok(())
}

/// `--label`'s groups found in `volume` (named `name`), and the world corners of the box of
/// all their voxels (which the default views frame); a group that holds none is refused.
fn label_masks(
    volume: &AnyVolume,
    name: &str,
    groups: &[crate::labels::Group],
) -> Result<(Vec<crate::labels::Found>, [DVec3; 8])> {
    let spinner = spinner("finding the --label groups' voxels");
    let found = groups
        .iter()
        .map(|g| crate::labels::find(volume, name, g, crate::labels::FLAGS))
        .collect::<Result<Vec<_>>>();
    spinner.finish_and_clear();
    let found = found?;
    let corners = crate::labels::framed(volume, found.iter().map(|f| &f.bounds));
    Ok((found, corners))
}

/// A spinner with `message` while work without rows or frames to count is done.
pub(crate) fn spinner(message: &str) -> ProgressBar {
    let spinner = ProgressBar::new_spinner().with_message(message.to_string());
    spinner.enable_steady_tick(std::time::Duration::from_millis(100));
    spinner
}

/// The layers of `--label`'s groups `found`, smoothed `smooth` times, and the voxels each
/// holds.
fn label_layers(
    choice: Choice,
    found: Vec<crate::labels::Found>,
    groups: &[crate::labels::Group],
    smooth: u32,
) -> Result<(Vec<crate::labels::Layer>, Vec<u64>)> {
    let spinner = spinner(if smooth > 0 {
        "smoothing the --label groups' masks and building their octrees"
    } else {
        "building the --label groups' octrees"
    });
    let voxels = found.iter().map(|f| f.voxels).collect();
    let layers = found
        .into_iter()
        .zip(groups)
        .map(|(f, group)| crate::labels::layer(choice, f.mask, group, smooth, crate::labels::FLAGS))
        .collect::<Result<Vec<_>>>();
    spinner.finish_and_clear();
    Ok((layers?, voxels))
}

/// The cameras of `--turntable frames`: about the image up, from `--eye` and `--look-at`,
/// the built-in angioscopy view, or the default view drawn back to hold the volume at every
/// angle ([`crate::fly::turntable_eye`]).
fn turntable_cameras(
    args: &RenderArgs,
    demo: Option<Demo>,
    layout: &firsthit_phantom::ChestLayout,
    volume: &AnyVolume,
    framed: Option<&[DVec3; 8]>,
    frames: u32,
) -> Result<Vec<Camera>> {
    let default_view = args.eye.is_none() && demo != Some(Demo::Angioscopy);
    let (eye, look_at, up, fov) = match (args.eye, args.look_at) {
        (Some(eye), Some(look_at)) => (
            eye,
            look_at,
            args.up.unwrap_or(DVec3::Z),
            args.fov.unwrap_or(FOV_OUTSIDE),
        ),
        _ if demo == Some(Demo::Angioscopy) => (
            layout.angioscopy_eye,
            layout.angioscopy_look_at,
            args.up.unwrap_or(layout.angioscopy_up),
            args.fov.unwrap_or(FOV_ANGIOSCOPY),
        ),
        _ => {
            let up = args.up.unwrap_or(DVec3::Z);
            let fov = args.fov.unwrap_or(FOV_OUTSIDE);
            let found = match framed {
                Some(corners) => crate::fly::turntable_eye_of(corners, fov, up, args.size),
                None => crate::fly::turntable_eye(volume, fov, up, args.size),
            };
            let Some((eye, look_at)) = found else {
                return Err(usage(turntable_along_y(up)));
            };
            (eye, look_at, up, fov)
        }
    };
    crate::fly::turntable(eye, look_at, up, fov, args.size, frames).map_err(|e| {
        let hint = if default_view {
            " (a very narrow --size or --fov puts the default view's eye far away; give --eye and --look-at)"
        } else {
            ""
        };
        usage(format!("--turntable: {e}{hint}"))
    })
}

/// Why a turntable's default view cannot turn about `up`.
fn turntable_along_y(up: DVec3) -> String {
    format!(
        "--turntable turns about --up {}, which is zero or along the default view's axis (y, front to back): give another --up, or --eye and --look-at",
        firsthit_core::xyz(up)
    )
}

/// The interpolated value at `point` (world mm), `None` outside the volume's cells.
pub(crate) fn value_at(volume: &AnyVolume, point: DVec3) -> Option<f32> {
    firsthit_core::with_volume!(volume, v => {
        let p = v.world_to_voxel().transform_point3(point).as_vec3();
        v.cell_box().contains(p).then(|| v.sample(p))
    })
}

/// What the eye at `eye` (world mm) sees from inside the volume: the value there and the
/// class the rays start in, which they stop on leaving; `None` outside the volume or in
/// its lowest class (air, as outside).
fn eye_note(volume: &AnyVolume, iso: &IsoSet, eye: DVec3) -> Option<String> {
    let value = value_at(volume, eye)?;
    let t = iso.values();
    let c = usize::from(iso.class(value));
    if c == usize::from(iso.outside_class()) {
        return None; // in air, as if outside: what it hits are surfaces seen from outside
    }
    let label = |x: f32| crate::plot::number_label(x);
    let class = match (c.checked_sub(1).map(|i| t[i]), t.get(c)) {
        (None, Some(&hi)) => format!("below {}", label(hi)),
        (Some(lo), None) => format!("at or above {}", label(lo)),
        (Some(lo), Some(&hi)) => format!("between {} and {}", label(lo), label(hi)),
        (None, None) => return None,
    };
    Some(format!(
        "note: the eye is inside the volume, where the value is {} ({class}): every ray starts \
         there and stops where the value leaves that range, so a wall all round is hit by \
         every pixel (move the eye, or choose another threshold)",
        label(value)
    ))
}

/// A note when the image's up lies within a degree of the view direction `view` (not on
/// it: that is refused): the picture's roll then hangs on that small angle, which a
/// rounding of the camera's numbers can turn right round.
fn near_parallel_up(up: DVec3, view: DVec3, given: bool) -> Option<String> {
    steep_up_degrees(up, view).map(|degrees| {
        format!(
            "note: {} {} lies {degrees:.2} degrees from the view direction: the picture's roll \
             hangs on that (give an --up across the view)",
            if given { "--up" } else { "the default up" },
            firsthit_core::xyz(up)
        )
    })
}

/// The angle (degrees) between the image's up and the view direction, if it is below one
/// degree (or 180 less it): then the picture's roll hangs on that hair.
pub(crate) fn steep_up_degrees(up: DVec3, view: DVec3) -> Option<f64> {
    let (u, v) = (up.try_normalize()?, view.try_normalize()?);
    let degrees = u.dot(v).abs().min(1.0).acos().to_degrees();
    (degrees < 1.0).then_some(degrees)
}

/// Frames in a fly-through unless `--frames` says otherwise.
pub(crate) const DEFAULT_FRAMES: u32 = 50;
/// How far ahead along its path a fly-through frame looks unless `--look-ahead` says, in mm.
const DEFAULT_LOOK_AHEAD: f64 = 10.0;

/// The fly-through's waypoints (from the eye) and image up (`None`: chosen by the path,
/// [`crate::fly::default_up`]), if the arguments ask for one:
/// `--fly-through` points after `--eye`, or `--frames` with the angioscopy demo's view (80 mm
/// down the aorta, through the stent, as `firsthit bench` flies).
fn fly_path(
    args: &RenderArgs,
    demo: Option<Demo>,
    layout: &firsthit_phantom::ChestLayout,
) -> Result<Option<(Vec<DVec3>, Option<DVec3>)>> {
    if args.fly_through.is_empty() {
        return match (args.frames, demo, args.eye) {
            (None, _, _) => Ok(None),
            (Some(_), Some(Demo::Angioscopy), None) if args.look_at.is_some() => Err(usage(
                "--look-at and --frames: a fly-through looks ahead along its path (--look-ahead)",
            )),
            (Some(_), Some(Demo::Angioscopy), None) => {
                let e = layout.angioscopy_eye;
                Ok(Some((
                    vec![e, DVec3::new(e.x, e.y, e.z - 80.0)],
                    Some(args.up.unwrap_or(layout.angioscopy_up)),
                )))
            }
            (Some(_), _, _) => Err(usage(
                "--frames renders a fly-through: give its path with --eye and --fly-through X,Y,Z (or use --demo angioscopy alone); --frame N, without the s, reads frame N of a 4-D file",
            )),
        };
    }
    let Some(eye) = args.eye else {
        return Err(usage(
            "--fly-through needs --eye: the fly-through starts there",
        ));
    };
    if args.look_at.is_some() {
        return Err(usage(
            "--look-at and --fly-through: a fly-through looks ahead along its path (--look-ahead)",
        ));
    }
    let mut points = vec![eye];
    points.extend(&args.fly_through);
    Ok(Some((points, args.up)))
}

/// `--follow-lumen`: the centre line from the eye through the fly-through's points, said in a
/// note.
fn follow_lumen(
    volume: &AnyVolume,
    name: &str,
    iso: &IsoSet,
    points: &[DVec3],
) -> Result<firsthit_lumen::Centreline> {
    // The renderer's refusal of the volume first, not after a search in it.
    let spacing = volume_spacing(volume);
    if !spacing
        .iter()
        .all(|s| firsthit_pipeline::SPACING_RANGE.contains(s))
    {
        bail!(
            "{name}: {}",
            firsthit_pipeline::RenderError::Spacing { spacing }
        );
    }
    let start = Instant::now();
    let spinner = ProgressBar::new_spinner().with_message("following the lumen");
    spinner.enable_steady_tick(std::time::Duration::from_millis(100));
    let way = firsthit_core::with_volume!(volume, v => firsthit_lumen::centreline(v, iso, points));
    spinner.finish_and_clear();
    let way = way.map_err(|e| usage(format!("--follow-lumen: {name}: {e}")))?;
    let moved: Vec<String> = way
        .moved
        .iter()
        .enumerate()
        .filter(|(_, d)| round2(**d) > 0.0)
        .map(|(i, d)| {
            format!(
                "{} {} mm",
                firsthit_lumen::point_name(i),
                firsthit_core::number(round2(*d))
            )
        })
        .collect();
    let clearance = match way.narrowest {
        Some((narrow, at)) => format!(
            "at least {} mm from its wall (at {} mm)",
            firsthit_core::number(round2(narrow)),
            firsthit_core::xyz(at.map(round2))
        ),
        None => "no wall in the volume".to_string(),
    };
    note!(
        "note: --follow-lumen: {} mm along the lumen of values {} ({} voxels), {clearance}{}; found in {:.2} s",
        firsthit_core::number(round2(way.length())),
        firsthit_lumen::class_range(iso, way.class),
        way.lumen_voxels,
        if moved.is_empty() {
            String::new()
        } else {
            format!("; moved into it: {}", moved.join(", "))
        },
        start.elapsed().as_secs_f64()
    );
    Ok(way)
}

/// The voxel spacing of `volume` along each index axis, mm.
fn volume_spacing(volume: &AnyVolume) -> [f64; 3] {
    firsthit_core::with_volume!(volume, v => v.spacing().to_array())
}

/// `v` to two decimals, for notes.
fn round2(v: f64) -> f64 {
    // + 0.0: no "-0".
    (v * 100.0).round() / 100.0 + 0.0
}

/// Said when a frame's eye on the centre line is out of its lumen's values (on the way from
/// an eye, or to a last point, that lies out of the lumen): such a frame starts its rays
/// outside it. The rest of the way lies in cells wholly of its class.
fn lumen_eyes(volume: &AnyVolume, iso: &IsoSet, class: firsthit_core::Class, cameras: &[Camera]) {
    let out: Vec<usize> = firsthit_core::with_volume!(volume, v => {
        let to_index = v.world_to_voxel();
        cameras
            .iter()
            .enumerate()
            .filter(|(_, c)| {
                let eye = to_index.transform_point3(c.eye()).as_vec3();
                firsthit_pipeline::start_class(v, iso, eye) != class
            })
            .map(|(i, _)| i)
            .collect()
    });
    if let (Some(first), n) = (out.first(), out.len()) {
        note!(
            "note: --follow-lumen: {n} frame(s)' eye (the first frame {first}) lie out of the lumen's values, between the eye or the last point and the lumen: their rays start outside it"
        );
    }
}

/// The fields of one frame in `--stats`.
fn frame_json(frame: &firsthit_pipeline::Frame, camera: &Camera) -> serde_json::Value {
    let s = frame.stats;
    let pixels = frame.pixels() as f64;
    serde_json::json!({
        "frame_seconds": s.seconds,
        "pixels": frame.pixels(),
        "pixels_hit": s.pixels_hit,
        "rays": s.rays,
        "ray_steps": s.ray_steps,
        "rays_per_pixel": s.rays as f64 / pixels,
        "ray_steps_per_pixel": s.ray_steps as f64 / pixels,
        "boundary_steps": s.boundary_steps,
        "steps_before_boundary": s.steps_before_boundary,
        "boundary_gaps": s.boundary_gaps,
        "octree_seconds": s.octree_seconds,
        "raster_seconds": s.raster_seconds,
        "rays_seconds": s.rays_seconds,
        "macro_cells_visited": s.macro_cells_visited,
        "macro_cells_projected": s.macro_cells_projected,
        "est_boxes": s.est_boxes,
        "est_dropped": s.est_dropped,
        "pixels_verified": s.pixels_verified,
        "holes_found": s.holes_found,
        "holes_recovered": s.holes_recovered,
        "est_seconds": s.est_seconds,
        "holes_seconds": s.holes_seconds,
        "camera": {
            "eye": camera.eye().to_array(),
            "forward": camera.forward().to_array(),
            "up": camera.up().to_array(),
            "fov_degrees": camera.fov_y_degrees(),
        },
    })
}

/// What the frames of a run add up to, for the closing line.
struct FrameTotals {
    seconds: f64,
    min_seconds: f64,
    max_seconds: f64,
    pixels: u64,
    pixels_hit: u64,
    ray_steps: u64,
}

impl Default for FrameTotals {
    fn default() -> Self {
        FrameTotals {
            seconds: 0.0,
            min_seconds: f64::INFINITY,
            max_seconds: 0.0,
            pixels: 0,
            pixels_hit: 0,
            ray_steps: 0,
        }
    }
}

impl FrameTotals {
    fn add(&mut self, frame: &firsthit_pipeline::Frame) {
        let s = frame.stats;
        self.seconds += s.seconds;
        self.min_seconds = self.min_seconds.min(s.seconds);
        self.max_seconds = self.max_seconds.max(s.seconds);
        self.pixels += frame.pixels();
        self.pixels_hit += s.pixels_hit;
        self.ray_steps += s.ray_steps;
    }
}

/// The heat map's colour for `n` local rays: black, blue, green, yellow, white at 8 and more.
fn heat(n: u16) -> [u8; 3] {
    const STOPS: [[f32; 3]; 5] = [
        [0.0, 0.0, 0.0],
        [0.1, 0.2, 0.9],
        [0.1, 0.8, 0.3],
        [0.95, 0.85, 0.1],
        [1.0, 1.0, 1.0],
    ];
    let t = (f32::from(n.min(8)) / 8.0) * 4.0;
    let i = (t.floor() as usize).min(3);
    let f = t - i as f32;
    std::array::from_fn(|c| {
        ((STOPS[i][c] + (STOPS[i + 1][c] - STOPS[i][c]) * f) * 255.0).round() as u8
    })
}

pub(crate) fn demo_name(d: Demo) -> &'static str {
    match d {
        Demo::Chest => "chest",
        Demo::Angioscopy => "angioscopy",
    }
}

fn write_file(
    path: &Path,
    f: impl FnOnce(&mut BufWriter<fs::File>) -> std::io::Result<()>,
) -> Result<()> {
    let file = fs::File::create(path).with_context(|| format!("creating {}", path.display()))?;
    let mut w = BufWriter::new(file);
    f(&mut w).with_context(|| format!("writing {}", path.display()))
}

/// [`front_view`] of whatever `points` span (a label map's groups' box), `what` named in
/// errors.
pub(crate) fn front_view_of(
    points: &[DVec3],
    what: &str,
    fov: f64,
    up: Option<DVec3>,
    w: u32,
    h: u32,
) -> Result<Camera> {
    let (eye, centre) = firsthit_pipeline::experiments::front_eye_of(points, fov, w, h);
    Camera::new(eye, centre, up.unwrap_or(DVec3::Z), fov, w, h).map_err(|e| {
        usage(format!(
            "{what}: no view of them from the front at --fov {fov:?} and {w}x{h} pixels (widen --fov or give --eye and --look-at): {e}"
        ))
    })
}

/// Frames the whole volume from the front: the eye on the anterior side (-y in LPS), looking
/// posterior, head up, far enough that the volume's world bounding box fits the view.
pub(crate) fn front_view(
    volume: &AnyVolume,
    name: &str,
    fov: f64,
    up: Option<DVec3>,
    w: u32,
    h: u32,
) -> Result<Camera> {
    firsthit_pipeline::experiments::front_view(volume, fov, up.unwrap_or(DVec3::Z), w, h).map_err(
        |e| {
            usage(format!(
                "{name}: no view of it from the front at --fov {fov:?} and {w}x{h} pixels (widen --fov or give --eye and --look-at): {e}"
            ))
        },
    )
}

/// What two output paths that name one file have in common: the file name in its folder,
/// the folder's `..` and links resolved (it exists: checked first).
fn file_key(path: &Path) -> std::path::PathBuf {
    if let Ok(file) = fs::canonicalize(path) {
        // It exists: a link to another output is that output.
        return file;
    }
    match (folder_key(path), path.file_name()) {
        (Some(dir), Some(name)) => dir.join(name),
        _ => std::path::absolute(path).unwrap_or_else(|_| path.to_path_buf()),
    }
}

/// The folder `path` names a file in, resolved.
fn folder_key(path: &Path) -> Option<std::path::PathBuf> {
    let parent = path.parent().filter(|p| !p.as_os_str().is_empty());
    fs::canonicalize(parent.unwrap_or(Path::new("."))).ok()
}

/// What an output file holds, and so the names it may have.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Written {
    /// A PNG image: `.png`.
    Png,
    /// `render`'s picture: a PNG, or an animation of its frames (`.gif`, `.apng`).
    Picture,
    /// A NumPy array: `.npy` (found by a review: `--depth d.txt` was taken).
    Npy,
    /// A volume: NIfTI-1 (`.nii`, `.nii.gz`), MetaImage (`.mha`, `.mhd`) or MGH (`.mgz`,
    /// `.mgh`, `.mgh.gz`).
    Volume,
    /// Anything (JSON statistics).
    Any,
}

/// Refuses an output path that would fail only after the work is done: a folder, a file
/// not named for what is written in it (`what`), a folder that does not exist.
pub(crate) fn check_output(flag: &str, path: &Path, what: Written) -> Result<()> {
    // Found by a review: `x.gif/` was taken for `x.gif` (a path's name drops the slash) and
    // failed once every frame was rendered.
    let slash = path
        .as_os_str()
        .to_string_lossy()
        .ends_with(std::path::is_separator);
    if path.file_name().is_none() || path.is_dir() || slash {
        return Err(usage(format!(
            "{flag} {}: that is a folder; name a file",
            path.display()
        )));
    }
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().to_lowercase())
        .unwrap_or_default();
    // Found by a review: `.png` numbered its frames `.png-000`, a name without an extension.
    if what != Written::Volume
        && what != Written::Any
        && [".png", ".gif", ".apng", ".npy"].contains(&name.as_str())
    {
        return Err(usage(format!(
            "{flag} {}: name the file before its extension",
            path.display()
        )));
    }
    let wrong = match what {
        Written::Png => {
            (!name.ends_with(".png")).then_some("the image is written as PNG: name it .png")
        }
        Written::Picture => (![".png", ".gif", ".apng"].iter().any(|e| name.ends_with(e)))
            .then_some(
                "the image is written as PNG, or with several frames as an animation, GIF or \
                 APNG: name it .png, .gif or .apng",
            ),
        Written::Npy => (!name.ends_with(".npy"))
            .then_some("the depth map is written as a NumPy array: name it .npy"),
        Written::Volume => (![".nii", ".nii.gz", ".mha", ".mhd", ".mgz", ".mgh", ".mgh.gz"]
            .iter()
            .any(|e| name.ends_with(e)))
        .then_some(
            "the volume is written as NIfTI-1, MetaImage or MGH: name it .nii or .nii.gz, .mha \
             or .mhd, or .mgz or .mgh",
        ),
        Written::Any => None,
    };
    if let Some(wrong) = wrong {
        return Err(usage(format!("{flag} {}: {wrong}", path.display())));
    }
    let parent = path.parent().filter(|p| !p.as_os_str().is_empty());
    if let Some(dir) = parent.filter(|d| !d.is_dir()) {
        return Err(usage(format!(
            "{flag} {}: the folder {} does not exist",
            path.display(),
            dir.display()
        )));
    }
    writable(path).map_err(|e| usage(format!("{flag} {}: cannot be written: {e}", path.display())))
}

/// Whether `path` can be written, tried without changing it: a file there opened to append
/// to, else one created and removed again (found by a review: a folder without write
/// permission failed only once the volume was read and rendered).
fn writable(path: &Path) -> std::io::Result<()> {
    let mut open = fs::OpenOptions::new();
    if path.exists() {
        open.append(true).open(path).map(drop)
    } else if fs::symlink_metadata(path).is_ok() {
        // A link to nothing yet: writing creates its target; not tried here.
        Ok(())
    } else {
        open.write(true).create_new(true).open(path)?;
        fs::remove_file(path)
    }
}

/// Refuses output paths that would fail or clash only after the frame is rendered: pictures
/// not named `.png` (or, for several frames, `.gif` or `.apng`), depth maps not `.npy`,
/// names that cannot be written, folders that do not exist, two outputs on one file.
fn check_outputs(args: &RenderArgs) -> Result<()> {
    let outputs = [
        ("-o", Some(&args.output), Written::Picture),
        ("--depth", args.depth.as_ref(), Written::Npy),
        ("--stats", args.stats.as_ref(), Written::Any),
        ("--heatmap", args.heatmap.as_ref(), Written::Png),
    ];
    let mut seen: Vec<(&str, std::path::PathBuf)> = Vec::new();
    for (flag, path, what) in outputs {
        let Some(path) = path else { continue };
        check_output(flag, path, what)?;
        let full = file_key(path);
        if let Some((other, _)) = seen.iter().find(|(_, p)| *p == full) {
            return Err(usage(format!(
                "{flag} {}: {other} writes that file too",
                path.display()
            )));
        }
        seen.push((flag, full));
    }
    Ok(())
}

/// Refuses, before anything is rendered, an eye beyond the range the renderers cast
/// single-precision rays from: the first such camera, described by `what(i, eye)`, e.g. the
/// frame of a fly-through, `--eye`, or the eye a default view chose (far away for a very
/// narrow image or field of view).
pub(crate) fn check_eyes(
    volume: &AnyVolume,
    name: &str,
    cameras: &[Camera],
    what: &dyn Fn(usize, [f64; 3]) -> String,
) -> Result<()> {
    let to_index = volume.voxel_to_world().inverse();
    let limit = firsthit_pipeline::MAX_INDEX_COORDINATE;
    for (i, c) in cameras.iter().enumerate() {
        let eye = to_index.transform_point3(c.eye());
        if !eye.is_finite() || eye.abs().max_element() > limit {
            return Err(usage(format!(
                "{} is at voxel index {:?} of {name}, farther than {limit} voxels from it",
                what(i, c.eye().to_array()),
                eye.to_array()
            )));
        }
    }
    Ok(())
}

/// With a fly-through or a turntable: no numbered frame name is a folder, and `--stats` (the one output not
/// numbered) is none of them.
fn check_numbered_outputs(args: &RenderArgs, frames: usize) -> Result<()> {
    let digits = crate::fly::digits(frames);
    let stats = args.stats.as_ref().map(|p| file_key(p));
    let movie = crate::anim::Format::of(&args.output);
    for (flag, path) in [
        ("-o", movie.is_none().then_some(&args.output)),
        ("--depth", args.depth.as_ref()),
        ("--heatmap", args.heatmap.as_ref()),
    ] {
        let Some(path) = path else { continue };
        // The frames' folder resolved once, not per frame.
        let folder = stats.as_ref().and_then(|_| folder_key(path));
        for i in 0..frames {
            let frame = crate::fly::numbered(path, i, digits);
            if frame.is_dir() {
                return Err(usage(format!(
                    "{flag} {}: frame {i}'s name, {}, is a folder",
                    path.display(),
                    frame.display()
                )));
            }
            let key = folder
                .as_ref()
                .zip(frame.file_name())
                .map(|(dir, name)| dir.join(name));
            if key.is_some() && key == stats {
                return Err(usage(format!(
                    "--stats {}: {flag} writes that file too (frame {i})",
                    args.stats
                        .as_ref()
                        .map(|p| p.display().to_string())
                        .unwrap_or_default()
                )));
            }
        }
    }
    Ok(())
}

/// The frames of an earlier fly-through over the same names that this one, of `frames`
/// frames, left in place: `stem-N.ext` beside `path`, of 3 digits or more, with N >= frames
/// or another number of digits than this run's (whose names it does not overwrite).
fn stale_frames(path: &Path, frames: usize) -> Vec<std::path::PathBuf> {
    let digits = crate::fly::digits(frames);
    let stem = path
        .file_stem()
        .map(|s| format!("{}-", s.to_string_lossy()))
        .unwrap_or_default();
    let ext = path
        .extension()
        .map(|e| format!(".{}", e.to_string_lossy()))
        .unwrap_or_default();
    let dir = path.parent().filter(|p| !p.as_os_str().is_empty());
    let Ok(entries) = fs::read_dir(dir.unwrap_or(Path::new("."))) else {
        return Vec::new();
    };
    let mut stale: Vec<(usize, std::path::PathBuf)> = entries
        .filter_map(|e| e.ok())
        .filter_map(|e| {
            let name = e.file_name().to_string_lossy().into_owned();
            let n = name.strip_prefix(&stem)?.strip_suffix(&ext)?;
            let i: usize = n
                .bytes()
                .all(|b| b.is_ascii_digit())
                .then(|| n.parse().ok())??;
            (n.len() >= 3 && (i >= frames || n.len() != digits)).then(|| (i, e.path()))
        })
        .collect();
    stale.sort();
    stale.into_iter().map(|(_, p)| p).collect()
}

/// Refuses, naming the volume, one too thin to hold a cell along some axis; `hint` (empty,
/// or what to do instead) ends the message.
pub(crate) fn castable(volume: &AnyVolume, name: &str, hint: &str) -> Result<()> {
    if let Some(n) = volume.dims().iter().find(|&&n| n < 2) {
        bail!(
            "{name}: dims {:?}: ray casting needs at least 2 voxels along every axis (one has {n}){hint}",
            volume.dims()
        );
    }
    Ok(())
}

/// What to do about a volume too thin to render, loaded from `path` as `info` says: a lone
/// DICOM image (found by a review: one file of a series, dragged in, was refused without a
/// word of the folder) is one slice of what its folder may hold.
pub(crate) fn thin_hint(path: &Path, info: &firsthit_io::Info) -> String {
    if info.format.starts_with("DICOM") && path.is_file() {
        let folder = path
            .parent()
            .filter(|p| !p.as_os_str().is_empty())
            .unwrap_or(Path::new("."));
        // Alone in its folder, the file's series lies elsewhere (if anywhere).
        let alone = fs::read_dir(folder)
            .map(|d| d.flatten().filter(|e| e.path() != path).take(1).count() == 0)
            .unwrap_or(false);
        if alone {
            return " (one DICOM image, alone in its folder: the series' other images, if any, \
                    are elsewhere)"
                .to_string();
        }
        // As one shell word, so that the command can be pasted (found by a review).
        let folder =
            crate::view::path_word(folder).unwrap_or_else(|_| folder.display().to_string());
        // The series by its UID, as the format names it: the folder may hold others, and
        // its largest need not be this one (found by a review).
        match info
            .format
            .strip_prefix("DICOM series ")
            .and_then(|f| f.split(' ').next())
            .filter(|uid| !uid.is_empty())
        {
            Some(uid) => format!(
                " (one DICOM image: to load the whole series, if its folder holds the rest, \
                 pass the folder with --series: {folder} --series {})",
                crate::view::shell_word(uid)
            ),
            None => {
                format!(
                    " (one DICOM image: to load the whole series, if its folder holds the rest, \
                     pass the folder, {folder})"
                )
            }
        }
    } else {
        String::new()
    }
}
