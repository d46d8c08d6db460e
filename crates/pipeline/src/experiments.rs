//! The paper's three experiments (section 3), run in one process so that every ratio compares
//! frames rendered under the same machine load: table 2 (one frame inside a vessel: local rays
//! and ray steps per pixel), figure 9 (frame times over a threshold sweep, view from outside)
//! and table 1 (frame times over a fly-through). `firsthit bench` and the `paper` cargo bench
//! both run these.

use crate::{
    Choice, Est, Frame, FrameStats, NoProgress, Optimisations, RenderError, Renderer, RendererKind,
    render_prepared,
};
use firsthit_core::{AnyVolume, Camera, IsoSet, Sample, Volume, glam::DVec3};
use firsthit_octree::MinMaxOctree;
use std::fmt::{self, Write as _};

/// One configuration's frame: the median time over the runs and the last run's counts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measured {
    /// Median frame time in seconds.
    pub seconds: f64,
    /// Local rays (reference: rays) per pixel of the image.
    pub rays_per_pixel: f64,
    /// Ray steps (iterations of the voxel walk) per pixel of the image.
    pub steps_per_pixel: f64,
    /// Of those, steps into boundary cells ([`FrameStats::boundary_steps`]) per pixel.
    pub boundary_per_pixel: f64,
    /// Steps per pixel from each ray's first boundary cell on ([`FrameStats::steps_before_boundary`]):
    /// what a walk that started each of these rays at its first boundary cell would take.
    pub from_first_boundary_per_pixel: f64,
    /// Boundary cells and runs of in-class cells between them, per pixel
    /// ([`FrameStats::boundary_gaps`]): what a walk that also crossed each run in one step
    /// would take.
    pub boundary_and_gaps_per_pixel: f64,
    /// The statistics of the last run.
    pub stats: FrameStats,
}

/// What the experiments share: the volume, its octree, the stages, and how many times each
/// frame is rendered (the median is kept).
#[derive(Debug, Clone, Copy)]
pub struct Bench<'a> {
    /// The volume.
    pub volume: &'a AnyVolume,
    /// Its octree, for `choice.macro_cell`.
    pub octree: &'a MinMaxOctree,
    /// The cell-based configuration with everything on (its renderer field is ignored).
    pub choice: Choice,
    /// Renders per frame and configuration (at least 1).
    pub runs: usize,
}

impl Bench<'_> {
    /// Renders `camera`'s frame with `choice` `runs` times.
    pub fn measure(
        &self,
        choice: Choice,
        iso: &IsoSet,
        camera: &Camera,
    ) -> Result<Measured, RenderError> {
        let mut out = self.measure_all(&[choice], iso, camera)?;
        out.pop().ok_or(RenderError::NoCells {
            dims: self.volume.dims(),
        })
    }

    /// Renders `camera`'s frame with each of `choices`, `runs` rounds, the configurations
    /// interleaved within each round (so that a slow spell of the machine hits all alike).
    pub fn measure_all(
        &self,
        choices: &[Choice],
        iso: &IsoSet,
        camera: &Camera,
    ) -> Result<Vec<Measured>, RenderError> {
        interleaved(self.runs, choices.len(), false, self.volume.dims(), |i| {
            let choice = choices[i];
            let octree = (choice.renderer == RendererKind::Cell).then_some(self.octree);
            render_prepared(choice, self.volume, octree, iso, camera, &NoProgress)
        })
    }

    /// Named configurations measured together.
    fn rows(
        &self,
        configs: &[(&str, Choice)],
        iso: &IsoSet,
        camera: &Camera,
    ) -> Result<Vec<Row>, RenderError> {
        let choices: Vec<Choice> = configs.iter().map(|c| c.1).collect();
        let measured = self.measure_all(&choices, iso, camera)?;
        Ok(configs
            .iter()
            .zip(measured)
            .map(|(c, measured)| Row {
                name: c.0.to_string(),
                measured,
            })
            .collect())
    }

    fn reference(&self) -> Choice {
        Choice {
            renderer: RendererKind::Reference,
            ..self.choice
        }
    }

    fn cell(&self) -> Choice {
        Choice {
            renderer: RendererKind::Cell,
            ..self.choice
        }
    }

    /// Table 2: one frame by the reference, the plain cell-based renderer (no trimming, none
    /// of the later optimisations), with trimming, and with trimming and early termination
    /// (and everything else `choice` has on).
    pub fn table2(&self, iso: &IsoSet, camera: &Camera) -> Result<Vec<Row>, RenderError> {
        let plain = Choice {
            trim: false,
            opt: Optimisations {
                est: Est::Off,
                holes: false,
                ..self.choice.opt
            },
            ..self.cell()
        };
        let trimmed = Choice {
            trim: true,
            ..plain
        };
        let all = Choice {
            trim: true,
            ..self.cell()
        };
        let configs = [
            ("reference", self.reference()),
            ("cell-based", plain),
            ("cell-based + mt", trimmed),
            ("cell-based + mt + est", all),
        ];
        self.rows(&configs, iso, camera)
    }

    /// What each optimisation buys on one frame: the cell-based renderer with everything
    /// `choice` has on, then with each switched off in turn.
    pub fn ablation(&self, iso: &IsoSet, camera: &Camera) -> Result<Vec<Row>, RenderError> {
        let all = self.cell();
        let o = all.opt;
        let configs = [
            ("all on", all),
            ("no trimming", Choice { trim: false, ..all }),
            (
                "no est",
                Choice {
                    opt: Optimisations { est: Est::Off, ..o },
                    ..all
                },
            ),
            (
                "no hole recovery",
                Choice {
                    opt: Optimisations { holes: false, ..o },
                    ..all
                },
            ),
            (
                "no screen regions",
                Choice {
                    opt: Optimisations {
                        screen_regions: false,
                        ..o
                    },
                    ..all
                },
            ),
            (
                "no early end",
                Choice {
                    opt: Optimisations {
                        early_end: false,
                        ..o
                    },
                    ..all
                },
            ),
        ];
        self.rows(&configs, iso, camera)
    }

    /// Figure 9: both renderers at each of `isos` (one threshold each), a frame each.
    pub fn sweep(&self, isos: &[IsoSet], camera: &Camera) -> Result<Vec<SweepRow>, RenderError> {
        isos.iter()
            .map(|iso| {
                let m = self.measure_all(&[self.reference(), self.cell()], iso, camera)?;
                Ok(SweepRow {
                    iso: iso.values()[0],
                    reference: m[0],
                    cell: m[1],
                })
            })
            .collect()
    }

    /// Table 1: both renderers on every frame of a fly-through.
    pub fn fly_through(
        &self,
        iso: &IsoSet,
        cameras: &[Camera],
    ) -> Result<Vec<[Measured; 2]>, RenderError> {
        cameras
            .iter()
            .map(|c| {
                let m = self.measure_all(&[self.reference(), self.cell()], iso, c)?;
                Ok([m[0], m[1]])
            })
            .collect()
    }
}

/// Renders `n` configurations' frames (`frame(i)` renders the `i`-th) `runs` rounds (at
/// least one), the configurations interleaved within each round (in reverse order in odd
/// rounds if `alternate`); each one's median time and last counts. `dims` names the volume
/// in the error if nothing was rendered.
fn interleaved(
    runs: usize,
    n: usize,
    alternate: bool,
    dims: [usize; 3],
    mut frame: impl FnMut(usize) -> Result<Frame, RenderError>,
) -> Result<Vec<Measured>, RenderError> {
    let mut times = vec![Vec::with_capacity(runs.max(1)); n];
    let mut last = vec![None; n];
    for round in 0..runs.max(1) {
        for k in 0..n {
            let i = if alternate && round % 2 == 1 {
                n - 1 - k
            } else {
                k
            };
            let frame = frame(i)?;
            times[i].push(frame.stats.seconds);
            let pixels = frame.pixels() as f64;
            last[i] = Some((frame.stats, pixels));
        }
    }
    times
        .into_iter()
        .zip(last)
        .map(|(mut t, last)| {
            t.sort_by(f64::total_cmp);
            let (stats, pixels) = last.ok_or(RenderError::NoCells { dims })?;
            Ok(Measured {
                seconds: t[t.len() / 2],
                rays_per_pixel: stats.rays as f64 / pixels,
                steps_per_pixel: stats.ray_steps as f64 / pixels,
                boundary_per_pixel: stats.boundary_steps as f64 / pixels,
                from_first_boundary_per_pixel: (stats.ray_steps - stats.steps_before_boundary)
                    as f64
                    / pixels,
                boundary_and_gaps_per_pixel: (stats.boundary_steps + stats.boundary_gaps) as f64
                    / pixels,
                stats,
            })
        })
        .collect()
}

/// Two renderers of any stages (one of your own against firsthit's, say) on every frame of
/// `cameras`: per camera, `[a, b]`, each frame rendered `runs` times (at least once) with
/// the two interleaved within each round, `a` first in even rounds and `b` in odd ones (so
/// that neither always runs on what the other left in the caches), the median time kept.
/// What `firsthit bench` cannot do for a stage it does not know; print the result with
/// [`versus_text`]. Frame times are measured here, around each `render` call (a renderer of
/// one's own need not fill [`FrameStats::seconds`]), and replace the frames' own.
pub fn versus<T: Sample, A: Renderer, B: Renderer>(
    a: &A,
    b: &B,
    volume: &Volume<T>,
    iso: &IsoSet,
    cameras: &[Camera],
    runs: usize,
) -> Result<Vec<[Measured; 2]>, RenderError> {
    cameras
        .iter()
        .map(|camera| {
            let m = interleaved(runs, 2, true, volume.dims(), |i| {
                let start = std::time::Instant::now();
                let mut frame = if i == 0 {
                    a.render(volume, iso, camera, &NoProgress)
                } else {
                    b.render(volume, iso, camera, &NoProgress)
                }?;
                frame.stats.seconds = start.elapsed().as_secs_f64();
                Ok(frame)
            })?;
            Ok([m[0], m[1]])
        })
        .collect()
}

/// A named configuration's frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    /// The configuration.
    pub name: String,
    /// Its frame.
    pub measured: Measured,
}

/// One threshold of the sweep.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SweepRow {
    /// The threshold.
    pub iso: f32,
    /// The reference renderer's frame.
    pub reference: Measured,
    /// The cell-based renderer's frame.
    pub cell: Measured,
}

/// Minimum, maximum and mean of some frame times.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Spread {
    /// Shortest.
    pub min: f64,
    /// Longest.
    pub max: f64,
    /// Mean.
    pub mean: f64,
}

impl Spread {
    /// The spread of `values` (all zero if empty).
    pub fn of(values: impl IntoIterator<Item = f64>) -> Spread {
        let (mut min, mut max, mut sum, mut n) = (f64::INFINITY, f64::NEG_INFINITY, 0.0, 0usize);
        for v in values {
            min = min.min(v);
            max = max.max(v);
            sum += v;
            n += 1;
        }
        if n == 0 {
            return Spread {
                min: 0.0,
                max: 0.0,
                mean: 0.0,
            };
        }
        Spread {
            min,
            max,
            mean: sum / n as f64,
        }
    }
}

/// Table 2 as text.
pub fn table2_text(rows: &[Row]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:<24} {:>10} {:>11} {:>13} {:>13} {:>13} {:>12} {:>9}",
        "algorithm",
        "rays/px",
        "steps/px",
        "boundary/px",
        "from 1st b/px",
        "b + gaps/px",
        "seconds",
        "hit px"
    );
    for r in rows {
        let m = &r.measured;
        let _ = writeln!(
            s,
            "{:<24} {:>10.3} {:>11.3} {:>13.3} {:>13.3} {:>13.3} {:>12.4} {:>9}",
            r.name,
            m.rays_per_pixel,
            m.steps_per_pixel,
            m.boundary_per_pixel,
            m.from_first_boundary_per_pixel,
            m.boundary_and_gaps_per_pixel,
            m.seconds,
            m.stats.pixels_hit
        );
    }
    s
}

/// An ablation (first row all on) as text: the table, then each row's frame time against the
/// first.
pub fn ablation_text(rows: &[Row]) -> String {
    let mut s = table2_text(rows);
    if let Some(first) = rows.first() {
        for row in &rows[1..] {
            let _ = writeln!(
                s,
                "  {}: frame time {:+.1} % of all on",
                row.name,
                (row.measured.seconds / first.measured.seconds - 1.0) * 100.0
            );
        }
    }
    s
}

/// Figure 9 as text, with the ratio per threshold.
pub fn sweep_text(rows: &[SweepRow]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:>7} {:>12} {:>12} {:>10} {:>9} {:>9}",
        "iso", "reference s", "cell s", "ref/cell", "rays/px", "steps/px"
    );
    for r in rows {
        let _ = writeln!(
            s,
            "{:>7.0} {:>12.4} {:>12.4} {:>9.2}x {:>9.3} {:>9.3}",
            r.iso,
            r.reference.seconds,
            r.cell.seconds,
            r.reference.seconds / r.cell.seconds,
            r.cell.rays_per_pixel,
            r.cell.steps_per_pixel
        );
    }
    s
}

/// Table 1 as text: the reference's and the cell-based renderer's frames.
pub fn fly_through_text(frames: &[[Measured; 2]]) -> String {
    versus_text(["reference", "cell-based"], frames)
}

/// Two renderers' frames (as [`versus`] measures them; `names` label them) as text: each
/// one's shortest, longest and mean frame time, mean local rays and steps per pixel, and
/// the ratios of the first's frame times to the second's.
pub fn versus_text(names: [&str; 2], frames: &[[Measured; 2]]) -> String {
    let mut s = String::new();
    let width = names.iter().map(|n| n.len()).max().unwrap_or(0).max(12);
    let _ = writeln!(
        s,
        "{:<width$} {:>10} {:>10} {:>10} {:>14} {:>14}",
        "algorithm", "min s", "max s", "mean s", "rays/px (mean)", "steps/px (mean)"
    );
    for (i, name) in names.into_iter().enumerate() {
        let t = Spread::of(frames.iter().map(|f| f[i].seconds));
        let r = Spread::of(frames.iter().map(|f| f[i].rays_per_pixel));
        let st = Spread::of(frames.iter().map(|f| f[i].steps_per_pixel));
        let _ = writeln!(
            s,
            "{:<width$} {:>10.4} {:>10.4} {:>10.4} {:>14.3} {:>14.3}",
            name, t.min, t.max, t.mean, r.mean, st.mean
        );
    }
    let ratio = Spread::of(frames.iter().map(|f| f[0].seconds / f[1].seconds));
    let _ = writeln!(
        s,
        "ratio {}/{} per frame: min {:.2}x, max {:.2}x, mean {:.2}x; of the mean frame times {:.2}x",
        short(names[0]),
        short(names[1]),
        ratio.min,
        ratio.max,
        ratio.mean,
        Spread::of(frames.iter().map(|f| f[0].seconds)).mean
            / Spread::of(frames.iter().map(|f| f[1].seconds)).mean
    );
    s
}

/// A renderer's name in a ratio: "cell-based" as "cell" (as the reports have always said).
fn short(name: &str) -> &str {
    if name == "cell-based" { "cell" } else { name }
}

impl fmt::Display for Measured {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{:.4} s, {:.3} rays/px, {:.3} steps/px",
            self.seconds, self.rays_per_pixel, self.steps_per_pixel
        )
    }
}

/// The view from the front (anterior, -y in LPS) that frames the whole volume with vertical
/// field of view `fov` degrees, image `w` x `h`, `up` the image's up (superior, +z, usually).
pub fn front_view(
    volume: &AnyVolume,
    fov: f64,
    up: DVec3,
    w: u32,
    h: u32,
) -> Result<Camera, firsthit_core::Error> {
    let (eye, centre) = front_eye(volume, fov, w, h);
    Camera::new(eye, centre, up, fov, w, h)
}

/// The eye of [`front_view`] and the point it looks at: the centre of the volume's world
/// bounding box.
pub fn front_eye(volume: &AnyVolume, fov: f64, w: u32, h: u32) -> (DVec3, DVec3) {
    front_eye_of(&corners(volume), fov, w, h)
}

/// The world positions of the corner voxels' centres of `volume`.
pub fn corners(volume: &AnyVolume) -> [DVec3; 8] {
    let d = volume.dims().map(|n| (n.max(1) - 1) as f64);
    box_corners(volume, [0.0; 3], d)
}

/// The world positions of the corners of the box of voxel indices `lo..=hi` of `volume`.
pub fn box_corners(volume: &AnyVolume, lo: [f64; 3], hi: [f64; 3]) -> [DVec3; 8] {
    let m = volume.voxel_to_world();
    std::array::from_fn(|c| {
        m.transform_point3(DVec3::new(
            if c & 1 == 0 { lo[0] } else { hi[0] },
            if c & 2 == 0 { lo[1] } else { hi[1] },
            if c & 4 == 0 { lo[2] } else { hi[2] },
        ))
    })
}

/// [`front_eye`] for whatever `points` span (their world bounding box): the eye and the
/// point looked at, its centre.
pub fn front_eye_of(points: &[DVec3], fov: f64, w: u32, h: u32) -> (DVec3, DVec3) {
    let (mut lo, mut hi) = (DVec3::INFINITY, DVec3::NEG_INFINITY);
    for &q in points {
        lo = lo.min(q);
        hi = hi.max(q);
    }
    let centre = (lo + hi) * 0.5;
    let half = (hi - lo) * 0.5;
    let tan_y = (fov.to_radians() * 0.5).tan();
    let tan_x = tan_y * f64::from(w) / f64::from(h);
    let distance = (half.z / tan_y).max(half.x / tan_x) * 1.04 + half.y;
    (centre - DVec3::Y * distance, centre)
}
