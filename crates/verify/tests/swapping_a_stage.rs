//! What an engineer who swaps in a stage of their own sees: the example of
//! docs/verifying-a-stage.md, run. Two stages written outside the crates that own the traits:
//! a rasteriser that hands out the bounding rectangle of the box's outline (a correct image,
//! more local rays than the contract allows), and a voxel walk that stops one cell early
//! (a wrong image).

#![allow(clippy::unwrap_used, clippy::expect_used)]

use firsthit_octree::MinMaxOctree;
use firsthit_raster::Hull;
use firsthit_traversal::AmanatidesWoo;

mod stages;
use stages::{Rectangle, StopsEarly};

/// The octree, built as the renderer builds it.
fn octree(volume: &firsthit_core::Volume<f32>, edges: [u32; 3]) -> Result<MinMaxOctree, String> {
    MinMaxOctree::build_with_edges(volume, edges).map_err(|e| e.to_string())
}

#[test]
fn a_conservative_raster_keeps_the_image_but_breaks_the_raster_contract() {
    let image = firsthit_verify::image::same_as_reference(octree, Rectangle, AmanatidesWoo, 300)
        .unwrap_or_else(|e| panic!("{e}"));
    assert!(
        image.exercised > 100,
        "{} of 300 cases hit a pixel",
        image.exercised
    );
    let e = firsthit_verify::raster::coverage(&Rectangle, 2000).expect_err("rectangles passed");
    eprintln!("{e}");
    assert_eq!(e.check, "raster::coverage");
    assert!(e.message.contains("no ray within a pixel"), "{e}");
    // The message says how to rerun the case.
    assert!(e.to_string().contains("FIRSTHIT_PROPTEST_SEED="), "{e}");
}

#[test]
fn a_walk_that_stops_early_fails_its_own_check_and_the_image() {
    let e = firsthit_verify::walk::cells(&StopsEarly, 1000).expect_err("the walk passed");
    assert_eq!(e.check, "walk::cells");
    let e = firsthit_verify::image::same_as_reference(octree, Hull, StopsEarly, 1000)
        .expect_err("the image passed");
    assert_eq!(e.check, "image::same_as_reference");
    assert!(
        e.message.contains("pixel") || e.message.contains("boundary steps"),
        "{e}"
    );
}
