//! Small `f32` fields for tests, each with iso value 0 unless noted.
//!
//! Voxel spacing is 1 mm with the identity affine unless a function says otherwise, so
//! index space and world space coincide and errors read directly in voxels.

use crate::SplitMix64;
use firsthit_core::{
    Volume,
    glam::{DAffine3, DVec3, Vec3},
};

fn build(dims: [usize; 3], affine: DAffine3, f: impl Fn(Vec3) -> f32) -> Volume<f32> {
    let mut data = Vec::with_capacity(dims[0] * dims[1] * dims[2]);
    for k in 0..dims[2] {
        for j in 0..dims[1] {
            for i in 0..dims[0] {
                data.push(f(Vec3::new(i as f32, j as f32, k as f32)));
            }
        }
    }
    #[allow(clippy::expect_used)] // callers pass non-zero dims and an invertible affine
    Volume::new(dims, data, affine).expect("analytic volume geometry is valid")
}

/// The signed distance field `radius - |p - centre|` (positive inside) of a sphere, in
/// index units, sampled at the voxel centres; its 0 iso-surface is close to the sphere.
pub fn sphere(dims: [usize; 3], centre: Vec3, radius: f32) -> Volume<f32> {
    build(dims, DAffine3::IDENTITY, |p| radius - (p - centre).length())
}

/// As [`sphere`], placed in the world by `affine` (anisotropic, oblique, sheared grids).
pub fn sphere_with_affine(
    dims: [usize; 3],
    centre: Vec3,
    radius: f32,
    affine: DAffine3,
) -> Volume<f32> {
    build(dims, affine, |p| radius - (p - centre).length())
}

/// A spherical shell of the given thickness (may be well under a voxel): the field is
/// `1 - ||p - centre| - radius| / (thickness / 2)` clamped at `-1`; iso 0 bounds the shell.
pub fn thin_shell(dims: [usize; 3], centre: Vec3, radius: f32, thickness: f32) -> Volume<f32> {
    let half = thickness * 0.5;
    build(dims, DAffine3::IDENTITY, |p| {
        (1.0 - ((p - centre).length() - radius).abs() / half).max(-1.0)
    })
}

/// `count` straight struts in random directions through the box: the field is
/// `max_i exp(-d_i^2 / (2 sigma^2)) - 0.5`, `d_i` the distance to strut `i`. With `sigma`
/// under a voxel the iso-0 tubes are thinner than a voxel and break up between samples.
pub fn struts(dims: [usize; 3], seed: u64, count: usize, sigma: f32) -> Volume<f32> {
    let mut rng = SplitMix64(seed);
    let size = Vec3::new(dims[0] as f32, dims[1] as f32, dims[2] as f32) - 1.0;
    let lines: Vec<(Vec3, Vec3)> = (0..count)
        .map(|_| {
            let p = Vec3::new(rng.unit() as f32, rng.unit() as f32, rng.unit() as f32) * size;
            let d = Vec3::new(
                rng.range(-1.0, 1.0) as f32,
                rng.range(-1.0, 1.0) as f32,
                rng.range(-1.0, 1.0) as f32,
            );
            (p, d.try_normalize().unwrap_or(Vec3::X))
        })
        .collect();
    build(dims, DAffine3::IDENTITY, |p| {
        let best = lines.iter().fold(0.0f32, |m, &(o, d)| {
            let q = p - o;
            let d2 = (q - d * q.dot(d)).length_squared();
            m.max((-d2 / (2.0 * sigma * sigma)).exp())
        });
        best - 0.5
    })
}

/// A stent-like wire mesh: `wires` helices each way (a diamond pattern) on a cylinder of
/// `radius` around a random axis through the box's centre, Gaussian wires of width `sigma`
/// (under a voxel: thinner than the grid), field `max exp(-d^2 / (2 sigma^2)) - 0.5`.
pub fn wire_mesh(
    dims: [usize; 3],
    seed: u64,
    radius: f32,
    wires: usize,
    sigma: f32,
) -> Volume<f32> {
    let mut rng = SplitMix64(seed);
    let centre = (Vec3::new(dims[0] as f32, dims[1] as f32, dims[2] as f32) - 1.0) * 0.5;
    let axis = Vec3::new(
        rng.range(-1.0, 1.0) as f32,
        rng.range(-1.0, 1.0) as f32,
        rng.range(-1.0, 1.0) as f32,
    )
    .try_normalize()
    .unwrap_or(Vec3::Z);
    let u = axis.any_orthonormal_vector();
    let v = axis.cross(u);
    let pitch = rng.range(2.0, 6.0) as f32 * radius;
    let phase = rng.unit() as f32 * std::f32::consts::TAU;
    let turn = std::f32::consts::TAU / pitch;
    // The perpendicular distance on the cylinder shrinks the angular one by the helix
    // angle's cosine.
    let cos_a = 1.0 / (1.0 + (radius * turn).powi(2)).sqrt();
    let count = wires.max(1);
    build(dims, DAffine3::IDENTITY, |p| {
        let q = p - centre;
        let z = q.dot(axis);
        let (x, y) = (q.dot(u), q.dot(v));
        let r = (x * x + y * y).sqrt();
        let theta = y.atan2(x);
        let mut best = 0.0f32;
        for hand in [1.0f32, -1.0] {
            for k in 0..count {
                let at = phase + hand * turn * z + k as f32 * std::f32::consts::TAU / count as f32;
                let d = (theta - at).rem_euclid(std::f32::consts::TAU);
                let d = d.min(std::f32::consts::TAU - d) * radius * cos_a;
                let d2 = (r - radius).powi(2) + d * d;
                best = best.max((-d2 / (2.0 * sigma * sigma)).exp());
            }
        }
        best - 0.5
    })
}

/// A label volume: `count` random balls and boxes (1 to 6 voxels across) of the labels 1
/// and 2, later ones over earlier ones, on 0; every value a small integer, so a threshold of
/// 1 or 2 equals whole plateaus of samples (as an integer HU threshold does in CT), where the
/// rule that a value on a threshold is in the class above decides every cell.
pub fn labels(dims: [usize; 3], seed: u64, count: usize) -> Volume<f32> {
    let mut rng = SplitMix64(seed);
    let size = Vec3::new(dims[0] as f32, dims[1] as f32, dims[2] as f32) - 1.0;
    let shapes: Vec<(Vec3, f32, bool, f32)> = (0..count)
        .map(|_| {
            let c = Vec3::new(rng.unit() as f32, rng.unit() as f32, rng.unit() as f32) * size;
            let r = rng.range(0.5, 3.0) as f32;
            let ball = rng.unit() < 0.5;
            let label = if rng.unit() < 0.5 { 1.0 } else { 2.0 };
            (c, r, ball, label)
        })
        .collect();
    build(dims, DAffine3::IDENTITY, |p| {
        shapes.iter().fold(0.0, |v, &(c, r, ball, label)| {
            let d = p - c;
            let inside = if ball {
                d.length() <= r
            } else {
                d.abs().max_element() <= r
            };
            if inside { label } else { v }
        })
    })
}

/// The trilinear saddle `(x - cx)(y - cy) + slope (z - cz)`: trilinear interpolation
/// reproduces it exactly, so its iso-surface is known in closed form inside every cell.
pub fn saddle(dims: [usize; 3], centre: Vec3, slope: f32) -> Volume<f32> {
    build(dims, DAffine3::IDENTITY, |p| {
        let q = p - centre;
        q.x * q.y + slope * q.z
    })
}

/// A field of independent uniform noise in `[-1, 1]` per voxel: every cell is a random
/// trilinear patch, the hardest input for a walk-and-intersect loop.
pub fn noise(dims: [usize; 3], seed: u64) -> Volume<f32> {
    let mut rng = SplitMix64(seed);
    let mut data = Vec::with_capacity(dims[0] * dims[1] * dims[2]);
    data.extend((0..dims[0] * dims[1] * dims[2]).map(|_| rng.range(-1.0, 1.0) as f32));
    #[allow(clippy::expect_used)]
    Volume::new(dims, data, DAffine3::IDENTITY).expect("analytic volume geometry is valid")
}

/// The affine of a grid with `spacing` along the world axes, voxel 0 at `origin`.
pub fn scaled(spacing: DVec3, origin: DVec3) -> DAffine3 {
    DAffine3 {
        translation: origin,
        ..DAffine3::from_scale(spacing)
    }
}
