use crate::mask::BoundaryMask;
use crate::{Frame, FrameStats, Progress, RenderError, Renderer, VoxelView, start_class};
use firsthit_core::{Camera, Class, Hit, Image, IsoSet, Ray, Sample, Volume, glam::Vec3};
use firsthit_intersect::{Crossing, Intersector, Segment, segment_range};
use firsthit_traversal::{CellBox, Traversal};
use rayon::prelude::*;
use std::time::Instant;

/// The conventional first-hit ray caster (paper, section 3): a ray per pixel from the eye
/// through the whole volume, cell by cell, stopping at the first cell in which the
/// intersector finds the value leaving the ray's start class.
///
/// A cell whose 8 corners all lie in the start class is skipped without evaluating the
/// interpolant (the interpolant stays within its corners' range); that is the only shortcut.
/// Where the eye is outside and the value just inside the volume's border is already in
/// another class, the hit is at the border (a cap) and is lit with the border face's normal.
#[derive(Debug, Clone, Copy, Default)]
pub struct Reference<W, I> {
    /// The voxel walk.
    pub walk: W,
    /// The intersection method.
    pub intersector: I,
}

impl<W: Traversal + Sync, I: Intersector + Sync> Reference<W, I> {
    /// A reference renderer with these stages.
    pub fn new(walk: W, intersector: I) -> Self {
        Reference { walk, intersector }
    }
}

/// [`trace_cells`] over every cell of the volume, from the ray's entry into it: a whole ray.
#[inline]
pub(crate) fn trace_volume<T: Sample, W: Traversal, I: Intersector>(
    walk: &W,
    intersector: &I,
    volume: &Volume<T>,
    iso: &IsoSet,
    view: &VoxelView,
    class: Class,
    ray: Ray,
) -> Traced {
    trace_cells(
        walk,
        intersector,
        volume,
        iso,
        view,
        class,
        ray,
        CellBox::of_volume(volume.dims()),
        &mut |_, first_here| first_here,
        None,
        None,
    )
}

/// What [`trace_cells`] found.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Traced {
    /// The first hit, if any.
    pub hit: Option<Hit>,
    /// Cells visited.
    pub steps: u64,
    /// Of those, cells with a corner outside the start class (or NaN), passed with positive
    /// length: the ones whose intersection test no walk can skip.
    pub boundary: u64,
    /// Of `steps`, those before the first boundary cell (all of them if none).
    pub before_boundary: u64,
    /// Runs of cells wholly in the start class between two boundary cells.
    pub gaps: u64,
    /// The hit lies where the ray entered `cells`, its value there already beyond the class,
    /// and it is not a cap: the ray met the surface before this box (or rounding put the
    /// shared face's value beyond).
    pub entered_beyond: bool,
    /// With a [`Clearance`] asked for and no hit: every value of the interpolant along the
    /// ray's path through `cells` lies strictly inside the clearance bounds.
    pub clear: bool,
}

/// Value bounds a ray's path must keep strictly inside to be *clear* of the surfaces: the
/// class' bounds, drawn in by a margin.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Clearance {
    pub below: f64,
    pub above: f64,
}

/// The first hit of `ray` among the cells of `cells` (all of the volume's, or a sub-box: the
/// walk gives a sub-box's cells the very spans the whole walk gives them, so a renderer that
/// walks macro-cells finds the hits this finds walking the volume). `volume_entry(t_enter,
/// first_here)` says whether a span with positive length starting at `t_enter` (the first
/// such span of this walk if `first_here`) is the first such span of the ray's walk through
/// the whole volume: a crossing at its start is a cap. With `clearance`, a ray without a hit
/// also reports whether its path stayed clear. With `mask` (the boundary cells of `cells` for
/// `class`), a cell it marks as wholly in the class is passed without reading its corners
/// once the path is known not to be clear (the same outcome: such a cell is only read for
/// the clear-path check).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(crate) fn trace_cells<T: Sample, W: Traversal, I: Intersector>(
    walk: &W,
    intersector: &I,
    volume: &Volume<T>,
    iso: &IsoSet,
    view: &VoxelView,
    class: Class,
    ray: Ray,
    cells: CellBox,
    volume_entry: &mut dyn FnMut(f32, bool) -> bool,
    clearance: Option<&Clearance>,
    mask: Option<&BoundaryMask>,
) -> Traced {
    let mut steps = 0u64;
    let mut boundary = 0u64;
    // For the floors of `FrameStats`, kept on the boundary cells' path only: the step of the
    // last boundary cell, the steps before the first, the gaps (a boundary cell that is not
    // the step right after the last).
    let (mut last_boundary, mut before_boundary, mut gaps) = (0u64, 0u64, 0u64);
    let mut first = true;
    let mut clear = clearance.is_some();
    let bounds = iso.bounds(class);
    // How much the ray's origin rounds its points (for `beyond_at_exit`): once per ray.
    let reach = ray.origin.abs().max_element();
    for span in walk.walk(ray, cells) {
        steps += 1;
        // A zero-length span only touches its cell at an edge or a corner, a point the
        // spans before and after it evaluate anyway: it can hold no crossing of its own.
        if span.t_exit <= span.t_enter {
            continue;
        }
        let first_here = std::mem::replace(&mut first, false);
        if !clear && mask.is_some_and(|m| !m.boundary(span.cell)) {
            continue;
        }
        let corners = volume.cell_corners(span.cell);
        let (lo, hi) = corners
            .iter()
            .fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), &v| {
                (lo.min(v), hi.max(v))
            });
        let inside = bounds.contains_range(lo, hi);
        if !inside {
            if boundary == 0 {
                before_boundary = steps - 1;
            } else {
                gaps += u64::from(last_boundary + 1 != steps);
            }
            last_boundary = steps;
            boundary += 1;
        }
        // Near the surfaces (or NaN): a clear path must be checked along the segment.
        let near = clear
            && clearance.is_some_and(|c| {
                !(f64::from(lo) > c.below && f64::from(hi) < c.above)
                    || corners.iter().any(|v| v.is_nan())
            });
        if inside && !near {
            continue;
        }
        let base = Vec3::new(
            span.cell[0] as f32,
            span.cell[1] as f32,
            span.cell[2] as f32,
        );
        let local = |t: f32| (ray.at(t) - base).clamp(Vec3::ZERO, Vec3::ONE);
        let seg = Segment {
            corners,
            entry: local(span.t_enter),
            exit: local(span.t_exit),
        };
        let found = if inside {
            None
        } else {
            intersector.first_crossing(&seg, iso, class)
        };
        // A boundary cell the ray leaves still in its class, next to a cell wholly beyond it:
        // the crossing is at the exit (the exit value, a hair short of the face by rounding,
        // said otherwise). Found here, not at the next cell's entry, so that a renderer which
        // never visits that cell (its macro-cell lies wholly in another class) finds it too.
        let found = match found {
            None if !inside => beyond_at_exit(
                volume,
                iso,
                class,
                span.cell,
                &corners,
                base + seg.exit,
                reach,
            )
            .map(|iso_index| Crossing {
                s: 1.0,
                iso: iso_index,
            }),
            f => f,
        };
        let Some(x) = found else {
            if let (true, Some(c)) = (near, clearance) {
                let (vlo, vhi) = segment_range(&seg);
                clear = vlo > c.below && vhi < c.above;
            }
            continue;
        };
        let t = span.t_enter + x.s * (span.t_exit - span.t_enter);
        // A cap: the ray came from outside and the border value is already beyond. The
        // face's normal is its index axis, mapped to the world like a gradient.
        let cap_axis = if x.s == 0.0 && volume_entry(span.t_enter, first_here) {
            CellBox::of_volume(volume.dims())
                .aabb()
                .clip_with_axis(&ray)
                .and_then(|c| c.2)
        } else {
            None
        };
        let gradient = match cap_axis {
            Some(a) => Vec3::AXES[a],
            None => volume.gradient(base + seg.point(x.s)),
        };
        let normal = view.facing_normal(gradient, &ray);
        // Only a boundary cell holds a crossing: `before_boundary` is set.
        debug_assert!(boundary > 0);
        return Traced {
            hit: Some(Hit {
                t,
                iso: x.iso,
                normal,
            }),
            steps,
            boundary,
            before_boundary,
            gaps,
            entered_beyond: x.s == 0.0 && first_here && cap_axis.is_none(),
            clear: false,
        };
    }
    Traced {
        hit: None,
        steps,
        boundary,
        before_boundary: if boundary == 0 {
            steps
        } else {
            before_boundary
        },
        gaps,
        entered_beyond: false,
        clear,
    }
}

/// How near a face (relative to the size of the numbers that made it: about eight f32
/// roundings) a ray's exit point counts as on it for [`beyond_at_exit`]. Not more: a ray
/// passing a cell's edge farther off than rounding explains does not enter the cell.
const EXIT_ON_FACE: f32 = 1e-6;

/// Whether a cell other than `cell` (whose corner values are `own`) that holds the point `p` (a
/// ray's exit from `cell`, in index space: on a face, an edge or a corner, give or take
/// rounding) has all its corners in one class other than `class`; the threshold the ray
/// crosses into it if so. The corners the two cells share are looked at first, so a
/// neighbour's values are read only where `cell`'s own already lie wholly beyond there.
/// `reach`: the largest component of the ray's origin, which rounds `p` as much as `p`'s
/// own size does.
fn beyond_at_exit<T: Sample>(
    volume: &Volume<T>,
    iso: &IsoSet,
    class: Class,
    cell: [u32; 3],
    own: &[f32; 8],
    p: Vec3,
    reach: f32,
) -> Option<u8> {
    // Corner `c` of a cell is on its upper side along axis `a` when bit `a` of `c` is set.
    const UPPER: [u8; 3] = [0b1010_1010, 0b1100_1100, 0b1111_0000];
    let dims = volume.dims();
    let p = p.to_array();
    // Per axis, the neighbour across a face `p` lies on (-1 below, 1 above, 0 none: not near
    // a face, or that face is the grid's), and the corners on that face (all 8 where none).
    let mut side = [0i32; 3];
    let mut face = [0xffu8; 3];
    for a in 0..3 {
        let c = cell[a];
        let local = p[a] - c as f32;
        let near = EXIT_ON_FACE * (1.0 + p[a].abs() + reach);
        if local <= near && c > 0 {
            (side[a], face[a]) = (-1, !UPPER[a]);
        } else if local >= 1.0 - near && (c as usize) + 2 < dims[a] {
            (side[a], face[a]) = (1, UPPER[a]);
        }
    }
    if side == [0; 3] {
        return None;
    }
    // Whether the corners `mask` of `values` are all in one class beyond `class` (none NaN):
    // that class.
    let one_class_beyond = |values: &[f32; 8], mask: u8| {
        let beyond = iso.class(values[mask.trailing_zeros() as usize]);
        (beyond != class
            && set_bits(mask).all(|c| !values[c].is_nan() && iso.class(values[c]) == beyond))
        .then_some(beyond)
    };
    // Every neighbour shares with `cell` at least the corners on all the faces `p` lies on
    // (a face, an edge or one corner): unless those are all in one class beyond `class`, no
    // neighbour qualifies. The usual way out: a ray leaving a boundary cell in its class
    // through the middle of a face.
    one_class_beyond(own, face[0] & face[1] & face[2])?;
    // The neighbours, in the order x outermost, a cell's own index before its neighbour's:
    // bit 2 of `which` moves along x, bit 1 along y, bit 0 along z.
    for which in 1..8u32 {
        let moved = [which >> 2 & 1 == 1, which >> 1 & 1 == 1, which & 1 == 1];
        if (0..3).any(|a| moved[a] && side[a] == 0) {
            continue;
        }
        // The corners shared with that neighbour: on each axis moved along, the side facing it.
        let mut shared = 0xffu8;
        let mut n = cell;
        for a in 0..3 {
            if moved[a] {
                shared &= face[a];
                n[a] = n[a].wrapping_add_signed(side[a]);
            }
        }
        if one_class_beyond(own, shared).is_none() {
            continue;
        }
        if let Some(c0) = one_class_beyond(&volume.cell_corners(n), 0xff) {
            return Some(iso.boundary(class, c0) as u8);
        }
    }
    None
}

/// The indices of the set bits of `mask`, lowest first.
fn set_bits(mut mask: u8) -> impl Iterator<Item = usize> {
    std::iter::from_fn(move || {
        (mask != 0).then(|| {
            let c = mask.trailing_zeros() as usize;
            mask &= mask - 1;
            c
        })
    })
}

impl<W: Traversal + Sync, I: Intersector + Sync> Renderer for Reference<W, I> {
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
        let (w, h) = (camera.width(), camera.height());
        let mut hits = Image::new(w, h, None);
        let stats = hits
            .pixels_mut()
            .par_chunks_mut(w as usize)
            .enumerate()
            .map(|(y, row)| {
                let mut s = FrameStats::default();
                for (x, px) in row.iter_mut().enumerate() {
                    let ray = view.pixel_ray(x as u32, y as u32);
                    let traced = trace_volume(
                        &self.walk,
                        &self.intersector,
                        volume,
                        iso,
                        &view,
                        class,
                        ray,
                    );
                    s.rays += 1;
                    s.add_steps(&traced);
                    s.pixels_hit += u64::from(traced.hit.is_some());
                    *px = traced.hit;
                }
                progress.rows_done(1);
                s
            })
            .reduce(FrameStats::default, |mut a, b| {
                a.add_counts(&b);
                a
            });
        Ok(Frame {
            hits,
            rays_per_pixel: None,
            stats: FrameStats {
                seconds: start.elapsed().as_secs_f64(),
                ..stats
            },
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::NoProgress;
    use firsthit_core::glam::{DAffine3, DVec3};
    use firsthit_intersect::Fast;
    use firsthit_traversal::AmanatidesWoo;

    /// One ray along +x through a row of seven cells: in class, three boundary cells it passes
    /// by (a corner beyond, the value along the ray well short of the threshold), two in class,
    /// and, if `wall`, a boundary cell holding the hit.
    fn row_of_cells(wall: bool) -> FrameStats {
        let data: Vec<f32> = (0..32usize)
            .map(|i| {
                let (x, y) = (i % 8, i / 8 % 2);
                let beyond = (y == 1 && (x == 2 || x == 3)) || (wall && x == 7);
                if beyond { 200.0 } else { 0.0 }
            })
            .collect();
        let volume = Volume::new([8, 2, 2], data, DAffine3::IDENTITY).unwrap();
        let iso = IsoSet::new(&[100.0]).unwrap();
        let camera = Camera::new(
            DVec3::new(-1.0, 0.05, 0.5),
            DVec3::new(10.0, 0.05, 0.5),
            DVec3::Z,
            30.0,
            1,
            1,
        )
        .unwrap();
        let frame = Reference::new(AmanatidesWoo, Fast::new(2))
            .render(&volume, &iso, &camera, &NoProgress)
            .unwrap();
        assert_eq!(frame.stats.pixels_hit, u64::from(wall));
        frame.stats
    }

    #[test]
    fn steps_are_counted_before_the_first_boundary_cell_and_gaps_between_them() {
        let s = row_of_cells(true);
        let got = (
            s.ray_steps,
            s.boundary_steps,
            s.steps_before_boundary,
            s.boundary_gaps,
        );
        // Cells 0..=6: 0 in class, 1-3 boundary, 4-5 in class (a gap), 6 the hit.
        assert_eq!(got, (7, 4, 1, 1));
        // Without the wall the run after the last boundary cell closes no gap.
        let s = row_of_cells(false);
        let got = (
            s.ray_steps,
            s.boundary_steps,
            s.steps_before_boundary,
            s.boundary_gaps,
        );
        assert_eq!(got, (7, 3, 1, 0));
    }

    /// [`trace_cells`] from class 0 with the fast intersection (k = 2), asking whether the
    /// path stays inside `clearance`.
    fn trace_checking_clearance(
        volume: &Volume<f32>,
        iso: &IsoSet,
        view: &VoxelView,
        ray: Ray,
        cells: CellBox,
        clearance: &Clearance,
        mask: Option<&BoundaryMask>,
    ) -> Traced {
        trace_cells(
            &AmanatidesWoo,
            &Fast::new(2),
            volume,
            iso,
            view,
            0,
            ray,
            cells,
            &mut |_, first_here| first_here,
            Some(clearance),
            mask,
        )
    }

    #[test]
    fn a_mask_does_not_pass_cells_a_clear_path_check_must_read() {
        // All in the class below 100, one slab of voxels at 95: inside the class, but not
        // clear of it with a margin to 90. The slab's cells are not boundary cells, so the
        // mask would pass them; while the path may still be clear, it must not.
        for slab in [false, true] {
            let data: Vec<f32> = (0..32usize)
                .map(|i| if slab && i % 8 == 3 { 95.0 } else { 0.0 })
                .collect();
            let volume = Volume::new([8, 2, 2], data, DAffine3::IDENTITY).unwrap();
            let iso = IsoSet::new(&[100.0]).unwrap();
            let camera = Camera::new(
                DVec3::new(-1.0, 0.5, 0.5),
                DVec3::new(10.0, 0.5, 0.5),
                DVec3::Z,
                30.0,
                1,
                1,
            )
            .unwrap();
            let view = VoxelView::new(&volume, &camera).unwrap();
            let ray = Ray::from_origin(Vec3::new(-1.0, 0.5, 0.5), Vec3::X);
            let cells = CellBox::of_volume(volume.dims());
            let clearance = Clearance {
                below: f64::NEG_INFINITY,
                above: 90.0,
            };
            let mut mask = BoundaryMask::default();
            assert!(mask.build(&volume, iso.bounds(0), cells.lo, cells.hi));
            assert!((0..7).all(|x| !mask.boundary([x, 0, 0])));
            let trace = |mask: Option<&BoundaryMask>| {
                trace_checking_clearance(&volume, &iso, &view, ray, cells, &clearance, mask)
            };
            let (plain, masked) = (trace(None), trace(Some(&mask)));
            assert!(plain.hit.is_none() && masked.hit.is_none());
            assert_eq!(plain.clear, !slab);
            assert_eq!(masked.clear, !slab, "slab {slab}");
            assert_eq!(masked.steps, plain.steps);
        }
    }

    #[test]
    fn a_miss_whose_path_rises_beyond_the_class_inside_a_cell_is_not_clear() {
        // One cell; along the diagonal z = 0.5 the interpolant is -1 at both ends and 1 in
        // the middle: beyond the threshold 0 and back inside one cell. The fast intersection
        // looks at the ends and reports no crossing, but the path is not clear: early
        // termination must not take such a miss for a clear one (which the whole-image
        // property, on random scenes, does not catch).
        let corner = |x: usize, y: usize| if x == y { -1.0f32 } else { 3.0 };
        let data: Vec<f32> = (0..8usize).map(|i| corner(i & 1, (i >> 1) & 1)).collect();
        let volume = Volume::new([2, 2, 2], data, DAffine3::IDENTITY).unwrap();
        let iso = IsoSet::new(&[0.0]).unwrap();
        let camera = Camera::new(
            DVec3::new(-1.0, -1.0, 0.5),
            DVec3::new(2.0, 2.0, 0.5),
            DVec3::Z,
            30.0,
            1,
            1,
        )
        .unwrap();
        let view = VoxelView::new(&volume, &camera).unwrap();
        let ray = Ray::from_origin(Vec3::new(-1.0, -1.0, 0.5), Vec3::new(1.0, 1.0, 0.0));
        let cells = CellBox::of_volume(volume.dims());
        for (clearance, want_clear) in [
            // Margins about the class (-inf, 0): the path rises to 1.
            (
                Clearance {
                    below: f64::NEG_INFINITY,
                    above: -0.001,
                },
                false,
            ),
            // Bounds wide enough for the whole path: clear.
            (
                Clearance {
                    below: -2.0,
                    above: 2.0,
                },
                true,
            ),
        ] {
            let traced =
                trace_checking_clearance(&volume, &iso, &view, ray, cells, &clearance, None);
            assert!(
                traced.hit.is_none(),
                "the fast intersection sees the ends only"
            );
            assert_eq!(traced.steps, 1);
            assert_eq!(traced.clear, want_clear, "{clearance:?}");
        }
    }

    /// [`beyond_at_exit`] as first written, its shared corners found by filtering all 8: the
    /// oracle for the bit-mask version.
    fn beyond_at_exit_plain<T: Sample>(
        volume: &Volume<T>,
        iso: &IsoSet,
        class: Class,
        cell: [u32; 3],
        own: &[f32; 8],
        p: Vec3,
        reach: f32,
    ) -> Option<u8> {
        let dims = volume.dims();
        let choices: [[Option<u32>; 2]; 3] = std::array::from_fn(|a| {
            let c = cell[a];
            let local = p[a] - c as f32;
            let near = EXIT_ON_FACE * (1.0 + p[a].abs() + reach);
            let other = if local <= near && c > 0 {
                Some(c - 1)
            } else if local >= 1.0 - near && (c as usize) + 2 < dims[a] {
                Some(c + 1)
            } else {
                None
            };
            [Some(c), other]
        });
        for i in choices[0].into_iter().flatten() {
            for j in choices[1].into_iter().flatten() {
                for k in choices[2].into_iter().flatten() {
                    let n = [i, j, k];
                    if n == cell {
                        continue;
                    }
                    let shared = (0..8usize).filter(|&c| {
                        (0..3).all(|a| n[a] == cell[a] || (c >> a & 1 == 1) == (n[a] > cell[a]))
                    });
                    let beyond = iso.class(own[shared.clone().next().unwrap_or(0)]);
                    if beyond == class
                        || shared
                            .clone()
                            .any(|c| own[c].is_nan() || iso.class(own[c]) != beyond)
                    {
                        continue;
                    }
                    let corners = volume.cell_corners(n);
                    let c0 = iso.class(corners[0]);
                    if c0 != class
                        && !corners[0].is_nan()
                        && corners.iter().all(|&v| !v.is_nan() && iso.class(v) == c0)
                    {
                        return Some(iso.boundary(class, c0) as u8);
                    }
                }
            }
        }
        None
    }

    #[test]
    fn beyond_at_exit_agrees_with_the_plain_version() {
        // Small volumes split in two values by a plane, some voxels changed (so that whole
        // faces and cells lie in one class often), exit points on faces, edges and corners
        // and off them.
        let mut seed = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = move |n: u64| {
            seed = seed
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            (seed >> 33) % n
        };
        let iso = IsoSet::new(&[0.0, 1.0]).unwrap();
        let values = [-1.0, -0.5, 0.5, 0.7, 2.0, 3.0, f32::NAN];
        let offsets = [0.0, 2e-7, 2e-5, 0.5, 1.0 - 2e-5, 1.0 - 2e-7, 1.0];
        let (mut found, mut cases) = (0, 0);
        for _ in 0..200 {
            // Two values either side of a plane across an axis, a few voxels changed.
            let (axis, split) = (next(3) as usize, next(4) as usize);
            let (v0, v1) = (values[next(6) as usize], values[next(6) as usize]);
            let data: Vec<f32> = (0..64usize)
                .map(|i| {
                    let at = [i % 4, i / 4 % 4, i / 16];
                    match next(12) {
                        0 => values[next(7) as usize],
                        _ if at[axis] < split => v0,
                        _ => v1,
                    }
                })
                .collect();
            let volume = Volume::new([4, 4, 4], data, DAffine3::IDENTITY).unwrap();
            for _ in 0..500 {
                let cell = [next(3) as u32, next(3) as u32, next(3) as u32];
                let p = Vec3::from(std::array::from_fn::<f32, 3, _>(|a| {
                    cell[a] as f32 + offsets[next(7) as usize]
                }));
                let class = next(3) as Class;
                let own = volume.cell_corners(cell);
                // Eyes near and far.
                let reach = [0.0, 1e3][next(2) as usize];
                let want = beyond_at_exit_plain(&volume, &iso, class, cell, &own, p, reach);
                let got = beyond_at_exit(&volume, &iso, class, cell, &own, p, reach);
                assert_eq!(got, want, "cell {cell:?} p {p} class {class} own {own:?}");
                found += usize::from(want.is_some());
                cases += 1;
            }
        }
        // The cases reach the interesting branch, not only the early outs.
        assert!(
            found * 50 > cases,
            "only {found} of {cases} cases found a crossing"
        );
    }
}
