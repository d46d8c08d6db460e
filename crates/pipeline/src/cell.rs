use crate::reference::trace_cells;
use crate::{Frame, FrameStats, Progress, RenderError, Renderer, VoxelView, start_class};
use firsthit_core::{Camera, Class, Hit, Image, IsoSet, Sample, Volume, glam::Vec3};
use firsthit_intersect::Intersector;
use firsthit_octree::{CellRange, MacroCell, MacroCells, Range};
use firsthit_raster::{Projection, Raster};
use firsthit_traversal::{CellBox, Traversal};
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
        for k in lo[2]..=hi[2] {
            for j in lo[1]..=hi[1] {
                for i in lo[0]..=hi[0] {
                    let v = volume.value(i as usize, j as usize, k as usize);
                    if iso.class(v) != class || v.is_nan() {
                        for (a, c) in [i, j, k].into_iter().enumerate() {
                            vmin[a] = vmin[a].min(c);
                            vmax[a] = vmax[a].max(c);
                        }
                    }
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
}

impl<O: MacroCells, R: Raster, W: Traversal, I: Intersector> Renderer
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
        let top = all.hi;
        let eye_outside = !volume.cell_box().contains(view.eye);
        let mut hits = Image::new(w, h, None::<Hit>);
        let mut rays = Image::new(w, h, 0u16);
        let mut open = u64::from(w) * u64::from(h);
        let mut stats = FrameStats::default();
        let (mut raster_s, mut rays_s) = (0.0f64, 0.0f64);
        let mut spans: Vec<(u32, u32, u32)> = Vec::new();
        // A node can hold a first hit if its values span two classes, or (eye outside) if it
        // lies in another class than the rays start in and touches the border: a cap.
        let mut active = |r: Range, b: CellRange| {
            let (c0, c1) = (iso.class(r.min), iso.class(r.max));
            c0 != c1
                || (eye_outside && c0 != class && (0..3).any(|a| b.lo[a] == 0 || b.hi[a] == top[a]))
        };
        let _ = self
            .macro_cells
            .front_to_back(view.eye, &mut active, &mut |m| {
                stats.macro_cells_visited += 1;
                let Some(b) = self.trimmed(volume, iso, class, &m) else {
                    return ControlFlow::Continue(());
                };
                stats.macro_cells_projected += 1;
                let t0 = Instant::now();
                spans.clear();
                let lo = Vec3::from(b.lo.map(|c| c as f32));
                let hi = Vec3::from(b.hi.map(|c| c as f32));
                self.raster.scan(&projection, lo, hi, &mut |y, x0, x1| {
                    spans.push((y, x0, x1))
                });
                let t1 = Instant::now();
                let cells = CellBox::new(b.lo, b.hi);
                for &(y, x0, x1) in &spans {
                    for x in x0..=x1 {
                        if hits.get(x, y).is_some() {
                            continue;
                        }
                        let ray = view.pixel_ray(x, y);
                        stats.rays += 1;
                        let count = rays.get_mut(x, y);
                        *count = count.saturating_add(1);
                        // A crossing at a span's start is a cap only if the span is the first
                        // with a length of the ray's whole walk.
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
                        let (hit, steps) = trace_cells(
                            &self.walk,
                            &self.intersector,
                            volume,
                            iso,
                            &view,
                            class,
                            ray,
                            cells,
                            &mut volume_entry,
                        );
                        stats.ray_steps += steps;
                        if hit.is_some() {
                            *hits.get_mut(x, y) = hit;
                            stats.pixels_hit += 1;
                            open -= 1;
                        }
                    }
                }
                raster_s += (t1 - t0).as_secs_f64();
                rays_s += t1.elapsed().as_secs_f64();
                if open == 0 {
                    ControlFlow::Break(())
                } else {
                    ControlFlow::Continue(())
                }
            });
        progress.rows_done(h);
        let seconds = start.elapsed().as_secs_f64();
        Ok(Frame {
            hits,
            rays_per_pixel: Some(rays),
            stats: FrameStats {
                seconds,
                raster_seconds: raster_s,
                rays_seconds: rays_s,
                octree_seconds: (seconds - raster_s - rays_s).max(0.0),
                ..stats
            },
        })
    }
}
