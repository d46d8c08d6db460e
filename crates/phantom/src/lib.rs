//! Deterministic synthetic volumes: the demo chest CT and small analytic fields for tests.
//!
//! * [`chest`] builds a 512 x 512 x 266 `i16` CT in Hounsfield units at 0.7 x 0.7 x 1.0 mm,
//!   like the paper's data set: air, skin, fat, muscle, lungs with a branching vessel tree,
//!   heart, ribs, sternum, spine, a contrast-filled aorta and, in its descending part, a
//!   braided wire-mesh stent whose struts (near 2000 HU) are in places thinner than a voxel.
//!   Everything is built from closed-form shapes with partial-volume edges plus hash noise,
//!   so the same call gives the same voxels on every machine.
//! * [`analytic`] holds small `f32` fields whose iso-surfaces are known in closed form or are
//!   deliberately hard (thin shells, sub-voxel struts, a trilinear saddle), for tests.
//!
//! The crate never reads or writes files.

#![deny(missing_docs)]

pub mod analytic;
mod chest;
mod rng;

pub use chest::{CHEST_DIMS, CHEST_SPACING, ChestLayout, chest, chest_layout};
pub use rng::SplitMix64;
