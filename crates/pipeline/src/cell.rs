use crate::est::{self, Dir, Est, Marks};
use crate::mask::BoundaryMask;
use crate::reference::{Clearance, Traced, trace_cells, trace_volume};
use crate::{Frame, FrameStats, Progress, RenderError, Renderer, VoxelView, start_class};
use firsthit_core::{
    Camera, Class, Hit, Image, IsoSet, Sample, Volume,
    glam::{DVec3, Vec3},
};
use firsthit_intersect::Intersector;
use firsthit_octree::{CellRange, MacroCell, MacroCells, Range};
use firsthit_raster::{Projection, Raster};
use firsthit_traversal::{CellBox, Traversal};
use rayon::prelude::*;
use std::ops::ControlFlow;
use std::time::Instant;

/// The cell-based first-hit ray caster (paper, section 2): the octree hands out the active
/// macro-cells front to back; each is trimmed to its boundary cells (section 2.5.1, unless
/// `trim` is off), projected and rasterised; every covered pixel not yet hit gets a local ray
/// that walks that box only, from its entry to its exit or its first hit.
///
/// It finds the reference's hits exactly (the same pixel ray, the same spans through each
/// cell: the walk of a sub-box repeats the whole walk's spans, and the same per-cell code):
/// a macro-cell is inactive only if no cell in it could hold a crossing a ray meets first
/// (all its values in one class, and either the start class or, with the eye outside, not at
/// the volume's border where a cap may be), and front-to-back order with first-hit-wins
/// keeps the nearest hit. The octree must have been built from the volume rendered.
#[derive(Debug, Clone, Copy)]
pub struct CellBased<'o, O, R, W, I> {
    /// The macro-cells (a min-max octree of the volume).
    pub macro_cells: &'o O,
    /// Projection and rasterisation.
    pub raster: R,
    /// The voxel walk of the local rays.
    pub walk: W,
    /// The intersection method.
    pub intersector: I,
    /// Whether to shrink each macro-cell to its boundary cells before projecting it.
    pub trim: bool,
    /// Early scan-line termination, hole recovery, screen regions, early end.
    pub opt: Optimisations,
}

/// Which of the paper's optimisations after trimming the cell-based renderer uses (sections
/// 2.5.2 to 2.7). With [`Est::Sound`] (or off) the image is the same whatever is switched
/// on; only the work changes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Optimisations {
    /// Early scan-line termination.
    pub est: Est,
    /// Hole recovery after the frame (section 2.5.3): blank runs of pixels dropped by early
    /// termination, bounded by hit pixels that were not, and pixels whose local ray began
    /// beyond the surface (met in the wrong direction), get a ray through the whole volume.
    pub holes: bool,
    /// Screen regions of [`SCREEN_REGION`]^2 pixels (section 2.6): a full one is skipped.
    pub screen_regions: bool,
    /// Early end (section 2.7): a band stops once every pixel of it is hit.
    pub early_end: bool,
    /// Bands of rows the image is split into, rendered in parallel, each with its own octree
    /// traversal: 0 for two per thread of the rayon pool (one if it has one thread). The
    /// image is the same for every split; the work differs a little (a band's first column
    /// pixel cannot serve early termination as a clear miss, boxes covering several bands
    /// are trimmed and analysed once per band).
    pub bands: u32,
    /// Early termination on every box, also where it is not expected to pay (fewer open
    /// pixels than [`EST_PIXELS_PER_CELL`] per cell): for tests, which render small images.
    pub est_every_box: bool,
}

impl Default for Optimisations {
    fn default() -> Self {
        Optimisations {
            est: Est::Sound,
            holes: true,
            screen_regions: true,
            early_end: true,
            bands: 0,
            est_every_box: false,
        }
    }
}

impl Optimisations {
    /// Everything off: trimming (a separate switch) is all that is left of section 2.5.
    pub const NONE: Optimisations = Optimisations {
        est: Est::Off,
        holes: false,
        screen_regions: false,
        early_end: false,
        bands: 1,
        est_every_box: false,
    };
}

/// The open pixels among `spans` (rows `(y, x0, x1)`, within a band of `w`-pixel rows from
/// row `y0` whose hits and states are given): neither hit nor closed as erroneous. With screen
/// regions (the band's fill counts, capacities, regions per row), full ones are skipped.
fn open_pixels(
    spans: &[(u32, u32, u32)],
    hits: &[Option<Hit>],
    state: &[u8],
    w: u32,
    y0: u32,
    regions: Option<(&[u32], &[u32], u32)>,
) -> u64 {
    let mut open = 0u64;
    for &(y, x0, x1) in spans {
        let mut x = x0;
        while x <= x1 {
            if let Some((filled, capacity, per_row)) = regions {
                let r = ((y - y0) / SCREEN_REGION * per_row + x / SCREEN_REGION) as usize;
                if filled[r] == capacity[r] {
                    x = (x / SCREEN_REGION + 1) * SCREEN_REGION;
                    continue;
                }
            }
            let i = ((y - y0) * w + x) as usize;
            open += u64::from(hits[i].is_none() && state[i] & ERRONEOUS == 0);
            x += 1;
        }
    }
    open
}

/// The edge of a screen region, in pixels.
pub const SCREEN_REGION: u32 = 8;

/// Early termination is used on a box only where it has at least this many open pixels per
/// cell. With 1, the critical regions cost more than the rays they save on the demo
/// angioscopy frame (callgrind, one thread: 47 M instructions more than without termination)
/// and about break even on the lung1 trachea frame; 8 keeps most of the saving in local rays
/// (1.312 per pixel on the demo frame, against 1.290 with 1 and 1.481 without termination) at
/// about no cost ([docs/early-termination.md](../../../docs/early-termination.md)).
pub const EST_PIXELS_PER_CELL: u64 = 8;

/// Per-pixel sequence flags (section 2.5.3): dropped by row / by column termination, and
/// closed as erroneous (its local ray began beyond the surface).
const ROW_DROPPED: u8 = 1;
const COL_DROPPED: u8 = 2;
const ERRONEOUS: u8 = 4;
const QUEUED: u8 = 8;

/// What the bands of one frame share.
struct FrameSetup<'a, T> {
    volume: &'a Volume<T>,
    iso: &'a IsoSet,
    view: VoxelView,
    projection: Projection,
    /// The class the pixel rays start in.
    class: Class,
    /// Early termination as this frame can use it.
    est_mode: Est,
    width: u32,
    /// All the volume's cells (`hi` is the upper border of its cells).
    all: CellBox,
    eye_outside: bool,
    /// The image-plane offsets of the columns and of the rows ([`VoxelView::offset_tables`]).
    offsets: (Vec<f64>, Vec<f64>),
}

impl<O: MacroCells, R: Raster, W: Traversal, I: Intersector> CellBased<'_, O, R, W, I> {
    /// The part of macro-cell `m` that holds its boundary cells (those with a corner outside
    /// `class`): the box of its voxels outside the class, widened by a cell each way, within
    /// the macro-cell. `None` if it has none.
    fn trimmed<T: Sample>(
        &self,
        volume: &Volume<T>,
        iso: &IsoSet,
        class: Class,
        m: &MacroCell,
    ) -> Option<CellRange> {
        if !self.trim {
            return Some(m.cells);
        }
        let (lo, hi) = (m.cells.lo, m.cells.hi);
        let mut vmin = [u32::MAX; 3];
        let mut vmax = [0u32; 3];
        // In the class: `below <= v < above` (a NaN is in none).
        let t = iso.values();
        let below = if class > 0 {
            t[class as usize - 1]
        } else {
            f32::NEG_INFINITY
        };
        let above = t.get(class as usize).copied().unwrap_or(f32::INFINITY);
        let outside = |s: &T| {
            let v = s.to_f32();
            !(v >= below && v < above)
        };
        let data = volume.samples();
        let n = (hi[0] - lo[0] + 1) as usize;
        for k in lo[2]..=hi[2] {
            for j in lo[1]..=hi[1] {
                let b = volume.index(lo[0] as usize, j as usize, k as usize);
                let row = &data[b..b + n];
                if let Some(first) = row.iter().position(outside) {
                    let last = row.iter().rposition(outside).unwrap_or(first);
                    vmin[0] = vmin[0].min(lo[0] + first as u32);
                    vmax[0] = vmax[0].max(lo[0] + last as u32);
                    vmin[1] = vmin[1].min(j);
                    vmax[1] = vmax[1].max(j);
                    vmin[2] = vmin[2].min(k);
                    vmax[2] = vmax[2].max(k);
                }
            }
        }
        if vmin[0] == u32::MAX {
            return None;
        }
        Some(CellRange {
            lo: std::array::from_fn(|a| vmin[a].saturating_sub(1).max(lo[a])),
            hi: std::array::from_fn(|a| (vmax[a] + 1).min(hi[a])),
        })
    }

    /// One band of rows `y0..y1` of a frame: the octree traversal, with its nodes none of the
    /// band's rays meets culled, and the local rays of the band's pixels, whose hit, ray count
    /// and state slices (rows `y0..y1` of the frame's) are given. Returns the band's counts and
    /// its seconds spent rasterising, casting, finding critical regions and in the rest (the
    /// octree and trimming).
    fn render_band<T: Sample>(
        &self,
        f: &FrameSetup<'_, T>,
        (y0, y1): (u32, u32),
        hits: &mut [Option<Hit>],
        rays: &mut [u16],
        state: &mut [u8],
    ) -> (FrameStats, [f64; 4], Option<CellRange>) {
        let (volume, iso, view, projection) = (f.volume, f.iso, &f.view, &f.projection);
        let (class, est_mode, w, top, eye_outside) =
            (f.class, f.est_mode, f.width, f.all.hi, f.eye_outside);
        let opt = self.opt;
        let cast = |x: u32,
                    y: u32,
                    cells: CellBox,
                    clearance: Option<&Clearance>,
                    mask: Option<&BoundaryMask>| {
            self.cast(f, x, y, cells, clearance, mask)
        };
        let mut mask = BoundaryMask::default();
        let band_start = Instant::now();
        let band_rows = y1 - y0;
        let ix = |x: u32, y: u32| ((y - y0) * w + x) as usize;
        let mut marks = if est_mode == Est::Off {
            Marks::new(0, 0, y0)
        } else {
            Marks::new(w, band_rows, y0)
        };
        let regions_w = w.div_ceil(SCREEN_REGION);
        let regions_h = band_rows.div_ceil(SCREEN_REGION);
        let capacity: Vec<u32> = (0..regions_w * regions_h)
            .map(|r| {
                let (rx, ry) = (r % regions_w, r / regions_w);
                (w - rx * SCREEN_REGION).min(SCREEN_REGION)
                    * (band_rows - ry * SCREEN_REGION).min(SCREEN_REGION)
            })
            .collect();
        let mut filled = vec![0u32; capacity.len()];
        let region =
            |x: u32, y: u32| ((y - y0) / SCREEN_REGION * regions_w + x / SCREEN_REGION) as usize;
        let mut open = u64::from(w) * u64::from(band_rows);
        let mut stats = FrameStats::default();
        let (mut raster_s, mut rays_s, mut est_s) = (0.0f64, 0.0f64, 0.0f64);
        let mut spans: Vec<(u32, u32, u32)> = Vec::new();
        let mut lines: Vec<(u32, u32, u32)> = Vec::new();
        let mut columns: Vec<(u32, u32)> = Vec::new();
        // A node can hold a first hit if its values span two classes, or (eye outside)
        // if it lies in another class than the rays start in and touches the border: a
        // cap. Nodes no ray of the band meets (behind the eye, beside the band's view)
        // are culled with their subtrees.
        let mut active = |r: Range, b: CellRange| {
            let (c0, c1) = (iso.class(r.min), iso.class(r.max));
            (c0 != c1
                || (eye_outside
                    && c0 != class
                    && (0..3).any(|a| b.lo[a] == 0 || b.hi[a] == top[a])))
                && projection.may_see(
                    DVec3::from(b.lo.map(f64::from)),
                    DVec3::from(b.hi.map(f64::from)),
                    (y0, y1 - 1),
                )
        };
        // A macro-cell beyond the volume's cells (macro-cells built for another volume) would
        // be read out of bounds: the frame is refused instead.
        let mut foreign = None;
        let _ = self
            .macro_cells
            .front_to_back(view.eye, &mut active, &mut |m| {
                if (0..3).any(|a| m.cells.lo[a] >= m.cells.hi[a] || m.cells.hi[a] > top[a]) {
                    foreign = Some(m.cells);
                    return ControlFlow::Break(());
                }
                stats.macro_cells_visited += 1;
                let t0 = Instant::now();
                let count_open = |spans: &[(u32, u32, u32)]| {
                    open_pixels(
                        spans,
                        hits,
                        state,
                        w,
                        y0,
                        opt.screen_regions
                            .then_some((&filled[..], &capacity[..], regions_w)),
                    )
                };
                // A macro-cell whose every pixel is closed holds nothing visible: cheaper to
                // find out than to trim it. (A pixel whose ray meets the trimmed box meets
                // the macro-cell, so is among these.)
                if self.trim {
                    spans.clear();
                    let (lo, hi) = (m.cells.lo.map(|c| c as f32), m.cells.hi.map(|c| c as f32));
                    self.raster.scan(
                        projection,
                        Vec3::from(lo),
                        Vec3::from(hi),
                        &mut |y, x0, x1| {
                            if (y0..y1).contains(&y) {
                                spans.push((y, x0, x1))
                            }
                        },
                    );
                    if count_open(&spans) == 0 {
                        raster_s += t0.elapsed().as_secs_f64();
                        return ControlFlow::Continue(());
                    }
                    raster_s += t0.elapsed().as_secs_f64();
                }
                let Some(b) = self.trimmed(volume, iso, class, &m) else {
                    return ControlFlow::Continue(());
                };
                stats.macro_cells_projected += 1;
                let t0 = Instant::now();
                spans.clear();
                let lo = Vec3::from(b.lo.map(|c| c as f32));
                let hi = Vec3::from(b.hi.map(|c| c as f32));
                self.raster.scan(projection, lo, hi, &mut |y, x0, x1| {
                    if (y0..y1).contains(&y) {
                        spans.push((y, x0, x1))
                    }
                });
                // Is any covered pixel still open? (Skipping full screen regions.)
                let open_here = count_open(&spans);
                let t1 = Instant::now();
                raster_s += (t1 - t0).as_secs_f64();
                if open_here == 0 {
                    return ControlFlow::Continue(());
                }
                // Finding the critical region costs about a local ray per cell of the box,
                // and saves a fraction of the box's rays: not worth it on boxes with fewer
                // open pixels than [`EST_PIXELS_PER_CELL`] per cell.
                let box_cells: u64 = (0..3).map(|a| u64::from(b.hi[a] - b.lo[a])).product();
                let est_mode = if open_here < EST_PIXELS_PER_CELL * box_cells && !opt.est_every_box
                {
                    Est::Off
                } else {
                    est_mode
                };
                // Early termination: the box's critical region, in its best direction.
                let mut dir = Dir::Right;
                let mut clearance = None;
                let mut est_on = false;
                if let Some(a) = est::analyse(
                    est_mode, volume, iso, class, b, m.range, view.right, view.up, projection,
                ) {
                    dir = a.best();
                    let bounds = spans
                        .iter()
                        .fold([u32::MAX, u32::MAX, 0, 0], |r, &(y, x0, x1)| {
                            [r[0].min(x0), r[1].min(y), r[2].max(x1), r[3].max(y)]
                        });
                    let area =
                        u64::from(bounds[2] - bounds[0] + 1) * u64::from(bounds[3] - bounds[1] + 1);
                    est_on = est::mark(&a, dir, projection, bounds, &mut marks, 64 * area + 65536);
                    clearance = Some(a.clearance);
                    stats.est_boxes += u64::from(est_on);
                }
                if !est_on {
                    dir = Dir::Right;
                }
                let t2 = Instant::now();
                est_s += (t2 - t1).as_secs_f64();
                // The scan lines: rows as the raster gives them, or the columns of the
                // (convex) covered set.
                lines.clear();
                if dir.rows() {
                    lines.extend_from_slice(&spans);
                } else {
                    let x_lo = spans.iter().map(|s| s.1).min().unwrap_or(0);
                    let x_hi = spans.iter().map(|s| s.2).max().unwrap_or(0);
                    columns.clear();
                    columns.resize((x_hi - x_lo + 1) as usize, (u32::MAX, 0));
                    for &(y, x0, x1) in &spans {
                        for c in &mut columns[(x0 - x_lo) as usize..=(x1 - x_lo) as usize] {
                            *c = (c.0.min(y), c.1.max(y));
                        }
                    }
                    for (i, &(y0, y1)) in columns.iter().enumerate() {
                        if y0 <= y1 {
                            lines.push((x_lo + i as u32, y0, y1));
                        }
                    }
                }
                let cells = CellBox::new(b.lo, b.hi);
                let mask = mask
                    .build(volume, iso.bounds(class), b.lo, b.hi)
                    .then_some(&mask);
                let flag = if dir.rows() { ROW_DROPPED } else { COL_DROPPED };
                let step: i64 = if dir.ascending() { 1 } else { -1 };
                for &(fixed, first, last) in &lines {
                    let at = |pos: i64| {
                        if dir.rows() {
                            (pos as u32, fixed)
                        } else {
                            (fixed, pos as u32)
                        }
                    };
                    let (begin, end) = if dir.ascending() {
                        (i64::from(first), i64::from(last))
                    } else {
                        (i64::from(last), i64::from(first))
                    };
                    let within = |pos: i64| if step > 0 { pos <= end } else { pos >= end };
                    let mut pos = begin;
                    // The pixel before the line's first is not covered: the raster hands out
                    // every pixel whose ray meets the box, so that ray misses the box, surfaces
                    // and all, and serves as the first clear miss. (Not at the image's edge,
                    // where the box may reach beyond.)
                    // Positions of the line's axis within the band.
                    let (lim_lo, lim_hi) = if dir.rows() {
                        (0, i64::from(w))
                    } else {
                        (i64::from(y0), i64::from(y1))
                    };
                    let mut armed = est_on
                        && est_mode == Est::Sound
                        && (lim_lo..lim_hi).contains(&(begin - step));
                    let mut seen_hit = false;
                    let mut dropped_last = false;
                    while within(pos) {
                        let (x, y) = at(pos);
                        let i = ix(x, y);
                        if opt.screen_regions {
                            let r = region(x, y);
                            if filled[r] == capacity[r] {
                                // Skipped pixels are not looked at: a critical one may be
                                // among them, so the scan must cast again after the jump.
                                armed = false;
                                dropped_last = false;
                                let p = pos as u32;
                                let edge = if step > 0 {
                                    (p / SCREEN_REGION + 1) * SCREEN_REGION - 1
                                } else {
                                    p / SCREEN_REGION * SCREEN_REGION
                                };
                                pos = i64::from(edge) + step;
                                continue;
                            }
                        }
                        let marked = est_on && marks.marked(x, y);
                        if marked {
                            armed = false;
                        }
                        if hits[i].is_some() || state[i] & ERRONEOUS != 0 {
                            dropped_last = false;
                            pos += step;
                            continue;
                        }
                        if armed {
                            state[i] |= flag;
                            stats.est_dropped += 1;
                            dropped_last = true;
                            pos += step;
                            continue;
                        }
                        dropped_last = false;
                        let check = est_on && est_mode == Est::Sound && !marked;
                        let traced = cast(
                            x,
                            y,
                            cells,
                            if check { clearance.as_ref() } else { None },
                            mask,
                        );
                        state[i] &= !(ROW_DROPPED | COL_DROPPED);
                        stats.rays += 1;
                        stats.add_steps(&traced);
                        let count = &mut rays[i];
                        *count = count.saturating_add(1);
                        if let Some(hit) = traced.hit {
                            seen_hit = true;
                            open -= 1;
                            filled[region(x, y)] += 1;
                            if est_mode == Est::Paper && traced.entered_beyond {
                                // Met the surface the wrong way round: a pixel dropped
                                // earlier. Left blank and marked for recovery.
                                state[i] |= ERRONEOUS;
                            } else {
                                hits[i] = Some(hit);
                                stats.pixels_hit += 1;
                            }
                        } else if check && traced.clear {
                            armed = true;
                            stats.pixels_verified += 1;
                        } else if est_on && est_mode == Est::Paper && seen_hit && !marked {
                            // The paper: the rest of the line is dropped.
                            let mut p = pos + step;
                            while within(p) {
                                let (x, y) = at(p);
                                let j = ix(x, y);
                                if hits[j].is_none() && state[j] & ERRONEOUS == 0 {
                                    state[j] |= flag;
                                    stats.est_dropped += 1;
                                }
                                p += step;
                            }
                            dropped_last = true;
                            break;
                        }
                        pos += step;
                    }
                    // The pixel after a dropped sequence bounds it.
                    if dropped_last {
                        let past = end + step;
                        if (lim_lo..lim_hi).contains(&past) {
                            let (x, y) = at(past);
                            state[ix(x, y)] &= !flag;
                        }
                    }
                }
                rays_s += t2.elapsed().as_secs_f64();
                if opt.early_end && open == 0 {
                    ControlFlow::Break(())
                } else {
                    ControlFlow::Continue(())
                }
            });
        let elapsed = band_start.elapsed().as_secs_f64();
        (
            stats,
            [
                raster_s,
                rays_s,
                est_s,
                (elapsed - raster_s - rays_s - est_s).max(0.0),
            ],
            foreign,
        )
    }

    /// One local ray through `cells` for pixel (x, y).
    fn cast<T: Sample>(
        &self,
        f: &FrameSetup<'_, T>,
        x: u32,
        y: u32,
        cells: CellBox,
        clearance: Option<&Clearance>,
        mask: Option<&BoundaryMask>,
    ) -> Traced {
        let all = f.all;
        let ray = f
            .view
            .ray_through(f.offsets.0[x as usize], f.offsets.1[y as usize]);
        // A crossing at a span's start is a cap only if the span is the first with a length
        // of the ray's whole walk.
        let mut volume_first: Option<f32> = None;
        let mut volume_entry = |t: f32, _: bool| {
            let first = *volume_first.get_or_insert_with(|| {
                self.walk
                    .walk(ray, all)
                    .find(|s| s.t_exit > s.t_enter)
                    .map_or(f32::NAN, |s| s.t_enter)
            });
            t == first
        };
        trace_cells(
            &self.walk,
            &self.intersector,
            f.volume,
            f.iso,
            &f.view,
            f.class,
            ray,
            cells,
            &mut volume_entry,
            clearance,
            mask,
        )
    }
}

impl<O: MacroCells + Sync, R: Raster + Sync, W: Traversal + Sync, I: Intersector + Sync> Renderer
    for CellBased<'_, O, R, W, I>
{
    fn render<T: Sample>(
        &self,
        volume: &Volume<T>,
        iso: &IsoSet,
        camera: &Camera,
        progress: &dyn Progress,
    ) -> Result<Frame, RenderError> {
        let start = Instant::now();
        let view = VoxelView::new(volume, camera)?;
        let class = start_class(volume, iso, view.eye);
        let projection = Projection::new(camera, view.eye, view.dir_to_world);
        let (w, h) = (camera.width(), camera.height());
        let all = CellBox::of_volume(volume.dims());
        let eye_outside = !volume.cell_box().contains(view.eye);
        let opt = self.opt;
        // Early termination orders rays by their pixels: where f32 rays cannot resolve pixels
        // (the raster's margin widened for their stray beyond half a pixel) it is off.
        let est_mode = match opt.est {
            _ if projection.margin() > 0.5 => Est::Off,
            Est::Sound if !self.intersector.crosses_only_beyond() => Est::Off,
            m => m,
        };
        let mut hits = Image::new(w, h, None::<Hit>);
        let mut rays = Image::new(w, h, 0u16);
        let mut state = vec![0u8; (w * h) as usize];
        let setup = FrameSetup {
            volume,
            iso,
            view,
            projection,
            class,
            est_mode,
            width: w,
            all,
            eye_outside,
            offsets: view.offset_tables(),
        };
        // The image in bands of whole screen regions' rows, rendered in parallel: each band
        // runs the octree traversal for its own rows (nodes none of its rays meets culled),
        // so its pixels get the local rays a frame of their own would give them.
        let bands = match opt.bands {
            0 => match rayon::current_num_threads() as u32 {
                0 | 1 => 1,
                t => 2 * t,
            },
            b => b,
        };
        let band_h = h
            .div_ceil(bands.clamp(1, h.div_ceil(SCREEN_REGION)))
            .div_ceil(SCREEN_REGION)
            * SCREEN_REGION;
        let chunk = (band_h * w) as usize;
        let done: Vec<(FrameStats, [f64; 4], Option<CellRange>)> = hits
            .pixels_mut()
            .par_chunks_mut(chunk)
            .zip(rays.pixels_mut().par_chunks_mut(chunk))
            .zip(state.par_chunks_mut(chunk))
            .enumerate()
            .map(|(band, ((hits, rays), state))| {
                let y0 = band as u32 * band_h;
                let y1 = (y0 + band_h).min(h);
                let out = self.render_band(&setup, (y0, y1), hits, rays, state);
                progress.rows_done(y1 - y0);
                out
            })
            .collect();
        let mut stats = FrameStats::default();
        let (mut raster_s, mut rays_s, mut est_s, mut octree_s) = (0.0, 0.0, 0.0, 0.0);
        if let Some(cells) = done.iter().find_map(|d| d.2) {
            return Err(RenderError::MacroCellOutside {
                lo: cells.lo,
                hi: cells.hi,
                cells: all.hi,
            });
        }
        for (s, [r, l, e, o], _) in &done {
            stats.add_counts(s);
            raster_s += r;
            rays_s += l;
            est_s += e;
            octree_s += o;
        }
        // Hole recovery: blank runs of dropped pixels bounded by hit pixels not dropped, and
        // pixels closed as erroneous, get a ray through the whole volume.
        let t_holes = Instant::now();
        if opt.holes {
            let mut found: Vec<(u32, u32)> = Vec::new();
            for y in 0..h {
                for x in 0..w {
                    let i = (y * w + x) as usize;
                    if state[i] & ERRONEOUS != 0 {
                        state[i] |= QUEUED;
                        found.push((x, y));
                    }
                }
            }
            for (flag, n_lines, len) in [(ROW_DROPPED, h, w), (COL_DROPPED, w, h)] {
                let idx = |line: u32, p: u32| {
                    if flag == ROW_DROPPED {
                        (line * w + p) as usize
                    } else {
                        (p * w + line) as usize
                    }
                };
                for line in 0..n_lines {
                    let mut p = 0u32;
                    while p < len {
                        let i = idx(line, p);
                        if !(hits.pixels()[i].is_none() && state[i] & flag != 0) {
                            p += 1;
                            continue;
                        }
                        let a = p;
                        while p < len && {
                            let j = idx(line, p);
                            hits.pixels()[j].is_none() && state[j] & flag != 0
                        } {
                            p += 1;
                        }
                        let bound = |q: u32| {
                            let j = idx(line, q);
                            hits.pixels()[j].is_some() && state[j] & flag == 0
                        };
                        if a > 0 && p < len && bound(a - 1) && bound(p) {
                            for q in a..p {
                                let j = idx(line, q);
                                if state[j] & QUEUED == 0 {
                                    state[j] |= QUEUED;
                                    found.push(if flag == ROW_DROPPED {
                                        (q, line)
                                    } else {
                                        (line, q)
                                    });
                                }
                            }
                        }
                    }
                }
            }
            stats.holes_found = found.len() as u64;
            for (x, y) in found {
                let ray = view.pixel_ray(x, y);
                let traced = trace_volume(
                    &self.walk,
                    &self.intersector,
                    volume,
                    iso,
                    &view,
                    class,
                    ray,
                );
                stats.rays += 1;
                stats.add_steps(&traced);
                let count = rays.get_mut(x, y);
                *count = count.saturating_add(1);
                if let Some(hit) = traced.hit {
                    *hits.get_mut(x, y) = Some(hit);
                    stats.pixels_hit += 1;
                    stats.holes_recovered += 1;
                }
            }
        }
        let holes_s = t_holes.elapsed().as_secs_f64();
        let seconds = start.elapsed().as_secs_f64();
        Ok(Frame {
            hits,
            rays_per_pixel: Some(rays),
            stats: FrameStats {
                seconds,
                raster_seconds: raster_s,
                rays_seconds: rays_s,
                est_seconds: est_s,
                holes_seconds: holes_s,
                octree_seconds: octree_s,
                ..stats
            },
        })
    }
}
