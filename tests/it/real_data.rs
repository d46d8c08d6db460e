//! Real volumes fetched by `scripts/fetch-data.py` (see shared/data/SOURCES.md). The data is
//! part of the test set: a missing cache fails these tests with the command that fetches it.

use firsthit_core::{SampleType, glam::DVec3, with_volume};
use firsthit_io::{Options, load};
use std::path::PathBuf;

/// The data cache: `$FIRSTHIT_DATA`, or `.cache/data` in the repository.
fn data(rel: &str) -> PathBuf {
    let root = std::env::var_os("FIRSTHIT_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../.cache/data"));
    let path = root.join(rel);
    assert!(
        path.exists(),
        "{} is missing: run `python3 scripts/fetch-data.py` first",
        path.display()
    );
    path
}

#[test]
fn the_pyradiomics_chest_ct_loads_with_its_geometry_and_hounsfield_units() {
    // SOURCES.md: 512 x 512 x 48, 0.570 x 0.570 x 5 mm, int16 HU -1024..3071; the header's
    // space directions and origin (LPS) are (0.5703125, 0.5703125, 5) and (-146, -325, -777.5).
    let loaded = load(&data("chest-ct/lung1_image.nrrd"), &Options::default())
        .unwrap_or_else(|e| panic!("{e}"));
    let v = &loaded.volume;
    assert_eq!(v.dims(), [512, 512, 48]);
    assert_eq!(v.sample_type(), SampleType::I16);
    let a = v.voxel_to_world();
    let expected = firsthit_core::glam::DMat3::from_diagonal(DVec3::new(0.5703125, 0.5703125, 5.0));
    assert_eq!(a.matrix3, expected);
    assert!(
        a.translation
            .abs_diff_eq(DVec3::new(-146.0, -325.0, -777.5), 1e-9),
        "{}",
        a.translation
    );
    let (lo, hi) = with_volume!(v, vol => vol.value_range());
    assert_eq!((lo, hi), (-1024.0, 3071.0));
    assert_eq!(loaded.info.format, "NRRD (gzip)");
}
