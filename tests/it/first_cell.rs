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
