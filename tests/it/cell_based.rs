//! The cell-based renderer against the reference renderer, whole images: the same hits (mask,
//! depth, threshold, normal) over random analytic volumes (thin shells, sub-voxel struts,
//! saddles, noise; half of them on rotated, sheared, anisotropic grids), one or two
//! thresholds, cameras outside, inside and on the axes with fields of view up to 170 degrees,
//! every intersection method, macro-cell sizes 4 to 16, trimming on and off.
//!
//! The two must agree to the bit: the cell-based renderer casts the same pixel rays, its
//! local walks give each cell the spans the whole walk gives it, and both run the same
//! per-cell code. The specification allows 1e-3 voxel of depth; any difference is reported.

use firsthit_core::{Camera, Hit, Image, IsoSet, glam::Vec3};
use firsthit_intersect::Fast;
use firsthit_octree::{CellRange, MacroCell, MacroCells, MinMaxOctree, Range};
use firsthit_pipeline::{CellBased, Est, Frame, NoProgress, Optimisations, Reference, Renderer};
use firsthit_raster::{Hull, Projection, Raster};
use firsthit_traversal::AmanatidesWoo;
use std::ops::ControlFlow;

/// `firsthit_verify::image::same_as_reference` with the octree (wrapped by `wrap`), the
/// raster given and the crate's walk; returns the number of cases with at least one hit.
fn run<O: MacroCells + Sync, R: Raster + Sync + Copy>(
    cases: u32,
    wrap: impl Fn(MinMaxOctree) -> O,
    raster: R,
) -> Result<usize, String> {
    firsthit_verify::image::same_as_reference(
        |v, edges| {
            MinMaxOctree::build_with_edges(v, edges)
                .map(&wrap)
                .map_err(|e| e.to_string())
        },
        raster,
        AmanatidesWoo,
        cases,
    )
    .map(|r| r.exercised)
    .map_err(|e| e.to_string())
}

/// The images agree to the bit, or the first pixel that differs.
fn compare(reference: &Image<Option<Hit>>, cell: &Image<Option<Hit>>) -> Result<(), String> {
    firsthit_verify::image::first_difference(reference, cell).map_or(Ok(()), Err)
}

#[test]
fn cell_based_and_reference_renderers_give_the_same_image() {
    let cases = firsthit_tests::configured_cases(2000);
    let with_hits = run(cases, |t| t, Hull).unwrap_or_else(|e| panic!("{e}"));
    eprintln!("{cases} scenes, {with_hits} with at least one pixel hit");
    assert!(
        with_hits > cases as usize / 2,
        "{with_hits} scenes with hits"
    );
}

/// Planted bug: a raster that drops the last pixel of every row.
#[derive(Clone, Copy)]
struct ShortRows;
impl Raster for ShortRows {
    fn scan(&self, p: &Projection, lo: Vec3, hi: Vec3, row: &mut dyn FnMut(u32, u32, u32)) {
        Hull.scan(p, lo, hi, &mut |y, x0, x1| {
            if x1 > x0 {
                row(y, x0, x1 - 1);
            }
        });
    }
}

/// Planted bug: macro-cells handed out back to front.
struct BackToFront(MinMaxOctree);
impl MacroCells for BackToFront {
    fn macro_cell_edges(&self) -> [u32; 3] {
        self.0.macro_cell_edges()
    }
    fn front_to_back(
        &self,
        eye: Vec3,
        active: &mut dyn FnMut(Range, CellRange) -> bool,
        visit: &mut dyn FnMut(MacroCell) -> ControlFlow<()>,
    ) -> ControlFlow<()> {
        let mut all = Vec::new();
        let _ = self.0.front_to_back(eye, active, &mut |m| {
            all.push(m);
            ControlFlow::Continue(())
        });
        for m in all.into_iter().rev() {
            visit(m)?;
        }
        ControlFlow::Continue(())
    }
}

/// Planted bug: a walk that loses the last cell of every box (the local rays' walk: the
/// reference keeps the crate's own).
#[derive(Clone, Copy)]
struct DropsLastCell;
impl firsthit_traversal::Traversal for DropsLastCell {
    type Walk = std::vec::IntoIter<firsthit_traversal::CellSpan>;
    fn walk(
        &self,
        ray: firsthit_core::Ray,
        cells: firsthit_traversal::CellBox,
    ) -> std::vec::IntoIter<firsthit_traversal::CellSpan> {
        let mut v: Vec<_> = AmanatidesWoo.walk(ray, cells).collect();
        v.pop();
        v.into_iter()
    }
}

#[test]
fn the_whole_image_property_rejects_planted_bugs() {
    // Either a pixel differs or, first in the shrunk case, the count of boundary cells the
    // local rays test (with seed 1008 a lost pixel's ray showed there first).
    let lost = |e: &str| e.contains("pixel") || e.contains("boundary steps");
    let e = run(500, |t| t, ShortRows).expect_err("a raster losing pixels passed");
    assert!(lost(&e), "{e}");
    let e = run(500, BackToFront, Hull).expect_err("back-to-front order passed");
    assert!(lost(&e), "{e}");
    let e = firsthit_verify::image::same_as_reference(
        |v, edges| MinMaxOctree::build_with_edges(v, edges).map_err(|e| e.to_string()),
        Hull,
        DropsLastCell,
        500,
    )
    .expect_err("a walk losing cells passed");
    assert!(lost(&e.message), "{e}");
}

/// A fuzz input decoded as `fuzz/fuzz_targets/render.rs` decodes it: the scene, the camera,
/// and the cell-based renderer's macro-cell size and trimming.
fn fuzz_scene(
    data: &[u8],
) -> Option<(
    firsthit_core::Volume<i16>,
    IsoSet,
    Camera,
    u32,
    bool,
    Optimisations,
)> {
    use firsthit_core::{Volume, glam::DVec3};
    let f = |i: usize| f32::from_le_bytes([data[i], data[i + 1], data[i + 2], data[i + 3]]) as f64;
    let eye = DVec3::new(f(0), f(4), f(8));
    let at = DVec3::new(f(12), f(16), f(20));
    let up = DVec3::new(f(24), f(28), f(32));
    let iso = [f(40) as f32, f(44) as f32];
    let spacing = DVec3::new(f(48), 1.0, 1.0);
    let dims = [
        2 + data[52] as usize % 6,
        2 + data[53] as usize % 6,
        2 + data[54] as usize % 6,
    ];
    let (w, h) = (1 + data[55] as u32 % 8, 1 + data[56] as u32 % 8);
    let camera = Camera::new(eye, at, up, f(36), w, h).ok()?;
    let iso = IsoSet::new(&iso[..1 + data[57] as usize % 2]).ok()?;
    let n = dims[0] * dims[1] * dims[2];
    let samples: Vec<i16> = (0..n)
        .map(|i| i16::from(data[(58 + i) % data.len()]) * 8 - 1000)
        .collect();
    let volume = Volume::with_spacing(dims, samples, spacing, DVec3::ZERO).ok()?;
    Some((
        volume,
        iso,
        camera,
        4 + u32::from(data[58] % 13),
        data[59] & 1 == 0,
        Optimisations {
            est: if data[59] & 2 == 0 {
                Est::Sound
            } else {
                Est::Off
            },
            holes: data[59] & 4 == 0,
            screen_regions: data[59] & 8 == 0,
            early_end: data[59] & 16 == 0,
            bands: u32::from(data[59] >> 5),
            est_every_box: true,
        },
    ))
}

/// Both renderers' frames (reference, cell-based) for the fuzz input `name`, as
/// `fuzz/fuzz_targets/render.rs` renders it.
fn fuzz_frames(name: &str) -> [Result<Frame, firsthit_pipeline::RenderError>; 2] {
    fuzz_frames_of(name, &fuzz_input(name))
}

/// The bytes of the fuzz finding `name` in tests/fixtures/fuzz.
fn fuzz_input(name: &str) -> Vec<u8> {
    std::fs::read(
        std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("fixtures/fuzz")
            .join(name),
    )
    .unwrap()
}

/// [`fuzz_frames`] of the bytes `data` (`name` labels them).
fn fuzz_frames_of(name: &str, data: &[u8]) -> [Result<Frame, firsthit_pipeline::RenderError>; 2] {
    let (volume, iso, camera, n, trim, opt) = fuzz_scene(data).expect("a scene");
    eprintln!(
        "{name}: dims {:?} spacing {:?} iso {:?} eye {:?} fov {} {}x{} n {n} trim {trim}",
        volume.dims(),
        volume.spacing(),
        iso.values(),
        camera.eye(),
        camera.fov_y_degrees(),
        camera.width(),
        camera.height()
    );
    // As the fuzz target: fewer cells along z for some inputs.
    let edges = [n, n, (n >> (data[58] / 13 % 4)).max(1)];
    let tree = MinMaxOctree::build_with_edges(&volume, edges).unwrap();
    let reference =
        Reference::new(AmanatidesWoo, Fast::default()).render(&volume, &iso, &camera, &NoProgress);
    let cell = CellBased {
        macro_cells: &tree,
        raster: Hull,
        walk: AmanatidesWoo,
        intersector: Fast::default(),
        trim,
        opt,
    }
    .render(&volume, &iso, &camera, &NoProgress);
    [reference, cell]
}

/// Both renderers give the same image for the fuzz input `name`.
/// Each such input lost a hit pixel, so the frames have some: two blank frames would agree
/// without showing anything.
fn assert_same_image(name: &str) {
    let [reference, cell] = fuzz_frames(name).map(|f| f.unwrap_or_else(|e| panic!("{e}")));
    assert!(reference.stats.pixels_hit > 0, "{name}: no pixel hit");
    compare(&reference.hits, &cell.hits).unwrap_or_else(|e| panic!("{name}: {e}"));
}

/// Both renderers refuse the fuzz input `name`: its spacing lies outside `SPACING_RANGE`.
fn assert_spacing_refused(name: &str) {
    for r in fuzz_frames(name) {
        assert!(
            matches!(r, Err(firsthit_pipeline::RenderError::Spacing { .. })),
            "{name}: {:?}",
            r.map(|_| ())
        );
    }
}

/// Found by `fuzz/render` (a bug in the code): a field of view of 2e-38 degrees and a voxel
/// spacing of 1e30 mm made pixels far narrower than f32 resolves a ray's direction (its tiny
/// y and z components even fell below f32's range and counted as zero, so the ray hit the
/// volume's face); the raster's fixed 0.1-pixel margin then left out the pixel whose f32 ray
/// hit. The margin now covers the stray angle of f32 rays, however narrow the pixels, and a
/// spacing outside 1e-6..1e6 mm is refused (the third finding below).
#[test]
fn regression_fuzz_render_cell_differs_1() {
    assert_spacing_refused("render-cell-differs-1.bin");
    // The spacing refused, the narrow pixels still reach the raster's margin: the same
    // input with a spacing of 1 mm renders alike, with pixels hit.
    let name = "render-cell-differs-1.bin";
    let mut data = fuzz_input(name);
    data[48..52].copy_from_slice(&1f32.to_le_bytes());
    let [reference, cell] =
        fuzz_frames_of(name, &data).map(|f| f.unwrap_or_else(|e| panic!("{e}")));
    eprintln!("{name} at 1 mm: {} pixels hit", reference.stats.pixels_hit);
    assert!(
        reference.stats.pixels_hit > 0,
        "{name} at 1 mm: no pixel hit"
    );
    compare(&reference.hits, &cell.hits).unwrap_or_else(|e| panic!("{name}: {e}"));
}

/// Found by `fuzz/render` (a bug in the code): an eye 4e-16 voxel below the volume's face and
/// a field of view of 7e-30 degrees: the near cut came so close to the eye that projected
/// points reached 1e47 pixels, and the convex hull, computed among numbers that large, lost
/// the part of the outline over the image. The box's faces are now clipped to the
/// margin-widened view before projecting, so the hull works on numbers of the image's size.
#[test]
fn regression_fuzz_render_cell_differs_2() {
    assert_same_image("render-cell-differs-2.bin");
}

/// Found by `fuzz/render` (a limit, now refused): a voxel spacing of 1.2e30 mm along x and 1 mm
/// along y and z. The index-space f32 rays and the world-space f64 projection then disagree
/// (the box is 5e30 mm wide and 4 mm high); both renderers now refuse spacings outside
/// 1e-6..1e6 mm with one error naming them.
#[test]
fn regression_fuzz_render_cell_differs_3() {
    assert_spacing_refused("render-cell-differs-3.bin");
}

/// Found by `fuzz/render` (a bug in the code): an eye 5e-32 voxel outside the volume's face,
/// with ordinary spacing (32 mm) and field of view (8 degrees): the cut in front of the eye
/// came closer than the rounding of the box's other coordinates, and the clipped outline lost
/// a pixel whose ray hits the face right away. An eye within a hair of a box now gets the
/// directions moving towards it across the faces it lies on or beyond.
#[test]
fn regression_fuzz_render_cell_differs_4() {
    assert_same_image("render-cell-differs-4.bin");
}

/// Found by `fuzz/render` with early termination on every box (a bug in the code): a field of
/// view of 2e-38 degrees, an eye on the volume's face. Its pixels are far narrower than f32
/// rays resolve, so the rays' order along a scan line is not their pixels' and the sound
/// rule's argument does not apply: a pixel after a clear miss was dropped although its ray
/// hit. Early termination is now off where the raster's margin had to be widened past half a
/// pixel for f32 rays' stray.
#[test]
fn regression_fuzz_render_est_differs_1() {
    assert_same_image("render-est-differs-1.bin");
}

/// Found by `fuzz/render` with early termination on every box (a bug in the code, though not
/// in early termination): trimming to the box of boundary cells alone lost a hit that
/// rounding moves into the cell after one: the ray leaves a boundary cell still in its class
/// (the exit value, 2e-7 of a cell short of the face, weighs in a corner at -760) and the next
/// cell, all of whose corners lie beyond, is crossed where the ray enters it. Trimming is back
/// to the box of the voxels beyond the class widened by a cell, which holds every such cell.
#[test]
fn regression_fuzz_render_trim_differs_1() {
    assert_same_image("render-trim-differs-1.bin");
}

/// Found by `fuzz/render` (a bug in the code, older than early termination): the eye on the
/// volume's corner; a ray leaves a boundary cell still in its class (its exit value is
/// evaluated 2e-7 of a cell short of the face, where a corner at -760 still weighs in) and
/// enters a macro-cell wholly in another class, which the reference crosses where it enters
/// and the cell-based renderer never visits. Such a crossing is now found at the exit of the
/// cell before, by both.
#[test]
fn regression_fuzz_render_differs_3() {
    assert_same_image("render-differs-3.bin");
}

/// Claims to cross only where the value leaves the class (turning early termination on),
/// but crosses in every boundary cell as the trivial method does.
#[derive(Clone, Copy)]
struct ClaimsBeyond;
impl firsthit_intersect::Intersector for ClaimsBeyond {
    fn first_crossing(
        &self,
        seg: &firsthit_intersect::Segment,
        iso: &IsoSet,
        class: u8,
    ) -> Option<firsthit_intersect::Crossing> {
        firsthit_intersect::Trivial.first_crossing(seg, iso, class)
    }
    fn crosses_only_beyond(&self) -> bool {
        true
    }
}

#[test]
fn an_intersector_of_ones_own_is_checked_in_the_whole_image_with_the_optimisations() {
    let octree = |v: &firsthit_core::Volume<f32>, edges| {
        MinMaxOctree::build_with_edges(v, edges).map_err(|e| e.to_string())
    };
    let cases = firsthit_tests::configured_cases(500);
    let r = firsthit_verify::image::same_as_reference_with(
        octree,
        Hull,
        AmanatidesWoo,
        firsthit_intersect::Exact,
        cases,
    )
    .unwrap_or_else(|e| panic!("{e}"));
    assert!(r.exercised > cases as usize / 2, "{r:?}");
    let e = firsthit_verify::image::same_as_reference_with(
        octree,
        Hull,
        AmanatidesWoo,
        ClaimsBeyond,
        2000,
    )
    .expect_err("a false claim passed the image check");
    // Only where early termination ran: with the optimisations off the image is right.
    assert!(
        e.message.contains("with Optimisations") && e.message.contains("est: Sound"),
        "{e}"
    );
}

/// Macro-cells built for a larger volume than the one rendered would be read beyond it: the
/// frame is refused with an error naming the box, not a panic (a swapped-in structure gets
/// the same).
#[test]
fn macro_cells_of_another_volume_are_refused_not_read_out_of_bounds() {
    use firsthit_core::glam::DVec3;
    use firsthit_phantom::analytic::sphere;
    let small = sphere([12, 12, 12], Vec3::splat(5.5), 4.0);
    let large = sphere([20, 20, 20], Vec3::splat(9.5), 7.0);
    let tree = MinMaxOctree::build_with_edges(&large, [8, 8, 8]).unwrap_or_else(|e| panic!("{e}"));
    let camera = Camera::new(
        DVec3::new(5.5, -30.0, 5.5),
        DVec3::splat(5.5),
        DVec3::Z,
        30.0,
        16,
        16,
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let iso = IsoSet::new(&[0.0]).unwrap_or_else(|e| panic!("{e}"));
    let e = CellBased {
        macro_cells: &tree,
        raster: Hull,
        walk: AmanatidesWoo,
        intersector: Fast::default(),
        trim: true,
        opt: Optimisations::default(),
    }
    .render(&small, &iso, &camera, &NoProgress)
    .expect_err("macro-cells of a larger volume rendered");
    let msg = e.to_string();
    assert!(
        msg.contains("reaches beyond the volume's [11, 11, 11] cells"),
        "{msg}"
    );
}

/// `experiments::versus` times two renderers of any stages on the same frames: per camera the
/// first renderer's frame, then the second's, each with its own counts (those of rendering
/// it alone), and the text names them.
#[test]
fn versus_measures_each_renderer_on_each_frame() {
    use firsthit_core::glam::DVec3;
    use firsthit_phantom::analytic::sphere;
    use firsthit_pipeline::experiments::{versus, versus_text};
    let volume = sphere([20, 20, 20], Vec3::splat(9.5), 7.0);
    let tree = MinMaxOctree::build_with_edges(&volume, [8, 8, 8]).unwrap_or_else(|e| panic!("{e}"));
    let cell = CellBased {
        macro_cells: &tree,
        raster: Hull,
        walk: AmanatidesWoo,
        intersector: Fast::default(),
        trim: true,
        opt: Optimisations::default(),
    };
    let reference = Reference::new(AmanatidesWoo, Fast::default());
    let iso = IsoSet::new(&[0.0]).unwrap_or_else(|e| panic!("{e}"));
    // From afar (the sphere small in the image) and close up (it fills the image).
    let cameras: Vec<Camera> = [-60.0, -12.0]
        .map(|y| {
            Camera::new(
                DVec3::new(9.5, y, 9.5),
                DVec3::splat(9.5),
                DVec3::Z,
                30.0,
                24,
                16,
            )
            .unwrap_or_else(|e| panic!("{e}"))
        })
        .to_vec();
    let frames =
        versus(&reference, &cell, &volume, &iso, &cameras, 2).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(frames.len(), 2);
    for (camera, [a, b]) in cameras.iter().zip(&frames) {
        let alone = |r: &dyn Fn() -> Result<Frame, firsthit_pipeline::RenderError>| {
            r().unwrap_or_else(|e| panic!("{e}")).stats
        };
        let ra = alone(&|| reference.render(&volume, &iso, camera, &NoProgress));
        let rb = alone(&|| cell.render(&volume, &iso, camera, &NoProgress));
        assert_eq!((a.stats.rays, a.stats.ray_steps), (ra.rays, ra.ray_steps));
        assert_eq!((b.stats.rays, b.stats.ray_steps), (rb.rays, rb.ray_steps));
        assert_eq!(a.stats.pixels_hit, b.stats.pixels_hit);
        assert_eq!(a.rays_per_pixel, ra.rays as f64 / (24.0 * 16.0));
        assert!(a.seconds > 0.0 && b.seconds > 0.0, "{a:?} {b:?}");
    }
    // The close-up hits more pixels than the far view.
    assert!(frames[1][0].stats.pixels_hit > frames[0][0].stats.pixels_hit);
    let text = versus_text(["reference", "mine"], &frames);
    assert!(
        text.contains("\nmine ") && text.contains("ratio reference/mine per frame"),
        "{text}"
    );
    // The two take turns at going first, and their frames are timed around the call: a
    // renderer of one's own that leaves its frame time 0 is timed all the same.
    struct Logged<'a, R> {
        name: &'static str,
        inner: R,
        log: &'a std::sync::Mutex<Vec<&'static str>>,
    }
    impl<R: Renderer> Renderer for Logged<'_, R> {
        fn render<T: firsthit_core::Sample>(
            &self,
            volume: &firsthit_core::Volume<T>,
            iso: &IsoSet,
            camera: &Camera,
            progress: &dyn firsthit_pipeline::Progress,
        ) -> Result<Frame, firsthit_pipeline::RenderError> {
            self.log.lock().unwrap().push(self.name);
            let mut frame = self.inner.render(volume, iso, camera, progress)?;
            frame.stats.seconds = 0.0;
            Ok(frame)
        }
    }
    let log = std::sync::Mutex::new(Vec::new());
    let (a, b) = (
        Logged {
            name: "a",
            inner: reference,
            log: &log,
        },
        Logged {
            name: "b",
            inner: cell,
            log: &log,
        },
    );
    let timed = versus(&a, &b, &volume, &iso, &cameras[..1], 4).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(
        *log.lock().unwrap(),
        ["a", "b", "b", "a", "a", "b", "b", "a"]
    );
    assert!(timed[0].iter().all(|m| m.seconds > 0.0), "{timed:?}");
}
