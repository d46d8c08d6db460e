//! Timing a stage of one's own against firsthit's, once `firsthit-verify` has said its image
//! is right: the cell-based renderer with the bounding-rectangle rasteriser of
//! `tests/stages` against the same renderer with firsthit's `Hull`, on the demo chest
//! phantom's angioscopy frame, a 10-frame fly-through from it and the view from outside at
//! 450 HU; 512x512, one thread, the two renderers interleaved, median of 3.
//!
//!     cargo bench -p firsthit-verify --bench swapped_stage
//!
//! `firsthit bench` knows firsthit's stages only; `firsthit_pipeline::experiments::versus`
//! times any two renderers. A benchmark, not a test: it asserts nothing.

use firsthit_core::{Camera, IsoSet, glam::DVec3};
use firsthit_intersect::Fast;
use firsthit_octree::{DEFAULT_MACRO_CELL, MinMaxOctree, edges_for_spacing};
use firsthit_pipeline::experiments::{front_view, versus, versus_text};
use firsthit_pipeline::{CellBased, Optimisations};
use firsthit_raster::Hull;
use firsthit_traversal::AmanatidesWoo;

#[allow(dead_code)] // the walk that stops early is the tests' only
#[path = "../tests/stages/mod.rs"]
mod stages;

fn main() {
    let _ = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build_global();
    let layout = firsthit_phantom::chest_layout();
    let volume = firsthit_phantom::chest();
    let edges = edges_for_spacing(DEFAULT_MACRO_CELL, volume.spacing().to_array());
    let tree = match MinMaxOctree::build_with_edges(&volume, edges) {
        Ok(t) => t,
        Err(e) => {
            eprintln!("swapped_stage: {e}");
            return;
        }
    };
    // The two renderers differ in the rasteriser only.
    let ours = CellBased {
        macro_cells: &tree,
        raster: stages::Rectangle,
        walk: AmanatidesWoo,
        intersector: Fast::default(),
        trim: true,
        opt: Optimisations::default(),
    };
    let theirs = CellBased {
        macro_cells: &tree,
        raster: Hull,
        walk: AmanatidesWoo,
        intersector: Fast::default(),
        trim: true,
        opt: Optimisations::default(),
    };
    let (w, h) = (512, 512);
    let inside = |i: u32| {
        let dir = layout.angioscopy_look_at - layout.angioscopy_eye;
        let e = layout.angioscopy_eye - DVec3::Z * (4.0 * f64::from(i));
        Camera::new(e, e + dir, layout.angioscopy_up, 90.0, w, h)
    };
    let run = || -> Result<(), Box<dyn std::error::Error>> {
        let names = ["rectangle", "hull"];
        println!("a swapped rasteriser: demo chest phantom, 512x512, 1 thread, median of 3\n");
        let iso = IsoSet::new(&layout.angioscopy_iso)?;
        println!("the angioscopy frame");
        print!(
            "{}",
            versus_text(
                names,
                &versus(&ours, &theirs, &volume, &iso, &[inside(0)?], 3)?
            )
        );
        let path = (0..10).map(inside).collect::<Result<Vec<_>, _>>()?;
        println!("\na fly-through, 10 frames, 4 mm apart");
        print!(
            "{}",
            versus_text(names, &versus(&ours, &theirs, &volume, &iso, &path, 3)?)
        );
        let any = firsthit_core::AnyVolume::from(volume.clone());
        let outside = front_view(&any, 30.0, DVec3::Z, w, h)?;
        println!("\nfrom outside, 450 HU");
        let iso = IsoSet::new(&[450.0])?;
        print!(
            "{}",
            versus_text(
                names,
                &versus(&ours, &theirs, &volume, &iso, &[outside], 3)?
            )
        );
        Ok(())
    };
    if let Err(e) = run() {
        eprintln!("swapped_stage: {e}");
    }
}
