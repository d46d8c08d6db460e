//! The shared vocabulary of firsthit.
//!
//! Every stage crate (traversal, intersection, the renderers) speaks in these types and in
//! nothing of each other's. This crate owns the conventions that the whole renderer depends
//! on, so they are written down once:
//!
//! * **Spaces.** World space is patient space in millimetres, DICOM LPS (+x towards the
//!   patient's left, +y posterior, +z superior). A [`Volume`] carries a voxel-to-world affine.
//!   Ray casting happens in *voxel index space*: voxel centres sit at integer indices, a *cell*
//!   is the unit cube between 8 neighbouring voxel centres, and the value inside a cell is the
//!   trilinear interpolant of its corners ([`trilinear`]). A ray's parameter `t` is kept in
//!   world millimetres by transforming a unit world direction with the inverse affine, so a
//!   hit's `t` is its distance from the eye in mm in either space.
//! * **Classes.** An [`IsoSet`] of sorted thresholds splits the value range into classes;
//!   a hit is where the interpolated value first leaves the class the ray started in.
//!
//! It never does I/O, never allocates per sample, and never panics on user input: all
//! constructors that take user values return [`Error`].

#![deny(missing_docs)]

mod aabb;
mod camera;
mod error;
mod float;
mod hit;
mod image;
mod iso;
mod ray;
mod sample;
mod volume;

pub use aabb::Aabb;
pub use camera::{Camera, MAX_CAMERA_DISTANCE, MAX_FOV_DEGREES, MAX_IMAGE_SIDE, MAX_PIXELS};
pub use error::Error;
pub use float::{floor_i32, number, xyz};
pub use glam;
pub use hit::Hit;
pub use image::Image;
pub use iso::{Class, ClassBounds, IsoSet};
pub use ray::Ray;
pub use sample::{Sample, SampleType};
pub use volume::{AnyVolume, Volume, affine_problem, affine_rows, trilinear};
