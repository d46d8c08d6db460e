//! Early scan-line termination, hole recovery, screen regions and early end (paper, sections
//! 2.5.2 to 2.7): the cell-based renderer with them all on gives, pixel for pixel and to the
//! bit, the image it gives with them all off, which is the reference's, over random volumes
//! with sub-voxel struts in random directions, thin shells, stent-like wire meshes, saddles
//! and noise (half of them on rotated, sheared, anisotropic grids), one or two thresholds,
//! cameras outside, inside and on the axes, fields of view up to 170 degrees, macro-cells of
//! 4 to 16, trimming on and off, the fast and the exact intersection.
//!
//! The same cases rendered with the paper's own termination rule (one representative normal
//! per boundary cell, dangerous faces) and its blank-run hole recovery must go wrong in some
//! of them: otherwise the property could not tell a sound rule from the paper's.

use firsthit_core::{Camera, Hit, Image, IsoSet};
use firsthit_intersect::{Exact, Fast, Intersector};
use firsthit_octree::MinMaxOctree;
use firsthit_phantom::analytic;
use firsthit_pipeline::{CellBased, Est, Frame, NoProgress, Optimisations, Reference, Renderer};
use firsthit_raster::Hull;
use firsthit_traversal::AmanatidesWoo;
use firsthit_verify::scene::{Scene, camera, edges, scene, sized_in_world};
use proptest::prelude::*;
use proptest::test_runner::{TestCaseError, TestRunner};
use std::sync::Mutex;

#[derive(Debug, Clone, Copy)]
enum Method {
    Fast(u8),
    Exact,
}

#[derive(Debug, Clone)]
struct Case {
    scene: Scene,
    camera: Camera,
    method: Method,
    n: u32,
    trim: bool,
    /// A random combination of the optimisations, checked beside all-on and all-off.
    some: Optimisations,
}

/// Stent-like meshes beside the shared scenes (which hold the shells, struts, saddles and
/// noise).
fn scenes() -> impl Strategy<Value = Scene> {
    let n = 20usize;
    let mesh = (
        any::<u64>(),
        4.0f32..8.5,
        2usize..7,
        0.15f32..0.8,
        any::<bool>(),
    )
        .prop_map(move |(seed, radius, wires, sigma, two)| Scene {
            name: format!("wire_mesh seed {seed} radius {radius} wires {wires} sigma {sigma}"),
            volume: analytic::wire_mesh([n, n, n], seed, radius, wires, sigma),
            iso: if two { vec![-0.3, 0.0] } else { vec![0.0] },
        });
    prop_oneof![3 => scene(), 1 => mesh]
}

fn case() -> impl Strategy<Value = Case> {
    (
        scenes(),
        camera(20),
        (8u32..=40, 8u32..=40),
        prop_oneof![3 => (1u8..=3).prop_map(Method::Fast), 1 => Just(Method::Exact)],
        4u32..=16,
        any::<bool>(),
        firsthit_verify::image::optimisations(),
    )
        .prop_filter_map(
            "a camera in the world",
            |(scene, cam, (w, h), method, n, trim, some)| {
                let camera = sized_in_world(&cam, w, h, &scene.volume)?;
                Some(Case {
                    scene,
                    camera,
                    method,
                    n,
                    trim,
                    some,
                })
            },
        )
}

/// Every optimisation on, termination on every box (the small test images would otherwise
/// leave most boxes below the cost rule's bar), in four bands of rows (what the renderer's
/// default makes of a two-thread pool, fixed so that a seed runs alike on every machine).
const ALL: Optimisations = Optimisations {
    est: Est::Sound,
    holes: true,
    screen_regions: true,
    early_end: true,
    bands: 4,
    est_every_box: true,
};

/// The paper's termination rule and recovery, on every box.
const PAPER: Optimisations = Optimisations {
    est: Est::Paper,
    ..ALL
};

/// The paper's termination rule without its recovery: to show the recovery does recover.
const PAPER_NO_HOLES: Optimisations = Optimisations {
    holes: false,
    ..PAPER
};

#[derive(Debug, Default)]
struct Tally {
    cases: usize,
    with_hits: usize,
    dropped: u64,
    verified: u64,
    est_boxes: u64,
    rays_off: u64,
    rays_on: u64,
    paper_failures: usize,
    paper_wrong_surface: u64,
    paper_unrecovered: u64,
    paper_holes_recovered: u64,
    paper_no_holes_unrecovered: u64,
    first_paper_failure: Option<String>,
}

fn cell<I: Intersector + Sync + Copy>(
    case: &Case,
    tree: &MinMaxOctree,
    iso: &IsoSet,
    intersector: I,
    opt: Optimisations,
) -> Result<Frame, TestCaseError> {
    CellBased {
        macro_cells: tree,
        raster: Hull,
        walk: AmanatidesWoo,
        intersector,
        trim: case.trim,
        opt,
    }
    .render(&case.scene.volume, iso, &case.camera, &NoProgress)
    .map_err(|e| TestCaseError::fail(e.to_string()))
}

/// The first pixel where two images differ, described.
fn difference(a: &Image<Option<Hit>>, b: &Image<Option<Hit>>) -> Option<String> {
    for y in 0..a.height() {
        for x in 0..a.width() {
            if firsthit_verify::image::hit_bits(a.get(x, y))
                != firsthit_verify::image::hit_bits(b.get(x, y))
            {
                return Some(format!(
                    "pixel ({x}, {y}): {:?} vs {:?}",
                    a.get(x, y),
                    b.get(x, y)
                ));
            }
        }
    }
    None
}

fn check<I: Intersector + Sync + Copy>(
    case: &Case,
    intersector: I,
    tally: &Mutex<Tally>,
) -> Result<(), TestCaseError> {
    let iso = IsoSet::new(&case.scene.iso).map_err(|e| TestCaseError::fail(e.to_string()))?;
    let tree = MinMaxOctree::build_with_edges(&case.scene.volume, edges(case.n))
        .map_err(|e| TestCaseError::fail(e.to_string()))?;
    let reference = Reference::new(AmanatidesWoo, intersector)
        .render(&case.scene.volume, &iso, &case.camera, &NoProgress)
        .map_err(|e| TestCaseError::fail(e.to_string()))?;
    let off = cell(case, &tree, &iso, intersector, Optimisations::NONE)?;
    let on = cell(case, &tree, &iso, intersector, ALL)?;
    let some = cell(case, &tree, &iso, intersector, case.some)?;
    let paper = cell(case, &tree, &iso, intersector, PAPER)?;
    let paper_no_holes = cell(case, &tree, &iso, intersector, PAPER_NO_HOLES)?;
    if let Some(d) = difference(&reference.hits, &off.hits) {
        return Err(TestCaseError::fail(format!("all off vs reference: {d}")));
    }
    if let Some(d) = difference(&off.hits, &on.hits) {
        return Err(TestCaseError::fail(format!("all off vs all on: {d}")));
    }
    if let Some(d) = difference(&off.hits, &some.hits) {
        return Err(TestCaseError::fail(format!(
            "all off vs {:?}: {d}",
            case.some
        )));
    }
    let mut t = tally.lock().unwrap_or_else(|e| e.into_inner());
    t.cases += 1;
    t.with_hits += usize::from(reference.stats.pixels_hit > 0);
    t.dropped += on.stats.est_dropped;
    t.verified += on.stats.pixels_verified;
    t.est_boxes += on.stats.est_boxes;
    t.rays_off += off.stats.rays;
    t.rays_on += on.stats.rays;
    t.paper_holes_recovered += paper.stats.holes_recovered;
    t.paper_no_holes_unrecovered += reference
        .hits
        .pixels()
        .iter()
        .zip(paper_no_holes.hits.pixels())
        .filter(|(r, p)| r.is_some() && p.is_none())
        .count() as u64;
    if let Some(d) = difference(&reference.hits, &paper.hits) {
        t.paper_failures += 1;
        for (r, p) in reference.hits.pixels().iter().zip(paper.hits.pixels()) {
            match (r, p) {
                (Some(_), None) => t.paper_unrecovered += 1,
                // A farther surface: the pixel hit, but behind the first hit.
                (Some(r), Some(p)) if p.t > r.t * (1.0 + 1e-4) + 1e-4 => t.paper_wrong_surface += 1,
                _ => {}
            }
        }
        t.first_paper_failure
            .get_or_insert_with(|| format!("{}: {d}", case.scene.name));
    }
    Ok(())
}

#[test]
fn early_termination_with_hole_recovery_gives_the_unoptimised_image() {
    let config = crate::first_cell_config(5000);
    let cases = config.cases;
    let tally = Mutex::new(Tally::default());
    let mut runner = TestRunner::new(config);
    runner
        .run(&case(), |case| match case.method {
            Method::Fast(k) => check(&case, Fast::new(k), &tally),
            Method::Exact => check(&case, Exact, &tally),
        })
        .unwrap_or_else(|e| panic!("{e}"));
    let t = tally.into_inner().unwrap_or_else(|e| e.into_inner());
    eprintln!("{t:#?}");
    assert_eq!(t.cases, cases as usize);
    assert!(t.with_hits > t.cases / 2, "{} cases with hits", t.with_hits);
    // The rule did work: it dropped pixels and saved local rays.
    assert!(t.dropped > 10_000 && t.rays_on < t.rays_off, "{t:?}");
    // And the paper's rule, on the same cases, did not always give the right image: its
    // recovery fills blank runs (fewer pixels left blank than without it), but some pixels
    // stay blank and, as NOTES.md predicts, some show a farther surface, which no blank-run
    // test can see.
    assert!(t.paper_failures > 0, "the paper's rule never failed: {t:?}");
    assert!(
        t.paper_holes_recovered > 0 && t.paper_unrecovered < t.paper_no_holes_unrecovered,
        "the paper's recovery recovered nothing: {t:?}"
    );
    assert!(
        t.paper_wrong_surface > 0,
        "the paper's rule never showed a farther surface: {t:?}"
    );
}
