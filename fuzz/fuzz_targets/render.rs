//! Any camera and thresholds over a small random volume: construction either refuses with an
//! error or the reference renderer completes, and the cell-based renderer (any macro-cell
//! size, trimming on or off, sound early termination forced on every box or off, hole
//! recovery, screen regions and early end each on or off) gives exactly its image. Never
//! panics.
#![no_main]

use firsthit_core::{Camera, IsoSet, Volume, glam::DVec3};
use firsthit_intersect::Fast;
use firsthit_octree::MinMaxOctree;
use firsthit_pipeline::{CellBased, Est, NoProgress, Optimisations, Reference, Renderer};
use firsthit_raster::Hull;
use firsthit_traversal::AmanatidesWoo;
use libfuzzer_sys::fuzz_target;

fn f(b: &[u8], i: usize) -> f64 {
    f32::from_le_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]]) as f64
}

fuzz_target!(|data: &[u8]| {
    if data.len() < 13 * 4 + 3 + 8 {
        return;
    }
    let eye = DVec3::new(f(data, 0), f(data, 4), f(data, 8));
    let at = DVec3::new(f(data, 12), f(data, 16), f(data, 20));
    let up = DVec3::new(f(data, 24), f(data, 28), f(data, 32));
    let fov = f(data, 36);
    let iso = [f(data, 40) as f32, f(data, 44) as f32];
    let spacing = DVec3::new(f(data, 48), 1.0, 1.0);
    let dims = [
        2 + data[52] as usize % 6,
        2 + data[53] as usize % 6,
        2 + data[54] as usize % 6,
    ];
    let (w, h) = (1 + data[55] as u32 % 8, 1 + data[56] as u32 % 8);
    let Ok(camera) = Camera::new(eye, at, up, fov, w, h) else {
        return;
    };
    let Ok(iso) = IsoSet::new(&iso[..1 + data[57] as usize % 2]) else {
        return;
    };
    let n = dims[0] * dims[1] * dims[2];
    let samples: Vec<i16> = (0..n)
        .map(|i| i16::from(data[(58 + i) % data.len()]) * 8 - 1000)
        .collect();
    let Ok(volume) = Volume::with_spacing(dims, samples, spacing, DVec3::ZERO) else {
        return;
    };
    let frame =
        Reference::new(AmanatidesWoo, Fast::default()).render(&volume, &iso, &camera, &NoProgress);
    let frame = match frame {
        Ok(frame) => frame,
        // A minute spacing can put a near eye absurdly far out in voxels, and an absurd one
        // is refused outright: fine.
        Err(
            firsthit_pipeline::RenderError::EyeOutOfRange { .. }
            | firsthit_pipeline::RenderError::Spacing { .. },
        ) => {
            return;
        }
        Err(e) => panic!("a volume with cells failed to render: {e}"),
    };
    for hit in frame.hits.pixels().iter().flatten() {
        assert!(hit.t >= 0.0 && !hit.t.is_nan(), "{hit:?}");
        assert!((hit.iso as usize) < iso.len());
    }
    // Macro-cells of n^3 cells, or fewer along z (thick slices).
    let n = 4 + u32::from(data[58] % 13);
    let edges = [n, n, (n >> (data[58] / 13 % 4)).max(1)];
    let tree = MinMaxOctree::build_with_edges(&volume, edges).expect("cells");
    let cell = CellBased {
        macro_cells: &tree,
        raster: Hull,
        walk: AmanatidesWoo,
        intersector: Fast::default(),
        trim: data[59] & 1 == 0,
        opt: Optimisations {
                est: if data[59] & 2 == 0 { Est::Sound } else { Est::Off },
                holes: data[59] & 4 == 0,
                screen_regions: data[59] & 8 == 0,
                early_end: data[59] & 16 == 0,
                bands: u32::from(data[59] >> 5),
                est_every_box: true,
            },
    }
    .render(&volume, &iso, &camera, &NoProgress)
    .expect("the reference rendered it");
    assert!(
        cell.hits == frame.hits,
        "cell-based and reference images differ"
    );
});
