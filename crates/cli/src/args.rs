//! Command-line arguments and their parsers. Parsers reject bad values with a message that
//! names the value; clap adds the flag.

use clap::{Args, Parser, Subcommand, ValueEnum};
use firsthit_core::{MAX_FOV_DEGREES, MAX_IMAGE_SIDE, MAX_PIXELS, glam::DVec3};
use firsthit_io::{Endian, RawSpec, ScalarType};
use firsthit_pipeline::{Est, IntersectionKind, Optimisations, RendererKind};
use std::{path::PathBuf, process::ExitCode};

/// Iso-surfaces of CT and MR volumes on the CPU, by first-hit ray casting.
///
/// firsthit finds, for every pixel, the first point along its ray where the trilinearly
/// interpolated volume crosses one of the given thresholds, and shades it from the volume's
/// gradient. World coordinates are patient LPS millimetres (+x left, +y posterior,
/// +z superior).
#[derive(Debug, Parser)]
#[command(name = "firsthit", version, propagate_version = true)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
    /// Worker threads (default: one per core).
    #[arg(long, global = true, value_parser = clap::value_parser!(u16).range(1..=1024))]
    pub threads: Option<u16>,
}

/// How to read a volume file: a 4-D file's frame, a raw file's layout (all or none of
/// dims and type).
#[derive(Debug, Args, Default)]
pub struct InputArgs {
    /// Frame of a 4-D NIfTI, Analyze, NRRD, MetaImage or MGH file (a MetaImage's channel, if it has
    /// several), or volume of a DICOM series or enhanced multi-frame
    /// file that holds several at the same positions (a 4-D CT's phases, a cine MR's time
    /// points), to read: 0 first; `firsthit info` says how many a file holds. DICOM volumes
    /// are told apart by the first of TemporalPositionIndex, TemporalPositionTimeOffset,
    /// TemporalPositionIdentifier, NominalCardiacTriggerDelayTime, TriggerTime,
    /// AcquisitionNumber and an enhanced file's DimensionIndexValues other than the place in
    /// space (an enhanced diffusion MR's b-value and direction) that splits the slices into
    /// volumes of two or more at the same positions, in the order of its values
    /// [default: 0].
    #[arg(long, value_name = "N")]
    pub frame: Option<usize>,
    /// DICOM series to read (SeriesInstanceUID) when a folder or a DICOMDIR holds several
    /// [default: the largest].
    #[arg(long, value_name = "UID")]
    pub series: Option<String>,
    /// Keep only these voxels, I0:I1,J0:J1,K0:K1 (from the first index up to the second,
    /// excluded, 0 first; an end left out: to the last voxel), for a cut-away view: the cut
    /// faces are drawn where the tissue is above the threshold, and what lies beyond them
    /// shows through where it is not (e.g. lungs in a chest cut open). `firsthit info` gives
    /// the dimensions and which way the axes point.
    #[arg(long, value_name = "I0:I1,J0:J1,K0:K1", value_parser = parse_crop)]
    pub crop: Option<firsthit_io::Crop>,
    /// Read INPUT as raw voxels of X,Y,Z samples (x fastest).
    #[arg(long, value_name = "X,Y,Z", value_parser = parse_dims, requires = "raw_type")]
    pub raw_dims: Option<[usize; 3]>,
    /// Raw sample type: u8, i8, u16, i16, u32, i32, f32 or f64.
    #[arg(long, value_name = "TYPE", value_parser = parse_scalar, requires = "raw_dims")]
    pub raw_type: Option<ScalarType>,
    /// Raw byte order: little or big [default: little].
    #[arg(long, value_name = "ORDER", value_parser = parse_endian, requires = "raw_dims")]
    pub raw_endian: Option<Endian>,
    /// Raw voxel spacing in mm [default: 1,1,1].
    #[arg(long, value_name = "X,Y,Z", value_parser = parse_vec3, allow_hyphen_values = true, requires = "raw_dims")]
    pub raw_spacing: Option<DVec3>,
    /// Bytes to skip before the first raw sample [default: 0].
    #[arg(
        long,
        value_name = "BYTES",
        value_parser = parse_offset,
        allow_hyphen_values = true,
        requires = "raw_dims"
    )]
    pub raw_offset: Option<u64>,
    /// World position (LPS mm) of the centre of raw voxel 0,0,0 [default: 0,0,0].
    #[arg(long, value_name = "X,Y,Z", value_parser = parse_vec3, allow_hyphen_values = true, requires = "raw_dims")]
    pub raw_origin: Option<DVec3>,
}

impl InputArgs {
    /// The loader's options; a bad raw layout is a usage error.
    pub fn options(&self) -> anyhow::Result<firsthit_io::Options> {
        Ok(firsthit_io::Options {
            raw: self.spec().map_err(usage)?,
            frame: self.frame.unwrap_or(0),
            series: self.series.clone(),
            crop: self.crop,
        })
    }

    /// The raw layout, if --raw-dims was given.
    pub fn spec(&self) -> Result<Option<RawSpec>, String> {
        let (Some(dims), Some(scalar)) = (self.raw_dims, self.raw_type) else {
            return Ok(None);
        };
        let spacing = self.raw_spacing.unwrap_or(DVec3::ONE);
        if !spacing.is_finite() || spacing.min_element() <= 0.0 {
            return Err(format!(
                "--raw-spacing {}: spacing must be positive",
                firsthit_core::xyz(spacing)
            ));
        }
        Ok(Some(RawSpec {
            dims,
            scalar,
            endian: self.raw_endian.unwrap_or_default(),
            spacing: spacing.to_array(),
            offset: self.raw_offset.unwrap_or(0),
            origin: self.raw_origin.unwrap_or(DVec3::ZERO).to_array(),
        }))
    }
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Render iso-surfaces of a volume to a PNG, or frames of a fly-through, turntable or
    /// threshold sweep to PNGs or one animation (and optionally depth and statistics).
    #[command(long_about = RENDER_ABOUT)]
    Render(Box<RenderArgs>),
    /// Describe a volume file: format, dimensions, spacing, affine, sample type, values.
    Info(InfoArgs),
    /// Draw an axial, coronal or sagittal slice of a volume as a grey PNG, with the lines
    /// where thresholds cross it (to choose a threshold).
    #[command(long_about = SLICE_ABOUT)]
    Slice(Box<SliceArgs>),
    /// Convert a volume file to NIfTI-1 (sform and qform set), MetaImage or MGH, values as
    /// stored.
    #[command(long_about = CONVERT_ABOUT)]
    Convert(ConvertArgs),
    /// Compare two depth maps (render --depth): an error map PNG and a summary.
    #[command(long_about = DIFF_ABOUT)]
    Diff(DiffArgs),
    /// Reproduce the paper's experiments (tables 1 and 2, figure 9) on the demo phantom or a
    /// volume file, in one run: frame times, ratios, rays and steps per pixel.
    #[command(long_about = BENCH_ABOUT)]
    Bench(Box<BenchArgs>),
    /// Load a volume once and render it again after each command typed (a threshold, a turn
    /// of the camera, a step along a vessel), the PNG rewritten in place.
    #[command(long_about = VIEW_ABOUT)]
    View(Box<ViewArgs>),
}

const VIEW_ABOUT: &str = "\
Load a volume once (and build its octree once), render it, then read commands from standard
input (or, with --serve, from a web page), one per line (several joined by ';'), and render
again after each one that changes the picture. The PNG (-o) is rewritten in place each
time, whole (written beside it and renamed over it): keep it open in an image viewer that
reloads a changed file. Every frame is the one `firsthit render` gives for the same
thresholds (or label groups) and camera; `show` prints that command.

Commands:
  iso V [V ...]      thresholds (replacing the current ones, or the label groups drawn)
  label G [G ...]    a label map's groups drawn instead of thresholds, each as --label
                     takes it (17, 17,53, 1-34, a name with --label-names), a surface and
                     colour of its own (replacing the current ones)
  smooth N           the groups' masks smoothed N times (0..=8) first, as --smooth
  color RRGGBB ...   surface colours, one per threshold in ascending order (or per label
                     group, in order); alone: defaults
  orbit DEG          the eye circles the look-at point about the up direction (--up, as
                     tilt, pitch and roll turn it), to the right (negative: to the left)
  tilt DEG           the eye circles the look-at point over the top (the image's up turns
                     with it)
  roll DEG           the camera turns clockwise about its view direction (the picture
                     anticlockwise)
  turn DEG           the view turns about the eye and the up direction, to the right
                     (negative: to the left)
  pitch DEG          the view turns about the eye, upwards (negative: down)
  zoom F             the eye moves F times closer to the look-at point (F < 1: away)
  forward MM         eye and look-at move MM mm along the view direction (negative: back),
                     e.g. to fly along a vessel from inside
  eye X,Y,Z | look-at X,Y,Z | up X,Y,Z | fov DEG | size WxH
  front              the view the session began with: with --eye and --look-at that view,
                     else the volume framed from the front (at the current fov and size) or
                     the angioscopy demo's own
  renderer cell|reference | intersection fast[:K]|exact|trivial
  orientation on|off the picture's edges labelled with the patient directions they face
                     (R, L, A, P, S, I), as --orientation
  pick X Y           the surface point under pixel X Y (column, row; 0 0 is the top left):
                     where it is (LPS mm), its threshold (or label group) and its
                     distance from the eye
  measure X1 Y1 X2 Y2
                     the straight distance (mm) between the surface points under two
                     pixels, e.g. a vessel's width from wall to wall
  center X Y         look at the surface point under pixel X Y (the eye stays), so that
                     orbit, tilt and zoom then go about it
  crop I0:I1,J0:J1,K0:K1 | crop off
                     a cut-away: only those voxels of the volume as loaded (as --crop), the
                     camera kept; off: the whole volume again
  frame N            frame N (0 first) of a 4-D NIfTI, NRRD, MetaImage or MGH file (diffusion
                     MR, a sequence) or of a DICOM series or multi-frame file of several
                     volumes (a 4-D CT's phases), read from the file, the camera and
                     crop kept
  series UID         another DICOM series of the folder or DICOMDIR (SeriesInstanceUID; the
                     warning at the start names the others), read from its first frame, the
                     camera and crop kept
  save OUT.png       a copy of the current picture (the rest of the line, up to a ';', is
                     the name)
  slice axial|coronal|sagittal OUT.png
                     the plane through the look-at point as `firsthit slice` draws it (the
                     thresholds' lines or the label groups' outlines in their surfaces'
                     colours, the point marked), and
                     the command that draws it (the rest of the line, up to a ';', is the
                     name)
  show               the `firsthit render` command for the current picture
  help, quit         (end of input quits too)

Angles are within -360..=360 degrees. Turns keep the camera whole: the opposite turn
undoes one. Lines starting with '#' are comments; lines are at most 4096 bytes. At a
terminal (or with --keep-going) a bad command is reported and the session goes on with the
view as it was (what the line's earlier commands changed is drawn); from a pipe or a file
the first bad command ends it with its line number (exit code 2). With --keep-going the
exit code is 0 at the end of the input whatever was refused; a failure while working (the
PNG cannot be written) ends the session with exit code 1.

With --serve the commands come from a web page instead (open the address the note gives):
the picture, a slider per threshold (or the label groups, each to leave out, a box to add
one and the smoothing), a slice through the point looked at (its Slice menu), drag to
orbit (or, from inside, to look about), the wheel to zoom (or fly), a click to pick, keys
W/S to fly, and a command line for the rest.

With --label (instead of --iso) a label map's groups are drawn, as render --label draws
them, each a surface of its own colour; `label` changes them, `iso` goes to thresholds.

Examples:
  firsthit view lung1_image.nrrd --iso 250 -o view.png
  firsthit view lung1_image.nrrd --iso 250 --serve
  firsthit view --demo angioscopy -o inside.png
  firsthit view aseg.mgz --label-names FreeSurferColorLUT.txt --label Left-Hippocampus \\
      --label 53 --smooth 1 --serve
  printf 'iso 450\\norbit 30; zoom 1.5\\nsave turned.png\\n' | firsthit view --demo chest -o view.png";

/// `firsthit view`: the volume and the first frame's camera and thresholds.
#[derive(Debug, Args)]
pub struct ViewArgs {
    /// Volume to view: a DICOM file, folder or DICOMDIR, NRRD, MetaImage, MGH, NIfTI-1/2 or raw voxels, as
    /// for `render`.
    pub input: Option<PathBuf>,
    #[command(flatten)]
    pub raw: InputArgs,
    /// View a built-in volume and camera instead of a file.
    #[arg(long, value_enum)]
    pub demo: Option<Demo>,
    /// First iso threshold(s), repeat for several [demo defaults: chest 200, angioscopy 150
    /// and 1100].
    #[arg(long = "iso", value_name = "VALUE", value_parser = parse_iso, allow_hyphen_values = true)]
    pub iso: Vec<f32>,
    /// First eye position in world mm, X,Y,Z. Needs --look-at.
    #[arg(long, value_name = "X,Y,Z", value_parser = parse_vec3, allow_hyphen_values = true)]
    pub eye: Option<DVec3>,
    /// First point looked at, in world mm. Needs --eye.
    #[arg(long, value_name = "X,Y,Z", value_parser = parse_vec3, allow_hyphen_values = true)]
    pub look_at: Option<DVec3>,
    /// Upward direction of the image [default: 0,0,1; 0,-1,0 in the built-in angioscopy
    /// view].
    #[arg(long, value_name = "X,Y,Z", value_parser = parse_vec3, allow_hyphen_values = true)]
    pub up: Option<DVec3>,
    /// Vertical field of view in degrees [default: 30; 90 in the built-in angioscopy view].
    #[arg(long, value_name = "DEG", value_parser = parse_fov, allow_hyphen_values = true)]
    pub fov: Option<f64>,
    /// Image size in pixels, WxH: each side 1..=16384, at most 67108864 (8192x8192) pixels.
    #[arg(long, value_name = "WxH", default_value = "512x512", value_parser = parse_size, allow_hyphen_values = true)]
    pub size: (u32, u32),
    /// Renderer: cell or reference (the same image).
    #[arg(long, default_value = "cell", value_parser = parse_renderer)]
    pub renderer: RendererKind,
    /// Ray/iso-surface intersection: fast[:K], exact or trivial, as for `render`.
    #[arg(long, default_value = "fast:2", value_parser = parse_intersection)]
    pub intersection: IntersectionKind,
    /// Surface colour per threshold (ascending order), as hex RRGGBB; repeat for several.
    #[arg(long = "color", value_name = "RRGGBB", value_parser = parse_hex_color)]
    pub colors: Vec<String>,
    /// Label the picture's edges with the patient directions they face, as `render
    /// --orientation` does (the `orientation on|off` command switches it).
    #[arg(long)]
    pub orientation: bool,
    /// A segmentation's labels to draw instead of --iso, as `render --label` takes them
    /// (17, 17,53, 1-34, or names with --label-names): each group its own surface and
    /// colour, at most 16; the `label` command changes them.
    #[arg(long = "label", value_name = "L[,L|A-B...]", value_parser = crate::labels::parse_group, allow_hyphen_values = true, conflicts_with = "iso")]
    pub labels: Vec<crate::labels::Group>,
    /// With --label: a label table naming the labels, as `render --label-names` takes it.
    #[arg(long, value_name = "FILE")]
    pub label_names: Option<PathBuf>,
    /// With --label: smooth each group's mask N times first, as `render --smooth` does (the
    /// `smooth` command changes it).
    #[arg(long, value_name = "N", default_value_t = 0, value_parser = clap::value_parser!(u32).range(0..=8))]
    pub smooth: u32,
    /// The PNG, rewritten after every command that changes the picture (optional with
    /// --serve).
    #[arg(short, long, value_name = "OUT.png", required_unless_present = "serve")]
    pub output: Option<PathBuf>,
    /// Serve the view to a web browser instead of reading commands from standard input: a
    /// page at the address printed, http://ADDR/?token=... (the token new each session),
    /// with the picture, a slider per threshold (or the label groups), a slice through the
    /// point looked at, the mouse to turn and zoom, keys to fly, and a command line
    /// [default address: 127.0.0.1:8080; port 0: any free port].
    #[arg(long, value_name = "ADDR", num_args = 0..=1, require_equals = true,
          default_missing_value = "127.0.0.1:8080")]
    pub serve: Option<String>,
    /// Report a bad command and read on, as at a terminal (from a pipe or a file the first
    /// bad command otherwise ends the session).
    #[arg(long, conflicts_with = "serve")]
    pub keep_going: bool,
}

const BENCH_ABOUT: &str = "\
Reproduce the paper's three experiments (section 3) in one process, so that every ratio
compares frames rendered under the same machine load:

  table 2   one frame from inside a vessel: local rays and ray steps per pixel of the
            reference, the plain cell-based renderer, with macro-cell trimming (mt), and with
            trimming and early scan-line termination (est, with everything else on);
  figure 9  frame times of the reference and the cell-based renderer over a threshold sweep
            (--sweep, default 0 to 1100 HU in steps of 100), view from outside (the front);
  table 1   a fly-through (--frames, default 50): minimum, maximum and mean frame time of
            both renderers.

Without a volume file the demo chest phantom is used, with the eye in the stented aorta
(thresholds 150 and 1100 HU) and a fly-through down the aorta. With a file, --eye and
--look-at place the inside frame (table 2) and the fly-through, which runs from --eye to
--path-to (default: --look-at) looking along --look-at minus --eye; without them only
figure 9 runs. Results go to -o DIR: report.txt, table2.csv, figure9.csv, figure9.png,
table1.csv. The machine, the thread count (--threads, before the subcommand) and the build
profile are printed with them.

Examples:
  firsthit --threads 1 bench -o bench-demo
  firsthit --threads 1 bench lung1_image.nrrd --eye 0,-164.2,-560 --look-at 6.8,-147.1,-592.5 \\
      --up 0,-1,0 --inside-iso -500 -o bench-lung   (down the trachea)";

#[derive(Debug, Args)]
pub struct BenchArgs {
    /// Volume file [default: the demo chest phantom].
    pub input: Option<PathBuf>,
    #[command(flatten)]
    pub raw: InputArgs,
    /// Output folder (created if missing).
    #[arg(short, long, value_name = "DIR", default_value = "bench")]
    pub output: PathBuf,
    /// Eye of the inside frame and start of the fly-through, world mm X,Y,Z.
    #[arg(long, value_name = "X,Y,Z", value_parser = parse_vec3, allow_hyphen_values = true)]
    pub eye: Option<DVec3>,
    /// Where the inside frame looks, world mm.
    #[arg(long, value_name = "X,Y,Z", value_parser = parse_vec3, allow_hyphen_values = true)]
    pub look_at: Option<DVec3>,
    /// Where the fly-through ends [default: --look-at; the demo: 80 mm down the aorta].
    #[arg(long, value_name = "X,Y,Z", value_parser = parse_vec3, allow_hyphen_values = true)]
    pub path_to: Option<DVec3>,
    /// Image up of the inside frames [default: 0,0,1; the demo: anterior].
    #[arg(long, value_name = "X,Y,Z", value_parser = parse_vec3, allow_hyphen_values = true)]
    pub up: Option<DVec3>,
    /// Field of view of the inside frames, degrees [default: 90].
    #[arg(long, value_name = "DEG", value_parser = parse_fov, allow_hyphen_values = true)]
    pub fov: Option<f64>,
    /// Thresholds of the inside frames; repeat for several [the demo: 150 and 1100].
    #[arg(long = "inside-iso", value_name = "VALUE", value_parser = parse_iso, allow_hyphen_values = true)]
    pub inside_iso: Vec<f32>,
    /// Threshold sweep of figure 9, FROM:TO:STEP (450 and 1100, the thresholds the paper
    /// quotes, are always added).
    #[arg(long, value_name = "FROM:TO:STEP", default_value = "0:1100:100", value_parser = parse_sweep, allow_hyphen_values = true)]
    pub sweep: Sweep,
    /// Frames of the fly-through (table 1) [default: 50].
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(2..=10000))]
    pub frames: Option<u32>,
    /// Renders per frame and configuration; the median time is kept.
    #[arg(long, value_name = "N", default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=100))]
    pub runs: u32,
    /// Image size in pixels, WxH: each side 1..=16384, at most 67108864 (8192x8192) pixels.
    #[arg(long, value_name = "WxH", default_value = "512x512", value_parser = parse_size, allow_hyphen_values = true)]
    pub size: (u32, u32),
    /// Cell-based renderer: macro-cell edge in cells (4..=16) along the finest-spaced axis;
    /// an axis with 2, 4, 8 times coarser voxels gets a half, a quarter, an eighth of it (at
    /// least 1), e.g. 8x8x1 for 0.57 mm pixels and 5 mm slices.
    #[arg(long, value_name = "N", default_value_t = 8, value_parser = clap::value_parser!(u32).range(4..=16))]
    pub macro_cell: u32,
    /// Intersection method of both renderers (trivial, fast, fast:K, exact).
    #[arg(long, default_value = "fast:2", value_parser = parse_intersection)]
    pub intersection: IntersectionKind,
    /// Early scan-line termination of the cell-based renderer: sound or paper.
    #[arg(long, value_name = "MODE", default_value = "sound", value_parser = parse_est)]
    pub est: Est,
    /// Only draw DIR/figure9.png again from DIR/figure9.csv of an earlier run.
    #[arg(long, value_name = "DIR", conflicts_with = "input")]
    pub replot: Option<PathBuf>,
}

/// The thresholds of a sweep.
#[derive(Debug, Clone)]
pub struct Sweep(pub Vec<f32>);

/// A threshold sweep FROM:TO:STEP, as its values: FROM + i STEP up to TO (allowing for
/// decimal steps that binary floating point holds a little off, so 0.1:0.5:0.1 ends at 0.5),
/// worked out in f64, each then the nearest f32; at most 1000, no two the same in f32.
fn parse_sweep(s: &str) -> Result<Sweep, String> {
    let parts: Vec<&str> = s.split(':').collect();
    let [from, to, step] = parts[..] else {
        return Err(format!("{s}: expected FROM:TO:STEP, e.g. 0:1100:100"));
    };
    let num = |v: &str| {
        let x: f64 = v
            .trim()
            .parse()
            .map_err(|_| format!("{s}: {v:?} is not a number"))?;
        if !x.is_finite() {
            Err(format!("{s}: {v} is not a finite number"))
        } else if let Some(problem) = threshold_problem(x, x as f32) {
            Err(format!("{s}: {v} {problem}"))
        } else {
            Ok(x)
        }
    };
    let (from, to, step) = (num(from)?, num(to)?, num(step)?);
    if step <= 0.0 || to < from {
        return Err(format!("{s}: need FROM <= TO and STEP > 0"));
    }
    // Whole steps from FROM to TO: a quotient a rounding short of a whole number reaches TO.
    let q = (to - from) / step;
    let steps = if (q - q.round()).abs() <= 1e-9 * q.round().max(1.0) {
        q.round()
    } else {
        q.floor()
    };
    if steps >= 1000.0 {
        return Err(format!(
            "{s}: {} thresholds; at most 1000",
            if steps < 1e15 {
                format!("{}", steps + 1.0)
            } else {
                format!("{:.3e}", steps + 1.0)
            }
        ));
    }
    let n = steps as usize + 1;
    let values: Vec<f32> = (0..n)
        .map(|i| (from + step * i as f64).min(to) as f32)
        .collect();
    if let Some(w) = values.windows(2).find(|w| w[0] >= w[1]) {
        return Err(format!(
            "{s}: the threshold {} comes twice: the step is finer than f32 resolves there",
            w[0]
        ));
    }
    Ok(Sweep(values))
}

const DIFF_ABOUT: &str = "\
Compare two depth maps written by `firsthit render --depth` (the same camera and size),
as the paper's figure 4 compares intersection methods. The error map shows, per pixel, the
depth difference in mm: black where the two agree, through red and yellow to white at
--scale mm or more; magenta where only one of the two hit a surface; the background where
neither did. A summary line gives the pixels compared, how many hit in only one, and the
median, 99th percentile and largest difference.

Example:
  firsthit render --demo chest --iso 450 --intersection exact --depth exact.npy -o exact.png
  firsthit render --demo chest --iso 450 --intersection trivial --depth trivial.npy -o t.png
  firsthit diff exact.npy trivial.npy -o error.png";

#[derive(Debug, Args)]
pub struct DiffArgs {
    /// The first depth map (.npy, f32, +inf where nothing was hit).
    pub a: PathBuf,
    /// The second depth map, of the same size.
    pub b: PathBuf,
    /// The error map to write.
    #[arg(short, long, value_name = "OUT.png")]
    pub output: PathBuf,
    /// The difference (mm) shown white; default: the largest difference.
    #[arg(long, value_name = "MM", value_parser = parse_scale, allow_hyphen_values = true)]
    pub scale: Option<f32>,
}

const CONVERT_ABOUT: &str = "\
Convert a volume file to NIfTI-1 (.nii, or .nii.gz compressed), MetaImage (.mha, its data
attached and zlib-compressed, or .mhd, its data raw in NAME.raw beside it) or FreeSurfer's
MGH (.mgz gzipped, or .mgh), as the output's name says.

A NIfTI output has sform and qform set from the volume's affine, turned from firsthit's LPS to
NIfTI's RAS, with the code of the input's space: 1 (scanner) but for a NIfTI input in an
aligned (2), Talairach (3), MNI-152 (4) or template (5) space; an input that does not say
how it lies is written as scanner coordinates, aloud. Voxel values are written as firsthit holds them: integer
types stay integer (u8, i16, u16); scl_slope/scl_inter of a NIfTI input are already applied
(scaled values that are all whole numbers in the i16 range, as an intercept-only CT's, are
stored as i16; any others as f32), so the output's slope is 1.
A sheared affine (a gantry tilt) is kept exactly in the sform, with the qform unset; readers
that need orthogonal axes (ITK, 3D Slicer) refuse such a file. --deshear resamples it
(trilinear) onto an orthogonal grid that reaches over the whole scan: rows and slices kept,
the slice axis turned onto the slices' normal, voxels beyond the scan set to its smallest
value. A volume without such a shear is written as it is.
MetaImage, ITK's format (3D Slicer, elastix), has the LPS affine as ITK's direction, spacing
and origin; it has no field for the space the coordinates are in, and keeps a shear as it is
(ITK reads it; --deshear for tools that assume orthogonal axes).
MGH has the affine as FreeSurfer's voxel sizes, unit directions and centre (RAS, in f32), the
scan parameters unknown (0); like MetaImage, it has no field for the space and keeps a shear.
The file is written to a temporary name beside OUT and renamed into place; an existing OUT
(or a .mhd's .raw) is kept unless --force.";

#[derive(Debug, Args)]
pub struct ConvertArgs {
    /// Volume: a DICOM file, folder or DICOMDIR, NRRD (.nrrd, .nhdr), MetaImage (.mha,
    /// .mhd), FreeSurfer MGH (.mgh, .mgz), NIfTI-1/2, Analyze 7.5 or raw
    /// voxels (with --raw-dims and --raw-type).
    pub input: PathBuf,
    /// Output file: NIfTI-1 (OUT.nii, OUT.nii.gz), MetaImage (OUT.mha, OUT.mhd) or MGH
    /// (OUT.mgz, OUT.mgh).
    #[arg(
        short,
        long,
        value_name = "OUT.nii[.gz]|OUT.mha|OUT.mhd|OUT.mgz|OUT.mgh"
    )]
    pub output: PathBuf,
    /// Replace OUT if it exists.
    #[arg(long)]
    pub force: bool,
    /// Resample a sheared volume (a gantry tilt) onto an orthogonal grid, for readers that
    /// refuse a shear.
    #[arg(long)]
    pub deshear: bool,
    #[command(flatten)]
    pub raw: InputArgs,
}

#[derive(Debug, Args)]
pub struct InfoArgs {
    /// Volume: a DICOM file, folder or DICOMDIR, NRRD (.nrrd, .nhdr), MetaImage (.mha,
    /// .mhd), FreeSurfer MGH (.mgh, .mgz), NIfTI-1/2 (.nii,
    /// .nii.gz, .hdr/.img), Analyze 7.5 (.hdr/.img) or raw voxels (with --raw-dims and
    /// --raw-type).
    pub input: PathBuf,
    #[command(flatten)]
    pub raw: InputArgs,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
    /// List the values as a label map's labels, each with how many voxels hold it, to choose
    /// `render --label` from (a float map's values rounded as render rounds them, said; a
    /// value not finite or beyond -16777216..=16777216, or more than 65536 of them, says it
    /// is no label map).
    #[arg(long)]
    pub labels: bool,
    /// With --labels: a label table (as `render --label-names` takes it) whose names are
    /// listed beside the labels.
    #[arg(long, value_name = "FILE", requires = "labels")]
    pub label_names: Option<PathBuf>,
}

const RENDER_ABOUT: &str = "\
Render iso-surfaces of a volume to a PNG (or, with several frames, an animation).

A ray from the eye through each pixel stops where the interpolated value first leaves the
class it started in (the thresholds split the value range into classes). From outside the
volume a ray starts below every threshold, like air; with the eye inside, it starts in the
class of the value there (blood inside a vessel, between a wall and a stent threshold).
Each threshold has its own colour.

Without a camera the whole volume is framed from the front (anterior, head up). The demo
volume's centre is the world origin; it spans +-179 mm in x and y and +-132.5 mm in z, and
its stented aorta runs along z through x = 30, y = 38 (stent from z = -40 to 40).

With --fly-through (virtual angioscopy) the eye flies from --eye through the given points,
and --frames frames are written as OUT-000.png, OUT-001.png, ...; with --follow-lumen it
keeps to the middle of the vessel between them. With --turntable N the eye circles the
volume (or the point looked at) in N frames, to show it from all round. With --iso-sweep one
frame per threshold goes into a contact sheet, to choose a threshold by eye. Any of these
writes one animation instead with -o OUT.gif or -o OUT.apng (--fps, default 10). With
--label (instead of --iso) a segmentation's structures are drawn, each group of labels a
surface of its own colour.

Examples:
  firsthit render --demo chest -o chest.png
  firsthit render lung1_image.nrrd --iso 250 -o lung1.png
  firsthit render --demo chest --iso 450 --stats s.json -o bone.png
  firsthit render --demo angioscopy --depth depth.npy -o inside.png
  firsthit render --demo chest --iso-sweep 100:1100:100 --size 256x256 -o sheet.png
  firsthit render --demo angioscopy --frames 50 -o fly.png   (fly-000.png ... fly-049.png)
  firsthit render ct.nrrd --iso 150 --eye 30,38,36 --fly-through 30,38,0 \\
      --fly-through 36,30,-40 --frames 80 -o fly.png
  firsthit render --demo angioscopy --eye 6,-26,40 --fly-through 30,38,-30 \\
      --follow-lumen --frames 100 -o arch.png   (up the aorta, over its arch, down)
  firsthit render --demo chest --turntable 36 --size 256x256 -o spin.gif
  firsthit render --demo angioscopy --frames 50 -o fly.apng --fps 20
  firsthit render --demo chest --iso-sweep 0:1100:100 -o sweep.gif --fps 2
  firsthit render aseg.mgz --label 17 --label 53 --smooth 1 -o hippocampi.png
  firsthit render aseg.mgz --label-names FreeSurferColorLUT.txt \\
      --label Left-Hippocampus --label Right-Hippocampus --turntable 36 -o spin.gif";

const SLICE_ABOUT: &str = "\
Draw a slice of a volume as a grey PNG, as a radiology viewer shows one: axial from the
feet (the patient's right on the left of the picture, anterior up), coronal from the front
(superior up) or sagittal from the patient's left (anterior on the left). The plane is the
patient's (world LPS axes), whatever way the voxels lie, through the middle voxel slice,
--at X,Y,Z or voxel slice --index N. Each pixel's centre is sampled by the trilinear
interpolant the renderers cast through (--nearest: its nearest voxel, for a label map),
in pixels of the finest voxel spacing (--pixel); in a voxel slice's own plane each pixel is
a voxel centre. A lone DICOM image is drawn too. The grey is --window C,W, else a DICOM
series' own window, else the slice's 1st to 99th percentile.

With --iso, the pixels at or above a threshold next to one below it (left, right, above or
below) are drawn in a colour of the threshold's own (red, blue, green, ... in ascending
order, or --color): where its surface cuts the slice, to see what a threshold takes (the
vessel wall at 150 HU? every strut of the stent at 1100?) before rendering it.

Examples:
  firsthit slice lung1_image.nrrd --window -600,1500 -o lung.png
  firsthit slice --demo chest --plane sagittal --at 30,38,0 --iso 150 --iso 1100 -o aorta.png
  firsthit slice --demo chest --at 30,38,0 --extent 40 --iso 150 --iso 1100 -o stent.png
  firsthit slice ct.nii.gz --plane coronal --index 200 --window 40,400 --orientation -o c.png";

/// Which patient plane `slice` draws.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Plane {
    /// Across the body's axis, from the feet: the patient's right on the left, anterior up.
    Axial,
    /// From the front: the patient's right on the left, superior up.
    Coronal,
    /// From the patient's left: anterior on the left, superior up.
    Sagittal,
}

/// `firsthit slice`: the volume, the plane and how it is drawn.
#[derive(Debug, Args)]
pub struct SliceArgs {
    /// Volume: a DICOM file, folder or DICOMDIR, NRRD, MetaImage, MGH, NIfTI-1/2, Analyze
    /// or raw voxels, as for `render`.
    pub input: Option<PathBuf>,
    #[command(flatten)]
    pub raw: InputArgs,
    /// Slice the built-in chest CT instead of a file (chest and angioscopy are the same
    /// volume).
    #[arg(long, value_enum)]
    pub demo: Option<Demo>,
    /// The plane: axial, coronal or sagittal.
    #[arg(long, value_enum, default_value = "axial")]
    pub plane: Plane,
    /// A point the plane goes through, world mm X,Y,Z (a point `view`'s pick gives)
    /// [default: the middle voxel slice's centre].
    #[arg(long, value_name = "X,Y,Z", value_parser = parse_vec3, allow_hyphen_values = true, conflicts_with = "index")]
    pub at: Option<DVec3>,
    /// The plane through the centre of voxel slice N (0 first) of the voxel axis nearest
    /// the plane's normal, at the middle of the other two (`firsthit info` gives the
    /// dimensions).
    #[arg(long, value_name = "N")]
    pub index: Option<usize>,
    /// Grey levels: C,W, the window's centre and width in the volume's units, black at
    /// C - W/2 rising to white at C + W/2 (CT: 40,400 soft tissue, -600,1500 lung, 300,1500
    /// bone) [default: a DICOM series' own WindowCenter and WindowWidth, else the slice's
    /// 1st to 99th percentile].
    #[arg(long, value_name = "C,W", value_parser = parse_window, allow_hyphen_values = true)]
    pub window: Option<(f64, f64)>,
    /// A threshold whose line across the slice is drawn, in the volume's units; repeat for
    /// several.
    #[arg(long = "iso", value_name = "VALUE", value_parser = parse_iso, allow_hyphen_values = true)]
    pub iso: Vec<f32>,
    /// Outline a label map's group (as render --label takes one: 17, 17,53, 1-34, a name
    /// with --label-names): the pixels whose nearest voxel of the label map (--labels, else
    /// the volume itself) holds one of its labels, next to one that does not, in the
    /// group's colour; repeat for several (at most 16), to check a segmentation on its
    /// image.
    #[arg(long = "label", value_name = "L[,L|A-B...]", value_parser = crate::labels::parse_group, allow_hyphen_values = true)]
    pub labels: Vec<crate::labels::Group>,
    /// The label map (FreeSurfer's aseg.mgz, an atlas, TotalSegmentator's output) whose
    /// --label groups are outlined, on any grid (looked up at each pixel's world point)
    /// [default: the volume sliced].
    #[arg(long = "labels", value_name = "FILE", requires = "labels")]
    pub label_map: Option<PathBuf>,
    /// With --label: a label table naming the labels, as render --label-names takes it (its
    /// colours too).
    #[arg(long, value_name = "FILE")]
    pub label_names: Option<PathBuf>,
    /// Line colour per threshold (ascending order), then per --label group, as hex RRGGBB
    /// [default: a label table's, else red, blue, green, orange, purple, ...].
    #[arg(long = "color", value_name = "RRGGBB", value_parser = parse_color)]
    pub colors: Vec<[f32; 3]>,
    /// Only a square MM mm wide about the plane's point (--at, or the volume's centre), to
    /// look closely (a stent: --extent 40) [default: the whole volume].
    #[arg(long, value_name = "MM", value_parser = parse_extent)]
    pub extent: Option<f64>,
    /// Pixel size in mm [default: the finest voxel spacing; with --extent, 512 pixels
    /// across].
    #[arg(long, value_name = "MM", value_parser = parse_pixel)]
    pub pixel: Option<f64>,
    /// Mark this point (world mm X,Y,Z) with a small yellow cross where it falls in the
    /// picture (as `view` marks its look-at point).
    #[arg(long, value_name = "X,Y,Z", value_parser = parse_vec3, allow_hyphen_values = true)]
    pub mark: Option<DVec3>,
    /// Each pixel the value of its nearest voxel, not interpolated: for a label map, whose
    /// labels must not blend.
    #[arg(long)]
    pub nearest: bool,
    /// Label the picture's edges with the patient directions they face (as render does).
    #[arg(long)]
    pub orientation: bool,
    /// Output PNG.
    #[arg(short, long, value_name = "OUT.png")]
    pub output: PathBuf,
}

/// `--window C,W`: a finite centre and a positive, finite width.
pub fn parse_window(s: &str) -> Result<(f64, f64), String> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    let [c, w] = parts[..] else {
        return Err(format!("{s:?} is not C,W (a window's centre and width)"));
    };
    let number = |t: &str| t.parse::<f64>().ok().filter(|v| v.is_finite());
    match (number(c), number(w)) {
        (Some(c), Some(w)) if w > 0.0 => Ok((c, w)),
        (Some(_), Some(_)) => Err(format!("{s:?}: the width {w} is not positive")),
        _ => Err(format!("{s:?} is not C,W of two finite numbers")),
    }
}

/// `--extent MM`: a width from a micrometre to 10 m.
pub fn parse_extent(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(v) if (1e-3..=1e4).contains(&v) => Ok(v),
        _ => Err(format!("{s:?} is not a width in mm from 0.001 to 10000")),
    }
}

/// `--pixel MM`: a pixel size from a micrometre to a metre.
pub fn parse_pixel(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(v) if (1e-3..=1e3).contains(&v) => Ok(v),
        _ => Err(format!(
            "{s:?} is not a pixel size in mm from 0.001 to 1000"
        )),
    }
}

/// Built-in volumes and views.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Demo {
    /// Synthetic chest CT (512x512x266, i16 HU) with a stented aorta, seen from the front.
    Chest,
    /// The same CT, eye inside the stented aorta: vessel wall and stent struts.
    Angioscopy,
}

#[derive(Debug, Args)]
pub struct RenderArgs {
    /// Volume to render: a DICOM file or folder (searched recursively; the largest series,
    /// or --series), a DICOMDIR (the files it lists), NRRD (.nrrd, .nhdr), MetaImage (.mha,
    /// .mhd), FreeSurfer MGH (.mgh, .mgz), NIfTI-1/2 (.nii,
    /// .nii.gz, .hdr/.img), Analyze 7.5 (.hdr/.img) or raw voxels (with --raw-dims and
    /// --raw-type).
    pub input: Option<PathBuf>,
    #[command(flatten)]
    pub raw: InputArgs,
    /// Render a built-in volume and camera instead of a file.
    #[arg(long, value_enum)]
    pub demo: Option<Demo>,
    /// Iso threshold in the volume's units (HU for CT); repeat for several surfaces.
    /// Demo defaults: chest 200 (bone and contrast-filled aorta), angioscopy 150 and 1100
    /// (vessel wall and stent).
    #[arg(long = "iso", value_name = "VALUE", value_parser = parse_iso, allow_hyphen_values = true)]
    pub iso: Vec<f32>,
    /// A segmentation's labels to draw (a label map: FreeSurfer's aseg.mgz, an atlas,
    /// TotalSegmentator's output): the voxels holding one of these values (whole numbers and
    /// ranges, e.g. 17, 17,53 or 1-34; a float map's values rounded) as one surface, at the
    /// boundary halfway between their centres and their neighbours'; names too, with
    /// --label-names. Repeat for several surfaces, at most 16, each in its own colour
    /// (--color, the table's, or 16 defaults), framed together by the default views; instead
    /// of --iso.
    #[arg(long = "label", value_name = "L[,L|A-B...]", value_parser = crate::labels::parse_group, allow_hyphen_values = true, conflicts_with_all = ["iso", "iso_sweep", "follow_lumen"])]
    pub labels: Vec<crate::labels::Group>,
    /// With --label: a label table naming the labels (`17 Left-Hippocampus 220 216 20 0` a
    /// line, as FreeSurfer's FreeSurferColorLUT.txt and 3D Slicer's colour tables write it;
    /// MRIcron's atlas .txt; ITK-SNAP's label descriptions), so that --label takes names
    /// (--label Left-Hippocampus, in any case) and each group without a --color takes its
    /// first label's colour from the table where it gives one.
    #[arg(long, value_name = "FILE")]
    pub label_names: Option<PathBuf>,
    /// With --label: smooth each group's mask N times (a 1-2-1 filter along each axis, in
    /// voxels) before its surface is drawn, halfway up the smoothed mask: rounder surfaces
    /// than the voxels' steps, about where they were, but a part a voxel thin is lost (0:
    /// the mask's own surface).
    #[arg(long, value_name = "N", default_value_t = 0, value_parser = clap::value_parser!(u32).range(0..=8))]
    pub smooth: u32,
    /// Eye position in world mm, X,Y,Z. Needs --look-at (or --fly-through).
    #[arg(long, value_name = "X,Y,Z", value_parser = parse_vec3, allow_hyphen_values = true)]
    pub eye: Option<DVec3>,
    /// Point the eye looks at, in world mm. Needs --eye.
    #[arg(long, value_name = "X,Y,Z", value_parser = parse_vec3, allow_hyphen_values = true)]
    pub look_at: Option<DVec3>,
    /// Upward direction of the image [default: 0,0,1, superior; 0,-1,0, anterior, in the
    /// built-in angioscopy view; in a fly-through, the first clear of the path's legs and
    /// views of: anterior, superior, left if the path runs along the body's axis, else
    /// superior, anterior, left: see the README].
    #[arg(long, value_name = "X,Y,Z", value_parser = parse_vec3, allow_hyphen_values = true)]
    pub up: Option<DVec3>,
    /// Vertical field of view in degrees, up to 170 [default: 30; 90 in the built-in
    /// angioscopy view, i.e. --demo angioscopy without --eye, and in fly-throughs].
    #[arg(long, value_name = "DEG", value_parser = parse_fov, allow_hyphen_values = true)]
    pub fov: Option<f64>,
    /// Image size in pixels, WxH: each side 1..=16384, at most 67108864 (8192x8192) pixels.
    #[arg(long, value_name = "WxH", default_value = "512x512", value_parser = parse_size, allow_hyphen_values = true)]
    pub size: (u32, u32),
    /// Threshold sweep, FROM:TO:STEP (e.g. 100:1100:100): one frame per threshold, from the
    /// same camera, written as one contact sheet (-o), each tile labelled with its threshold,
    /// or as an animation of them (-o OUT.gif or OUT.apng); for choosing a threshold. The
    /// octree is built once for all of them.
    #[arg(long, value_name = "FROM:TO:STEP", value_parser = parse_sweep, allow_hyphen_values = true, conflicts_with_all = ["iso", "fly_through", "frames"])]
    pub iso_sweep: Option<Sweep>,
    /// Fly-through: from --eye, the eye moves at constant speed through these points in
    /// turn (repeat the flag for a path along a vessel), looking --look-ahead mm ahead along
    /// the path (instead of at --look-at). The frames are written as OUT-000.png,
    /// OUT-001.png, ... (more digits from 1001 frames on; --depth and --heatmap alike;
    /// --stats holds every frame).
    #[arg(long = "fly-through", value_name = "X,Y,Z", value_parser = parse_vec3, allow_hyphen_values = true)]
    pub fly_through: Vec<DVec3>,
    /// Frames of the fly-through [default: 50]. With --demo angioscopy and no --eye, the
    /// demo's fly-through: 80 mm down the aorta, through the stent.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(2..=100_000))]
    pub frames: Option<u32>,
    /// How far ahead along the path a fly-through frame looks, in mm [default: 10].
    #[arg(long, value_name = "MM", value_parser = parse_look_ahead, allow_hyphen_values = true)]
    pub look_ahead: Option<f64>,
    /// Fly-through along the vessel the eye is in: from --eye through each --fly-through
    /// point in turn along a centre line of the lumen instead of straight legs (the cheapest
    /// way through its voxels, each mm costing one over the squared distance from the wall,
    /// smoothed; but for its first and last step it never leaves the lumen's values; it
    /// passes through each waypoint, or its voxel). The lumen is the region a ray from the
    /// eye starts in: the voxels in the eye's gap between thresholds (contrast-filled blood
    /// between the wall's and a stent's threshold) connected to it through their faces. A
    /// point out of the lumen but within 3 of the finest voxel spacing of it (or of a lumen
    /// voxel of its own cell) is moved to its nearest lumen voxel, where a last point then
    /// ends the path; a point in another region of those values, or farther, is refused,
    /// naming it. The image up (--up, or chosen for the first frame) turns with the view along
    /// the path, never rolling about it.
    #[arg(long)]
    pub follow_lumen: bool,
    /// Turntable: N frames (2..=100000) of the eye circling the point it looks at about the
    /// image up (--up), one full turn, the eye moving to the right; from --eye and
    /// --look-at, from the default view drawn back so that the volume fits the picture at
    /// every angle, or with --demo angioscopy from its inside view (whose eye soon leaves the
    /// vessel). The frames are written as --fly-through's are (OUT-000.png, ...), or as one
    /// animation (-o OUT.gif or OUT.apng). To show a bone or a vessel tree from all round.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(2..=100_000), conflicts_with_all = ["fly_through", "frames", "iso_sweep", "follow_lumen", "look_ahead"])]
    pub turntable: Option<u32>,
    /// Output PNG; with several frames (--fly-through, --turntable, --iso-sweep) OUT.gif or
    /// OUT.apng writes them as one animation, played in a loop, instead of numbered PNGs or a
    /// contact sheet. GIF plays everywhere, with 256 colours a frame (smooth shading bands a
    /// little); APNG, an animated PNG, is lossless and plays in web browsers.
    #[arg(short, long, value_name = "OUT.png|OUT.gif|OUT.apng")]
    pub output: PathBuf,
    /// Label the picture's edges with the patient directions they face, as a radiology
    /// viewer does: L or R, A or P, S or I, two or three letters (the largest component
    /// first) where the view is oblique, each for a component of at least a quarter of the
    /// direction. The coordinates are taken as patient LPS (as the file gives them, or as a
    /// loader's warning says it assumed). Drawn on every frame of a fly-through, turntable or
    /// sweep; a label too big for a small picture is left out.
    #[arg(long)]
    pub orientation: bool,
    /// Frames per second of an animation (-o OUT.gif or OUT.apng), 1..=50 [default: 10]. A
    /// GIF holds a frame's time in hundredths of a second: 30 is played as 0.03 s a frame.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..=50))]
    pub fps: Option<u32>,
    /// Also write the distance from the eye in mm per pixel as an f32 H x W NumPy array
    /// (+inf where nothing is hit).
    #[arg(long, value_name = "OUT.npy")]
    pub depth: Option<PathBuf>,
    /// Also write render statistics as JSON (frame_seconds, pixels_hit, rays, ray_steps, ...).
    #[arg(long, value_name = "OUT.json")]
    pub stats: Option<PathBuf>,
    /// Renderer: cell (the cell-based ray caster: the octree's active macro-cells projected
    /// front to back, a short local ray per covered pixel) or reference (the conventional ray
    /// caster, one ray per pixel through the whole volume). Both give the same image.
    #[arg(long, default_value = "cell", value_parser = parse_renderer)]
    pub renderer: RendererKind,
    /// Cell-based renderer: macro-cell edge in cells (4..=16) along the finest-spaced axis;
    /// an axis with 2, 4, 8 times coarser voxels gets a half, a quarter, an eighth of it (at
    /// least 1), e.g. 8x8x1 for 0.57 mm pixels and 5 mm slices [default: 8].
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(4..=16))]
    pub macro_cell: Option<u32>,
    /// Cell-based renderer: project whole macro-cells, not their trimmed boundary-cell boxes.
    #[arg(long)]
    pub no_trim: bool,
    /// Cell-based renderer: early scan-line termination. sound (the default: a local ray that
    /// misses clear of the surface, outside the box's critical region, drops the pixels after
    /// it up to the next critical one; the image is unchanged), paper (the paper's
    /// heuristic: representative normals and dangerous faces; can leave wrong pixels) or
    /// off [default: sound].
    #[arg(long, value_name = "MODE", value_parser = parse_est)]
    pub est: Option<Est>,
    /// Cell-based renderer: no early scan-line termination (same as --est off).
    #[arg(long, conflicts_with = "est")]
    pub no_est: bool,
    /// Cell-based renderer: no hole recovery after the frame (blank runs left by early
    /// termination, bounded by hit pixels, re-cast through the whole volume).
    #[arg(long)]
    pub no_holes: bool,
    /// Cell-based renderer: no screen regions (8x8-pixel squares skipped once full).
    #[arg(long)]
    pub no_screen_regions: bool,
    /// Cell-based renderer: no early end (keep traversing the octree after every pixel is
    /// hit).
    #[arg(long)]
    pub no_early_end: bool,
    /// Also write a heat map of the local rays cast per pixel (cell-based renderer; the
    /// paper's figure 8): black none, through blue, green and yellow to white at 8 or more.
    #[arg(long, value_name = "OUT.png")]
    pub heatmap: Option<PathBuf>,
    /// Ray/iso-surface intersection (paper, section 2.4): fast or fast:K (K linear
    /// interpolations between the cell's entry and exit values, 1..=64, default 2), exact (the
    /// first root of the cubic along the ray: finds surfaces that enter and leave one cell;
    /// about three times the cost), or trivial (the centre of each boundary cell: visibly
    /// wrong, for comparison).
    #[arg(long, default_value = "fast:2", value_parser = parse_intersection)]
    pub intersection: IntersectionKind,
    /// Surface colour per threshold (ascending order), or per --label group (in the order
    /// given), as hex RRGGBB; repeat for several (at most one per threshold or group; fewer
    /// for thresholds are cycled, and a group without one takes its table's colour or a
    /// default one no group has).
    #[arg(long = "color", value_name = "RRGGBB", value_parser = parse_color)]
    pub colors: Vec<[f32; 3]>,
}

/// An error in what the user typed (as opposed to a failure while working): exit code 2.
#[derive(Debug)]
pub struct Usage(pub String);

impl std::fmt::Display for Usage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for Usage {}

/// Wraps a message as a [`Usage`] error.
pub fn usage(message: impl ToString) -> anyhow::Error {
    Usage(message.to_string()).into()
}

/// A camera the user placed with flags, refused: the error names the flag (`--eye 1e300,0,0
/// is farther than ...`), not the camera's field; one `given` says was not given is named as
/// its default (`the default --up 0,0,1 ...`).
pub fn camera_usage(e: firsthit_core::Error, given: &dyn Fn(&str) -> bool) -> anyhow::Error {
    match e {
        firsthit_core::Error::Camera { field, value } if given(field) => {
            usage(format!("--{field} {value}"))
        }
        firsthit_core::Error::Camera { field, value } => {
            usage(format!("the default --{field} {value}"))
        }
        other => usage(other),
    }
}

/// A crop, `I0:I1,J0:J1,K0:K1`: three ranges of voxel indices, each end may be left out.
pub fn parse_crop(s: &str) -> Result<firsthit_io::Crop, String> {
    let parts: Vec<&str> = s.split(',').collect();
    let [i, j, k] = parts[..] else {
        return Err(format!(
            "{s:?} is not I0:I1,J0:J1,K0:K1 (e.g. 0:512,256:,: keeps j from 256 on)"
        ));
    };
    let range = |r: &str| -> Result<(usize, Option<usize>), String> {
        let (lo, hi) = r
            .split_once(':')
            .ok_or_else(|| format!("{s:?}: {r:?} is not FROM:TO (either may be left out)"))?;
        let index = |v: &str| -> Result<Option<usize>, String> {
            let v = v.trim();
            if v.is_empty() {
                return Ok(None);
            }
            v.parse()
                .map(Some)
                .map_err(|_| format!("{s:?}: {v:?} is not a voxel index (0, 1, 2, ...)"))
        };
        let (lo, hi) = (index(lo)?.unwrap_or(0), index(hi)?);
        if hi.is_some_and(|hi| hi < lo.saturating_add(2)) {
            return Err(format!(
                "{s:?}: {r:?} keeps fewer than two voxels (the second index is excluded)"
            ));
        }
        Ok((lo, hi))
    };
    Ok(firsthit_io::Crop([range(i)?, range(j)?, range(k)?]))
}

pub fn parse_iso(s: &str) -> Result<f32, String> {
    let v: f32 = s
        .trim()
        .parse()
        .map_err(|_| format!("{s:?} is not a number"))?;
    let written = s.trim();
    if let Some(problem) = written
        .parse::<f64>()
        .ok()
        .and_then(|w| threshold_problem(w, v))
    {
        return Err(format!("threshold {written} {problem}"));
    }
    if v.is_finite() {
        Ok(v)
    } else {
        Err(format!("threshold {written} is not a finite number"))
    }
}

/// What is wrong with a finite threshold `written` (as given, in f64) that is `single` in the
/// thresholds' f32: 0 where it was not (found by a review: 1e-300 became 0, and the notes
/// then spoke of a threshold of 0), or infinite (only too large for f32: 1e40).
fn threshold_problem(written: f64, single: f32) -> Option<&'static str> {
    if !written.is_finite() {
        None
    } else if written != 0.0 && single == 0.0 {
        Some(
            "is 0 in the thresholds' single precision (f32): give 0, or a value of at least \
             about 1.4e-45 in size",
        )
    } else if !single.is_finite() {
        Some("is beyond the thresholds' range (finite f32, about 3.4e38)")
    } else {
        None
    }
}

pub fn parse_vec3(s: &str) -> Result<DVec3, String> {
    let parts: Vec<&str> = s.split(',').collect();
    if parts.len() != 3 {
        return Err(format!("{s:?} is not X,Y,Z"));
    }
    let mut v = [0.0; 3];
    for (slot, p) in v.iter_mut().zip(&parts) {
        let x: f64 = p
            .trim()
            .parse()
            .map_err(|_| format!("{p:?} in {s:?} is not a number"))?;
        if !x.is_finite() {
            return Err(format!("{p:?} in {s:?} is not finite"));
        }
        *slot = x;
    }
    Ok(DVec3::from(v))
}

pub fn parse_fov(s: &str) -> Result<f64, String> {
    let v: f64 = s
        .trim()
        .parse()
        .map_err(|_| format!("{s:?} is not a number"))?;
    if v > 0.0 && v <= MAX_FOV_DEGREES {
        Ok(v)
    } else {
        Err(format!("{v} is not in (0, {MAX_FOV_DEGREES}] degrees"))
    }
}

fn parse_look_ahead(s: &str) -> Result<f64, String> {
    let v: f64 = s
        .trim()
        .parse()
        .map_err(|_| format!("{s:?} is not a number"))?;
    if v > 0.0 && v.is_finite() {
        Ok(v)
    } else {
        Err(format!("{v} is not a positive distance in mm"))
    }
}

pub fn parse_size(s: &str) -> Result<(u32, u32), String> {
    let (w, h) = s
        .split_once(['x', 'X'])
        .ok_or_else(|| format!("{s:?} is not WxH"))?;
    let side = |v: &str| match v.trim().parse::<u32>() {
        Ok(n @ 1..=MAX_IMAGE_SIDE) => Ok(n),
        _ => Err(format!(
            "{s:?}: each side must be 1..={MAX_IMAGE_SIDE} pixels"
        )),
    };
    let (w, h) = (side(w)?, side(h)?);
    if u64::from(w) * u64::from(h) > MAX_PIXELS {
        return Err(format!("{s:?}: at most {MAX_PIXELS} pixels in all"));
    }
    Ok((w, h))
}

fn parse_offset(s: &str) -> Result<u64, String> {
    s.trim()
        .parse()
        .map_err(|_| format!("{s:?} is not a whole number of bytes"))
}

fn parse_scale(s: &str) -> Result<f32, String> {
    s.trim()
        .parse()
        .map_err(|_| format!("{s:?} is not a number"))
}

pub fn parse_dims(s: &str) -> Result<[usize; 3], String> {
    let parts: Vec<&str> = s.split(',').collect();
    let dims: Option<Vec<usize>> = parts
        .iter()
        .map(|p| p.trim().parse().ok().filter(|&n| n > 0))
        .collect();
    match dims {
        Some(d) if d.len() == 3 => Ok([d[0], d[1], d[2]]),
        _ => Err(format!("{s:?} is not three positive integers X,Y,Z")),
    }
}

fn parse_scalar(s: &str) -> Result<ScalarType, String> {
    ScalarType::from_name(s)
        .ok_or_else(|| format!("{s:?} is not one of u8, i8, u16, i16, u32, i32, f32, f64"))
}

fn parse_endian(s: &str) -> Result<Endian, String> {
    match s {
        "little" | "le" => Ok(Endian::Little),
        "big" | "be" => Ok(Endian::Big),
        _ => Err(format!("{s:?} is not little or big")),
    }
}

/// A colour as [`parse_color`] takes it, kept as the six hex digits (upper case) it was
/// given in.
pub fn parse_hex_color(s: &str) -> Result<String, String> {
    parse_color(s)?;
    Ok(s.trim().trim_start_matches('#').to_ascii_uppercase())
}

pub fn parse_color(s: &str) -> Result<[f32; 3], String> {
    let hex = s.trim().trim_start_matches('#');
    let digits = hex.len() == 6 && hex.bytes().all(|b| b.is_ascii_hexdigit());
    let n = u32::from_str_radix(hex, 16).ok().filter(|_| digits);
    let n = n.ok_or_else(|| format!("{s:?} is not RRGGBB"))?;
    // Given as sRGB; shading works in linear light.
    Ok([16, 8, 0].map(|shift| linear(((n >> shift) & 0xFF) as u8)))
}

/// An sRGB byte in linear light, as shading takes colours.
pub fn linear(b: u8) -> f32 {
    (f32::from(b) / 255.0).powf(2.2)
}

/// A linear-light colour component as an sRGB byte ([`linear`] undone).
pub fn srgb(c: f32) -> u8 {
    (c.clamp(0.0, 1.0).powf(1.0 / 2.2) * 255.0).round() as u8
}

/// A linear-light colour as `--color` takes it: RRGGBB, in sRGB.
pub fn hex(c: [f32; 3]) -> String {
    let [r, g, b] = c.map(srgb);
    format!("{r:02X}{g:02X}{b:02X}")
}

impl RenderArgs {
    /// The cell-based renderer's options given: refused with the reference renderer, which
    /// would ignore them.
    pub fn cell_only_given(&self) -> Option<&'static str> {
        [
            ("--macro-cell", self.macro_cell.is_some()),
            ("--no-trim", self.no_trim),
            ("--est", self.est.is_some()),
            ("--no-est", self.no_est),
            ("--no-holes", self.no_holes),
            ("--no-screen-regions", self.no_screen_regions),
            ("--no-early-end", self.no_early_end),
            ("--heatmap", self.heatmap.is_some()),
        ]
        .into_iter()
        .find_map(|(flag, given)| given.then_some(flag))
    }

    /// The cell-based renderer's optimisations these flags ask for.
    pub fn optimisations(&self) -> Optimisations {
        Optimisations {
            est: if self.no_est {
                Est::Off
            } else {
                self.est.unwrap_or(Est::Sound)
            },
            holes: !self.no_holes,
            screen_regions: !self.no_screen_regions,
            early_end: !self.no_early_end,
            bands: 0,
            est_every_box: false,
        }
    }
}

fn parse_est(s: &str) -> Result<Est, String> {
    s.parse()
}

pub fn parse_renderer(s: &str) -> Result<RendererKind, String> {
    s.parse()
}

pub fn parse_intersection(s: &str) -> Result<IntersectionKind, String> {
    s.parse()
}

/// The options that take negative numbers (`--eye -10,5,3`) let clap hand them anything that
/// starts with `-`, so `--fov -o x.png` would take `-o` as the field of view and report a
/// baffling number error, or `x.png` as an unexpected argument. Finds, before clap parses,
/// the first such option whose value is really the next flag, and says so. (Every such
/// option is long, without aliases, and takes one value per occurrence.)
pub fn missing_value(argv: &[std::ffi::OsString]) -> Option<String> {
    use clap::CommandFactory;
    let mut cmd = Cli::command();
    cmd.build();
    let mut current = &cmd;
    let mut tokens = argv.iter().skip(1).map(|t| t.to_string_lossy());
    while let Some(t) = tokens.next() {
        if t == "--" {
            return None;
        }
        if let Some(sub) = current.find_subcommand(t.as_ref()) {
            current = sub;
            continue;
        }
        let Some(long) = t.strip_prefix("--").filter(|l| !l.contains('=')) else {
            continue;
        };
        let Some(arg) = current.get_arguments().find(|a| a.get_long() == Some(long)) else {
            continue;
        };
        if !(arg.get_action().takes_values() && arg.is_allow_hyphen_values_set()) {
            continue;
        }
        let value = tokens.next()?;
        if value == "--" {
            return Some(format!(
                "--{long} is missing its value: \"--\" ends the options"
            ));
        }
        // A number, or a list of them (X,Y,Z or FROM:TO:STEP), may start with `-inf`.
        let first = value.split([',', ':']).next().unwrap_or_default();
        let flag = value.starts_with("--")
            || (value.starts_with('-')
                && value[1..].starts_with(|c: char| c.is_ascii_alphabetic()));
        if flag && first.trim().parse::<f64>().is_err() {
            return Some(format!(
                "--{long} is missing its value: {value:?} is a flag, not a value"
            ));
        }
    }
    None
}

/// Prints help and version as clap does; any other parse error as one line, exit code 2.
pub fn report_clap_error(e: clap::Error) -> ExitCode {
    use clap::error::ErrorKind;
    if matches!(e.kind(), ErrorKind::DisplayHelp | ErrorKind::DisplayVersion)
        || e.kind() == ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand
    {
        let _ = e.print();
        return if e.kind() == ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand {
            ExitCode::from(2)
        } else {
            ExitCode::SUCCESS
        };
    }
    let text = e.render().to_string();
    let line: Vec<&str> = text
        .lines()
        .map(str::trim)
        .filter(|l| {
            !l.is_empty() && !l.starts_with("For more information") && !l.starts_with("Usage:")
        })
        .collect();
    let line = line.join(" ");
    let line = line.strip_prefix("error: ").unwrap_or(&line);
    note!("error: {line}");
    ExitCode::from(2)
}

#[cfg(test)]
mod tests {
    use super::{parse_iso, parse_sweep};

    #[test]
    fn a_sweep_reaches_its_end_with_decimal_steps_and_stays_in_f32() {
        let v = |s: &str| parse_sweep(s).unwrap_or_else(|e| panic!("{e}")).0;
        assert_eq!(v("0.1:0.5:0.1"), vec![0.1, 0.2, 0.3, 0.4, 0.5]);
        assert_eq!(v("0.1:1.0:0.1").len(), 10);
        assert_eq!(v("0.1:1.0:0.1")[6], 0.7);
        assert_eq!(v("0:1100:100").len(), 12);
        assert_eq!(v("-1000:-100:100")[9], -100.0);
        assert_eq!(v("500:500:1"), vec![500.0]);
        // From one end of f32 to the other: no overflow on the way.
        let wide = v("-3e38:3e38:1e37");
        assert_eq!((wide.len(), wide[60]), (61, 3e38));
    }

    #[test]
    fn a_missing_value_is_told_from_a_negative_one() {
        let scan = |args: &[&str]| {
            let argv: Vec<std::ffi::OsString> = std::iter::once("firsthit")
                .chain(args.iter().copied())
                .map(Into::into)
                .collect();
            super::missing_value(&argv)
        };
        for fine in [
            &["render", "--demo", "chest", "--iso", "-500", "-o", "x.png"][..],
            &["render", "--demo", "chest", "--iso", "-inf", "-o", "x.png"],
            &["render", "--demo", "chest", "--iso", "-1e3", "-o", "x.png"],
            &[
                "render", "--demo", "chest", "--eye", "-inf,0,0", "-o", "x.png",
            ],
            &[
                "render",
                "--demo",
                "chest",
                "--eye",
                "-10,5,3",
                "--look-at",
                "-.5,0,0",
            ],
            &[
                "render",
                "--demo",
                "chest",
                "--iso-sweep",
                "-inf:0:1",
                "-o",
                "x.png",
            ],
            &["render", "--demo", "chest", "--fov=-o", "-o", "x.png"],
            &["--threads", "1", "render", "--demo", "chest", "-o", "x.png"],
            &[
                "render", "--demo", "chest", "-o", "x.png", "--", "--fov", "-o",
            ],
            &["render", "--demo", "chest", "--fov"],
        ] {
            assert_eq!(scan(fine), None, "{fine:?}");
        }
        for (bad, want) in [
            (
                &["render", "--demo", "chest", "--fov", "-o", "x.png"][..],
                "--fov is missing its value: \"-o\" is a flag",
            ),
            (
                &["render", "--demo", "chest", "--eye", "--look-at", "0,0,0"],
                "--eye is missing its value: \"--look-at\"",
            ),
            (
                &["render", "--demo", "chest", "--fov", "--", "x.png"],
                "--fov is missing its value: \"--\" ends the options",
            ),
            (
                &["bench", "--eye", "-o", "out"],
                "--eye is missing its value",
            ),
            (
                &["diff", "a.npy", "b.npy", "--scale", "-o", "m.png"],
                "--scale is missing its value",
            ),
        ] {
            let got = scan(bad).unwrap_or_else(|| panic!("{bad:?} passed"));
            assert!(got.contains(want), "{bad:?}: {got}");
        }
    }

    #[test]
    fn a_threshold_beyond_f32_is_called_that() {
        let e = parse_iso("1e40").expect_err("beyond f32");
        assert_eq!(
            e,
            "threshold 1e40 is beyond the thresholds' range (finite f32, about 3.4e38)"
        );
        let e = parse_iso(" -inf").expect_err("infinite");
        assert_eq!(e, "threshold -inf is not a finite number");
        assert!(
            parse_iso("nan")
                .expect_err("NaN")
                .contains("not a finite number")
        );
        assert_eq!(parse_iso("-3.4e38"), Ok(-3.4e38));
        // Too small for f32: it would be 0 (found by a review).
        let e = parse_iso("1e-300").expect_err("0 in f32");
        assert!(e.starts_with("threshold 1e-300 is 0 in"), "{e}");
        assert_eq!(parse_iso("-0"), Ok(0.0));
        assert_eq!(parse_iso("0.0"), Ok(0.0));
        assert_eq!(parse_iso("1e-38"), Ok(1e-38));
        assert!(parse_iso("1e-45").is_ok_and(|v| v > 0.0));
        assert!(parse_iso("1e-46").is_err());
        let e = parse_sweep("1e-300:1:1").expect_err("a sweep from 0 in f32");
        assert!(
            e.contains("1e-300 is 0 in the thresholds' single precision"),
            "{e}"
        );
    }

    #[test]
    fn a_sweep_refuses_repeats_and_too_many_thresholds() {
        let e = parse_sweep("16777216:16777226:1").expect_err("repeats");
        assert!(e.contains("comes twice"), "{e}");
        assert!(parse_sweep("0:1e-7:1e-8").is_ok());
        let e = parse_sweep("0:1e-30:1e-40").expect_err("1e10 + 1");
        assert!(e.contains("10000000001 thresholds"), "{e}");
        let e = parse_sweep("::").expect_err("empty");
        assert!(e.contains("\"\" is not a number"), "{e}");
        let e = parse_sweep("0:1e300:1e299").expect_err("beyond f32");
        assert!(e.contains("1e300 is beyond"), "{e}");
        let e = parse_sweep("0:nan:1").expect_err("nan");
        assert!(e.contains("nan is not a finite number"), "{e}");
        let e = parse_sweep("0:1000:1").expect_err("1001");
        assert!(e.contains("1001 thresholds"), "{e}");
        assert!(parse_sweep("0:999:1").is_ok());
        for bad in ["1:0:1", "0:1:0", "0:1:-1", "0:nan:1", "0:1e39:1", "0:1"] {
            assert!(parse_sweep(bad).is_err(), "{bad}");
        }
    }
}
