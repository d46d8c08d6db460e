//! Stages composed: the cell-based renderer built from your macro-cells, raster and walk
//! against the reference renderer, whole images, to the bit.
//!
//! The two must agree to the bit: the cell-based renderer casts the same pixel rays, its
//! local walks give each cell the spans the whole walk gives it, and both run the same
//! per-cell code; a stage that loses a pixel, a macro-cell, a cell or the view order shows
//! as a pixel that differs (or, first in a shrunk case, as a boundary cell the local rays did
//! not test). The reference walks with the walk under test too: two renderers that share a
//! walk agree to the bit only if a macro-cell's walk gives the whole walk's spans (what
//! [`crate::walk::sub_box`] checks), and [`crate::walk::cells`] says whether those spans are
//! the right cells. With firsthit's own walk the reference is itself checked against the
//! first-hit rule ([`crate::renderer::first_hits`]).

use crate::scene::{Scene, camera, edges, scene, sized_in_world};
use crate::{Failure, Report, TestSample, fail, requantised, run, threshold_in};
use firsthit_core::{Camera, Hit, Image, IsoSet, Sample, Volume};
use firsthit_intersect::{Exact, Fast, Intersector, Trivial};
use firsthit_octree::MacroCells;
use firsthit_pipeline::{
    CellBased, Est, Frame, FrameStats, NoProgress, Optimisations, Reference, Renderer,
};
use firsthit_raster::Raster;
use firsthit_traversal::{AmanatidesWoo, Traversal};
use proptest::prelude::*;
use proptest::test_runner::TestCaseError;

/// An intersection method of a case.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    /// [`Trivial`].
    Trivial,
    /// [`Fast`] with this many interpolations.
    Fast(u8),
    /// [`Exact`].
    Exact,
}

/// A scene, a camera, an intersection method (for [`same_as_reference`]; the intersector
/// under test in [`same_as_reference_with`]), a macro-cell size, trimming on or off, and a
/// set of the optimisations the renderer is checked with beside all of them off.
#[derive(Debug, Clone)]
pub struct Case {
    /// The volume and its thresholds.
    pub scene: Scene,
    /// The camera, in the volume's world.
    pub camera: Camera,
    /// The intersection method.
    pub method: Method,
    /// Macro-cell edge (cells), before [`edges`] makes it anisotropic in some cases.
    pub n: u32,
    /// Trimming.
    pub trim: bool,
    /// The optimisations of the second cell-based frame ([`optimisations`]).
    pub opt: Optimisations,
}

/// A random set of the optimisations (paper, sections 2.5.2 to 2.7): sound early
/// termination or off, hole recovery, screen regions and early end each on or off, one to
/// five bands of rows (explicit: 0, two per thread, would run a seed differently on another
/// machine); termination on every box in three cases of four (the small test images would
/// otherwise leave most boxes below its cost rule's bar), by that rule, as renders run it,
/// in the fourth.
pub fn optimisations() -> impl Strategy<Value = Optimisations> {
    (
        any::<bool>(),
        any::<bool>(),
        any::<bool>(),
        any::<bool>(),
        1u32..=5,
        prop::bool::weighted(0.75),
    )
        .prop_map(|(e, h, s, x, bands, every)| Optimisations {
            est: if e { Est::Sound } else { Est::Off },
            holes: h,
            screen_regions: s,
            early_end: x,
            bands,
            est_every_box: every,
        })
}

/// The cases of [`same_as_reference`]: the [`scene`]s, cameras outside, inside and on the
/// axes, images of 4 to 24 pixels a side, every intersection method, macro-cells of 4 to 16,
/// trimming on and off, random [`optimisations`].
pub fn case() -> impl Strategy<Value = Case> {
    (
        scene(),
        camera(20),
        (4u32..=24, 4u32..=24),
        prop_oneof![
            1 => Just(Method::Trivial),
            3 => (1u8..=3).prop_map(Method::Fast),
            2 => Just(Method::Exact)
        ],
        4u32..=16,
        any::<bool>(),
        optimisations(),
    )
        .prop_filter_map(
            "a camera in the world",
            |(scene, cam, (w, h), method, n, trim, opt)| {
                let camera = sized_in_world(&cam, w, h, &scene.volume)?;
                Some(Case {
                    scene,
                    camera,
                    method,
                    n,
                    trim,
                    opt,
                })
            },
        )
}

/// A hit's fields as bits: "the same to the bit" tells -0.0 from 0.0 (and a NaN equals itself).
pub fn hit_bits(h: &Option<Hit>) -> Option<(u32, u8, [u32; 3])> {
    h.map(|h| (h.t.to_bits(), h.iso, h.normal.to_array().map(f32::to_bits)))
}

/// The first pixel where two images differ (to the bit), as a message; `None` if none does.
pub fn first_difference(
    reference: &Image<Option<Hit>>,
    other: &Image<Option<Hit>>,
) -> Option<String> {
    for y in 0..reference.height() {
        for x in 0..reference.width() {
            let (r, c) = (reference.get(x, y), other.get(x, y));
            if hit_bits(r) != hit_bits(c) {
                return Some(format!(
                    "pixel ({x}, {y}): reference {r:?}, cell-based {c:?}"
                ));
            }
        }
    }
    None
}

/// The reference's frame and the cell-based renderer's, built from the stages given, with
/// the optimisations off and with the case's.
#[allow(clippy::too_many_arguments)]
fn frames<T, O, R, W, I>(
    v: &Volume<T>,
    iso: &[f32],
    case: &Case,
    macro_cells: &O,
    raster: R,
    walk: W,
    intersector: I,
) -> Result<[Frame; 3], TestCaseError>
where
    T: Sample,
    O: MacroCells,
    R: Raster + Sync + Clone,
    W: Traversal + Sync + Clone,
    I: Intersector + Sync + Copy,
{
    let iso = IsoSet::new(iso).map_err(fail)?;
    let reference = Reference::new(walk.clone(), intersector)
        .render(v, &iso, &case.camera, &NoProgress)
        .map_err(fail)?;
    let cell = |opt| {
        CellBased {
            macro_cells,
            raster: raster.clone(),
            walk: walk.clone(),
            intersector,
            trim: case.trim,
            opt,
        }
        .render(v, &iso, &case.camera, &NoProgress)
        .map_err(fail)
    };
    // One to three bands of rows, by the case's macro-cell size.
    let off = cell(Optimisations {
        bands: 1 + case.n % 3,
        ..Optimisations::NONE
    })?;
    let on = cell(case.opt)?;
    Ok([reference, off, on])
}

/// One case of [`same_as_reference`] (the case's own intersection method), for pinning a
/// counterexample as a regression test; `Ok(true)` if firsthit's reference renderer (its own
/// walk, fast intersection) hits a pixel.
pub fn check_case<O, R, W>(
    case: &Case,
    macro_cells: &O,
    raster: R,
    walk: W,
) -> Result<bool, TestCaseError>
where
    O: MacroCells,
    R: Raster + Sync + Clone,
    W: Traversal + Sync + Clone,
{
    match case.method {
        Method::Trivial => check_case_with(case, macro_cells, raster, walk, Trivial),
        Method::Fast(k) => check_case_with(case, macro_cells, raster, walk, Fast::new(k)),
        Method::Exact => check_case_with(case, macro_cells, raster, walk, Exact),
    }
}

/// One case of [`same_as_reference_with`]: `intersector` in both renderers (the case's
/// method is not used).
pub fn check_case_with<O, R, W, I>(
    case: &Case,
    macro_cells: &O,
    raster: R,
    walk: W,
    intersector: I,
) -> Result<bool, TestCaseError>
where
    O: MacroCells,
    R: Raster + Sync + Clone,
    W: Traversal + Sync + Clone,
    I: Intersector + Sync + Copy,
{
    check_volume(
        &case.scene.volume,
        &case.scene.iso,
        case,
        macro_cells,
        raster,
        walk,
        intersector,
    )
}

/// A case's scene in `T` (see [`TestSample`]: i16 holds its values times 1000, u16 times
/// 1000 plus 30000, u8 times 100 plus 128), and its thresholds turned alike (in an integer
/// type to the nearest half: about half on a sample value). `macro_cells` of
/// [`check_case_of`] are built from this volume.
pub fn scene_in<T: TestSample>(case: &Case) -> (Volume<T>, Vec<f32>) {
    let iso = case
        .scene
        .iso
        .iter()
        .map(|&t| threshold_in::<T>(t, T::SCENE))
        .collect();
    (requantised(&case.scene.volume, T::SCENE), iso)
}

/// One case of [`same_as_reference_of`], for pinning: the case's scene in `T`
/// ([`scene_in`], from which `macro_cells` is built) and the case's own intersection method.
pub fn check_case_of<T, O, R, W>(
    case: &Case,
    macro_cells: &O,
    raster: R,
    walk: W,
) -> Result<bool, TestCaseError>
where
    T: TestSample,
    O: MacroCells,
    R: Raster + Sync + Clone,
    W: Traversal + Sync + Clone,
{
    let (v, iso) = scene_in::<T>(case);
    // Two thresholds a scene keeps apart may meet in a coarse type: such a case is not one.
    if IsoSet::new(&iso).is_err() {
        return Ok(false);
    }
    let (o, r, w) = (macro_cells, raster, walk);
    match case.method {
        Method::Trivial => check_volume(&v, &iso, case, o, r, w, Trivial),
        Method::Fast(k) => check_volume(&v, &iso, case, o, r, w, Fast::new(k)),
        Method::Exact => check_volume(&v, &iso, case, o, r, w, Exact),
    }
}

/// [`check_case_with`] on the volume `v` and thresholds `iso` (the case's scene, or it in
/// another sample type).
#[allow(clippy::too_many_arguments)]
fn check_volume<T, O, R, W, I>(
    v: &Volume<T>,
    iso: &[f32],
    case: &Case,
    macro_cells: &O,
    raster: R,
    walk: W,
    intersector: I,
) -> Result<bool, TestCaseError>
where
    T: Sample,
    O: MacroCells,
    R: Raster + Sync + Clone,
    W: Traversal + Sync + Clone,
    I: Intersector + Sync + Copy,
{
    let [r, c, o] = frames(v, iso, case, macro_cells, raster, walk, intersector)?;
    if let Some(d) = first_difference(&r.hits, &c.hits) {
        return Err(TestCaseError::fail(d));
    }
    if let Some(d) = first_difference(&r.hits, &o.hits) {
        return Err(TestCaseError::fail(format!("with {:?}: {d}", case.opt)));
    }
    // Without early termination the local rays test the very boundary cells the whole rays
    // test in front of their hits: no more (trimming and inactive macro-cells leave out only
    // cells wholly in the start class), no fewer (which is what makes the reference's count
    // a floor).
    prop_assert_eq!(
        r.stats.boundary_steps,
        c.stats.boundary_steps,
        "boundary steps: reference {}, cell-based {}",
        r.stats.boundary_steps,
        c.stats.boundary_steps
    );
    // The local rays' cells are the whole rays' cells in front of the hits, each box's a
    // stretch of them: a gap between two boundary cells of a local ray is one of the whole
    // ray's, and what a local ray walks from its first boundary cell on, the whole ray walks
    // from its first boundary cell on.
    prop_assert!(
        c.stats.boundary_gaps <= r.stats.boundary_gaps,
        "gaps: reference {}, cell-based {}",
        r.stats.boundary_gaps,
        c.stats.boundary_gaps
    );
    let from_first = |s: &FrameStats| s.ray_steps - s.steps_before_boundary;
    prop_assert!(
        from_first(&c.stats) <= from_first(&r.stats),
        "steps from the first boundary cell: reference {}, cell-based {}",
        from_first(&r.stats),
        from_first(&c.stats)
    );
    let iso = IsoSet::new(iso).map_err(fail)?;
    let hit = Reference::new(AmanatidesWoo, Fast::new(2))
        .render(v, &iso, &case.camera, &NoProgress)
        .map_err(fail)?
        .stats
        .pixels_hit
        > 0;
    Ok(hit)
}

/// The cell-based renderer with your macro-cells (`build(volume, edges)`, for each case's
/// macro-cell size: cubic edges of 4 to 16 cells, or fewer cells along y and z, as
/// thick-slice volumes get), `raster` and `walk` gives, on every case, the reference
/// renderer's image to the bit (hit mask, depth, threshold and normal of every pixel), with
/// the optimisations off and with a random set of them on (sound early termination, mostly
/// forced on every box, hole recovery, screen regions, early end, one to five bands: the
/// optimisations renders use), and with them off its local rays test exactly the boundary cells the reference's
/// rays test in front of their hits. Cases: the [`scene`]s (thin shells, sub-voxel struts,
/// saddles, noise, integer labels; half on rotated, sheared, anisotropic grids), one or two
/// thresholds, cameras outside, inside and on the axes with fields of view up to 170
/// degrees and images of 4 to 24 pixels a side, every intersection method, trimming on and
/// off. The reference walks with `walk` too (see the module's notes). `exercised`: the
/// cases in which firsthit's reference renderer (its own walk, fast intersection) hits a
/// pixel.
pub fn same_as_reference<O, R, W>(
    build: impl Fn(&Volume<f32>, [u32; 3]) -> Result<O, String>,
    raster: R,
    walk: W,
    cases: u32,
) -> Result<Report, Failure>
where
    O: MacroCells,
    R: Raster + Sync + Clone,
    W: Traversal + Sync + Clone,
{
    run("image::same_as_reference", cases, &case(), |case| {
        let o = build(&case.scene.volume, edges(case.n)).map_err(TestCaseError::fail)?;
        check_case(&case, &o, raster.clone(), walk.clone())
    })
}

/// [`same_as_reference`] with your intersector in both renderers instead of firsthit's
/// three: for an intersection method of your own, with the other stages yours or
/// firsthit's (`MinMaxOctree`, `Hull`, `AmanatidesWoo`). Early termination runs only with
/// a method whose [`Intersector::crosses_only_beyond`] is true, and then holds it to that
/// claim: a method that crosses where the value has not left the class shows as a pixel
/// the termination dropped (check the claim alone with
/// [`crate::intersect::only_beyond`]).
pub fn same_as_reference_with<O, R, W, I>(
    build: impl Fn(&Volume<f32>, [u32; 3]) -> Result<O, String>,
    raster: R,
    walk: W,
    intersector: I,
    cases: u32,
) -> Result<Report, Failure>
where
    O: MacroCells,
    R: Raster + Sync + Clone,
    W: Traversal + Sync + Clone,
    I: Intersector + Sync + Copy,
{
    run("image::same_as_reference_with", cases, &case(), |case| {
        let o = build(&case.scene.volume, edges(case.n)).map_err(TestCaseError::fail)?;
        check_case_with(&case, &o, raster.clone(), walk.clone(), intersector)
    })
}

/// [`same_as_reference`] for macro-cells built from volumes of sample type `T` (an octree of
/// i16 CT samples, say): the same cases, each scene in `T` ([`scene_in`]), the reference
/// rendering that volume too.
pub fn same_as_reference_of<T, O, R, W>(
    build: impl Fn(&Volume<T>, [u32; 3]) -> Result<O, String>,
    raster: R,
    walk: W,
    cases: u32,
) -> Result<Report, Failure>
where
    T: TestSample,
    O: MacroCells,
    R: Raster + Sync + Clone,
    W: Traversal + Sync + Clone,
{
    run("image::same_as_reference_of", cases, &case(), |case| {
        let (v, _) = scene_in::<T>(&case);
        let o = build(&v, edges(case.n)).map_err(TestCaseError::fail)?;
        check_case_of::<T, O, R, W>(&case, &o, raster.clone(), walk.clone())
    })
}
