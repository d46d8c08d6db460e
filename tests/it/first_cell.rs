//! The reference renderer against its specification, cell by cell, on hard volumes: thin
//! shells, sub-voxel struts in random directions, a trilinear saddle and white noise.
//!
//! The oracle lists the cells a pixel ray crosses by a slab test of every cell, evaluates
//! the trilinear field in f64 at each cell's entry and exit, and predicts the hit: the first
//! cell whose entry or exit value lies outside the start class. The renderer must hit in that
//! cell, with the predicted threshold, and nowhere when the oracle predicts no hit.
//!
//! The property is `firsthit_verify::renderer::first_hits`; here it runs on the reference and
//! on planted bugs it must reject.

use firsthit_core::{Camera, IsoSet, Sample, Volume};
use firsthit_intersect::{Crossing, Fast, Intersector, Segment};
use firsthit_pipeline::{Reference, Renderer};
use firsthit_traversal::AmanatidesWoo;

fn run<R: Renderer>(r: &R, cases: u32) -> Result<(), String> {
    firsthit_verify::renderer::first_hits(r, cases)
        .map(|_| ())
        .map_err(|e| e.to_string())
}

#[test]
fn reference_hits_the_first_cell_that_leaves_the_start_class() {
    if let Err(e) = run(&Reference::new(AmanatidesWoo, Fast::default()), 1500) {
        panic!("{e}");
    }
}

/// Only looks at the exit value, so a ray that enters a cell already beyond its class (a
/// cap at the border, or a value on a corner) is not stopped there.
struct ExitOnly;
impl Intersector for ExitOnly {
    fn first_crossing(&self, seg: &Segment, iso: &IsoSet, class: u8) -> Option<Crossing> {
        let entry = iso.class(seg.value(0.0));
        if entry != class {
            None
        } else {
            Fast::default().first_crossing(seg, iso, class)
        }
    }
}

/// Believes two thresholds make one class boundary: it tests only the lowest threshold.
struct FirstThresholdOnly;
impl Renderer for FirstThresholdOnly {
    fn render<T: Sample>(
        &self,
        volume: &Volume<T>,
        iso: &IsoSet,
        camera: &Camera,
        progress: &dyn firsthit_pipeline::Progress,
    ) -> Result<firsthit_pipeline::Frame, firsthit_pipeline::RenderError> {
        let lowest = IsoSet::new(&iso.values()[..1]).map_err(|_| {
            firsthit_pipeline::RenderError::NoCells {
                dims: volume.dims(),
            }
        })?;
        Reference::new(AmanatidesWoo, Fast::default()).render(volume, &lowest, camera, progress)
    }
}

#[test]
fn the_first_cell_property_rejects_planted_bugs() {
    // Each fails a case (not an aborted run: too many rejected cameras would be an error too).
    let e = run(&Reference::new(AmanatidesWoo, ExitOnly), 600)
        .expect_err("a renderer ignoring entry values passed");
    assert!(e.starts_with("Test failed:"), "{e}");
    let e =
        run(&FirstThresholdOnly, 600).expect_err("a renderer ignoring the second threshold passed");
    assert!(e.starts_with("Test failed:"), "{e}");
}

/// Found by the first-hit property once its scenes held integer labels with a threshold on
/// their plateaus (a bug in the code): a ray leaving a cell still in its class near an edge
/// of a cell wholly beyond it was taken to cross into that cell, and hit a surface it passes
/// by. The crossing found at the exit is meant for exits a rounding short of a face (2e-7 of
/// a cell in `regression_fuzz_render_differs_3`), but took any exit within `1e-4 (1 + |p|)`
/// of one, far more than rounding; it now takes those within `1e-6 (1 + |p|)`.
#[test]
fn regression_first_hit_ray_passing_beside_a_cell_wholly_beyond() {
    use firsthit_core::glam::DVec3;
    use firsthit_verify::scene::Scene;
    let scene = Scene {
        name: "labels seed 17812181064659292410 count 2".into(),
        volume: firsthit_phantom::analytic::labels([20; 3], 17812181064659292410, 2),
        iso: vec![2.0],
    };
    let eye = DVec3::new(6.567330992590212, 16.17183968924418, 9.456262530573666);
    let forward = DVec3::new(
        0.8039568239837586,
        -0.5946848059121871,
        -0.0018457483935686472,
    );
    let up = DVec3::new(0.07120040168482357, 0.0993365889585098, -0.9925032719815126);
    let camera = Camera::new(eye, eye + forward, up, 90.5990989950879, 10, 10)
        .unwrap_or_else(|e| panic!("{e}"));
    let renderer = Reference::new(AmanatidesWoo, Fast::default());
    firsthit_verify::renderer::check_frame(&renderer, &scene, &camera)
        .unwrap_or_else(|e| panic!("{e}"));
}
