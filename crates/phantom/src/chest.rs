//! The demo chest CT.
//!
//! World space is LPS millimetres with the origin at the volume's centre: +x the patient's
//! left, +y posterior, +z superior. Shapes are signed distances (negative inside) blended
//! over a partial-volume width of about a voxel, painted in anatomical order, slice by slice
//! in parallel.

use crate::rng::mix;
use firsthit_core::{
    Volume,
    glam::{DVec3, Vec3},
};
use rayon::prelude::*;

/// Voxels per axis of [`chest`].
pub const CHEST_DIMS: [usize; 3] = [512, 512, 266];
/// Millimetres between voxel centres of [`chest`].
pub const CHEST_SPACING: [f64; 3] = [0.7, 0.7, 1.0];

/// Where the interesting anatomy of [`chest`] is, for placing cameras (world mm, LPS).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChestLayout {
    /// The descending aorta's centre line runs along z through this (x, y).
    pub descending_aorta: [f64; 2],
    /// Its lumen radius.
    pub aorta_radius: f64,
    /// The stent covers these z.
    pub stent_z: [f64; 2],
    /// An eye inside the stented aorta, for virtual angioscopy.
    pub angioscopy_eye: DVec3,
    /// Where that eye looks (down the vessel).
    pub angioscopy_look_at: DVec3,
    /// Image up for that view (anterior).
    pub angioscopy_up: DVec3,
    /// Thresholds for that view: the vessel wall (blood above, wall below) and the stent.
    pub angioscopy_iso: [f32; 2],
}

const AORTA_XY: [f32; 2] = [30.0, 38.0];
const AORTA_R: f32 = 12.0;
const STENT_Z: [f32; 2] = [-40.0, 40.0];

/// The layout of [`chest`].
pub fn chest_layout() -> ChestLayout {
    let (x, y) = (f64::from(AORTA_XY[0]), f64::from(AORTA_XY[1]));
    ChestLayout {
        descending_aorta: [x, y],
        aorta_radius: f64::from(AORTA_R),
        stent_z: [f64::from(STENT_Z[0]), f64::from(STENT_Z[1])],
        angioscopy_eye: DVec3::new(x - 1.5, y + 1.5, 36.0),
        angioscopy_look_at: DVec3::new(x + 2.0, y - 1.5, 0.0),
        angioscopy_up: DVec3::new(0.0, -1.0, 0.0),
        angioscopy_iso: [150.0, 1100.0],
    }
}

// Hounsfield units of the tissues.
const AIR: f32 = -1000.0;
const SKIN: f32 = 30.0;
const FAT: f32 = -100.0;
const MUSCLE: f32 = 45.0;
const MEDIASTINUM: f32 = -70.0;
const ABDOMEN: f32 = 55.0;
const LUNG: f32 = -850.0;
const HEART: f32 = 45.0;
const VESSEL_WALL: f32 = 45.0;
const BLOOD_CONTRAST: f32 = 300.0;
const LUNG_VESSEL: f32 = 40.0;
const CORTICAL: f32 = 850.0;
const CANCELLOUS: f32 = 230.0;
const DISC: f32 = 85.0;
const CSF: f32 = 15.0;
const CARTILAGE: f32 = 120.0;
/// What a strut adds on top of its surroundings (so about 2300 HU in blood).
const STRUT_AMPLITUDE: f32 = 2000.0;
const NOISE_HU: f32 = 30.0;

/// Partial-volume width of edges, mm.
const EDGE: f32 = 0.7;

/// Coverage of a point at signed distance `sd` (negative inside) by a shape.
#[inline(always)]
fn cover(sd: f32) -> f32 {
    (0.5 - sd / EDGE).clamp(0.0, 1.0)
}

#[inline(always)]
fn blend(v: &mut f32, value: f32, sd: f32) {
    let a = cover(sd);
    if a > 0.0 {
        *v += (value - *v) * a;
    }
}

/// First-order signed distance to the ellipse (x/a)^2 + (y/b)^2 = 1, negative inside.
#[inline(always)]
fn ellipse_sd(x: f32, y: f32, a: f32, b: f32) -> f32 {
    let f = (x / a).powi(2) + (y / b).powi(2) - 1.0;
    let g = 2.0 * ((x / (a * a)).powi(2) + (y / (b * b)).powi(2)).sqrt();
    f / g.max(1e-6)
}

#[inline(always)]
fn ellipsoid_sd(p: Vec3, c: Vec3, r: Vec3) -> f32 {
    let q = p - c;
    let f = (q / r).length_squared() - 1.0;
    let g = 2.0 * (q / (r * r)).length();
    f / g.max(1e-6)
}

/// A capsule (a segment with a radius) of constant value, blended in with a soft edge.
#[derive(Debug, Clone, Copy)]
struct Capsule {
    a: Vec3,
    b: Vec3,
    radius: f32,
    value: f32,
}

impl Capsule {
    fn new(a: Vec3, b: Vec3, radius: f32, value: f32) -> Self {
        Capsule {
            a,
            b,
            radius,
            value,
        }
    }

    #[inline(always)]
    fn sd(&self, p: Vec3) -> f32 {
        let ab = self.b - self.a;
        let t = ((p - self.a).dot(ab) / ab.length_squared().max(1e-12)).clamp(0.0, 1.0);
        (p - (self.a + ab * t)).length() - self.radius
    }

    fn bounds(&self) -> (Vec3, Vec3) {
        let pad = Vec3::splat(self.radius + EDGE);
        (self.a.min(self.b) - pad, self.a.max(self.b) + pad)
    }
}

/// Grid geometry of the phantom.
#[derive(Clone, Copy)]
struct Grid {
    dims: [usize; 3],
    spacing: Vec3,
    origin: Vec3,
}

impl Grid {
    fn world(&self, i: usize, j: usize, k: usize) -> Vec3 {
        self.origin + self.spacing * Vec3::new(i as f32, j as f32, k as f32)
    }
    /// Index range along `axis` of world interval `[lo, hi]`, clamped to the grid.
    fn range(&self, axis: usize, lo: f32, hi: f32) -> std::ops::Range<usize> {
        let f = |w: f32| (w - self.origin[axis]) / self.spacing[axis];
        let a = f(lo).ceil().max(0.0) as usize;
        let b = (f(hi).floor() + 1.0).clamp(0.0, self.dims[axis] as f32) as usize;
        a.min(b)..b
    }
}

/// Builds the demo chest CT (about 140 MB; 1.7 to 1.9 s on one core of a 2-core AMD EPYC, 0.9
/// to 1.1 s on both, release build).
pub fn chest() -> Volume<i16> {
    let [nx, ny, nz] = CHEST_DIMS;
    let spacing = DVec3::from(CHEST_SPACING);
    let centre = DVec3::new((nx - 1) as f64, (ny - 1) as f64, (nz - 1) as f64) * 0.5;
    let origin = -centre * spacing;
    let grid = Grid {
        dims: CHEST_DIMS,
        spacing: spacing.as_vec3(),
        origin: origin.as_vec3(),
    };

    let capsules = anatomy_capsules();
    // Bucket capsules by the slices they touch, keeping painting order within a slice.
    let mut buckets: Vec<Vec<u32>> = vec![Vec::new(); nz];
    for (n, c) in capsules.iter().enumerate() {
        let (lo, hi) = c.bounds();
        for k in grid.range(2, lo.z, hi.z) {
            buckets[k].push(n as u32);
        }
    }

    let mut data = vec![0i16; nx * ny * nz];
    data.par_chunks_mut(nx * ny)
        .enumerate()
        .for_each(|(k, slice)| {
            let mut v = vec![0f32; nx * ny];
            base_slice(&grid, k, &mut v);
            for &n in &buckets[k] {
                paint_capsule(&grid, k, &capsules[n as usize], &mut v);
            }
            stent_slice(&grid, k, &mut v);
            for (n, (out, &val)) in slice.iter_mut().zip(&v).enumerate() {
                let h = mix(((k * nx * ny + n) as u64) ^ 0x5EED_CAFE_F00D);
                let u1 = (h & 0xFFFF) as f32 / 65535.0;
                let u2 = ((h >> 16) & 0xFFFF) as f32 / 65535.0;
                let noisy = val + (u1 + u2 - 1.0) * NOISE_HU;
                *out = to_hu(noisy);
            }
        });
    #[allow(clippy::expect_used)] // fixed, valid dimensions and spacing
    Volume::with_spacing(CHEST_DIMS, data, spacing, origin)
        .expect("the phantom's geometry is valid")
}

/// `x.round().clamp(-1024.0, 3071.0) as i16` (halves away from zero, NaN to 0), by an integer
/// cast: without SSE4.1, the baseline x86-64 has no rounding instruction and `round` is a
/// library call, an eighth of the phantom's instructions.
#[inline(always)]
fn to_hu(x: f32) -> i16 {
    let x = x.clamp(-1024.0, 3071.0);
    // Truncated towards zero (NaN to 0); the fraction is exact, |x| being far below 2^23.
    let t = x as i32;
    let frac = x - t as f32;
    (t + i32::from(frac >= 0.5) - i32::from(frac <= -0.5)) as i16
}

/// Tissue layers that are cheap closed forms per voxel: body, lungs, heart, spine, abdomen.
fn base_slice(grid: &Grid, k: usize, v: &mut [f32]) {
    let [nx, ny, _] = grid.dims;
    for j in 0..ny {
        for i in 0..nx {
            let p = grid.world(i, j, k);
            v[i + nx * j] = base_value(p);
        }
    }
}

#[inline]
fn base_value(p: Vec3) -> f32 {
    let (x, y, z) = (p.x, p.y, p.z);
    let body = ellipse_sd(x, y - 10.0, 165.0, 115.0);
    let mut v = AIR;
    if body > EDGE {
        return v;
    }
    blend(&mut v, SKIN, body);
    blend(&mut v, FAT, body + 2.0);
    blend(&mut v, MUSCLE, body + 14.0);
    let cavity = ellipse_sd(x, y - 12.0, 134.0, 88.0);
    if cavity < EDGE {
        // The diaphragm: a dome, highest on the right, splitting thorax from abdomen.
        let dome = -88.0 + 34.0 * (1.0 - (x / 130.0).powi(2) - ((y - 10.0) / 90.0).powi(2))
            - 6.0 * (x / 130.0);
        let below = dome - z; // > 0 below the diaphragm
        let inner = if below > 0.0 { ABDOMEN } else { MEDIASTINUM };
        blend(&mut v, inner, cavity);
        for (cx, ax) in [(-68.0f32, 58.0f32), (70.0, 55.0)] {
            let lung =
                ellipsoid_sd(p, Vec3::new(cx, 18.0, 20.0), Vec3::new(ax, 72.0, 170.0)).max(below);
            blend(&mut v, LUNG, lung);
        }
        let heart = ellipsoid_sd(
            p,
            Vec3::new(18.0, -28.0, -55.0),
            Vec3::new(62.0, 48.0, 52.0),
        );
        blend(&mut v, HEART, heart);
    }
    spine_value(&mut v, x, y, z);
    v
}

/// Vertebral bodies with discs, end plates and a cortical shell; the neural arch around the
/// spinal canal.
#[inline]
fn spine_value(v: &mut f32, x: f32, y: f32, z: f32) {
    let body = ellipse_sd(x, y - 62.0, 21.0, 17.0);
    let canal_r = (x * x + (y - 90.0).powi(2)).sqrt();
    if body > 2.0 && canal_r > 14.0 {
        return;
    }
    let phase = (z + 280.0).rem_euclid(28.0);
    let disc = phase < 5.0;
    if disc {
        blend(v, DISC, body);
    } else {
        blend(v, CORTICAL, body);
        let plate = (phase - 5.0).min(28.0 - phase);
        let inner = body + 1.6;
        blend(v, CANCELLOUS, inner.max(1.3 - plate));
        // The neural arch: a bony ring around the canal, present at vertebra levels.
        blend(v, CORTICAL * 0.75, canal_r - 12.5);
    }
    blend(v, CSF, canal_r - 8.0);
}

fn paint_capsule(grid: &Grid, k: usize, c: &Capsule, v: &mut [f32]) {
    let nx = grid.dims[0];
    let (lo, hi) = c.bounds();
    let is = grid.range(0, lo.x, hi.x);
    for j in grid.range(1, lo.y, hi.y) {
        for i in is.clone() {
            let p = grid.world(i, j, k);
            blend(&mut v[i + nx * j], c.value, c.sd(p));
        }
    }
}

/// A polyline as capsules.
fn tube(out: &mut Vec<Capsule>, pts: &[Vec3], radius: f32, value: f32) {
    for w in pts.windows(2) {
        out.push(Capsule::new(w[0], w[1], radius, value));
    }
}

fn anatomy_capsules() -> Vec<Capsule> {
    let mut out = Vec::new();
    lung_vessels(&mut out);
    aorta(&mut out);
    ribs(&mut out);
    sternum_and_processes(&mut out);
    out
}

/// A branching vessel tree from each hilum, confined to the lungs.
fn lung_vessels(out: &mut Vec<Capsule>) {
    let mut rng = crate::SplitMix64(0x1A2B_3C4D);
    let in_lung = |p: Vec3| {
        [(-68.0f32, 58.0f32), (70.0, 55.0)].iter().any(|&(cx, ax)| {
            ellipsoid_sd(p, Vec3::new(cx, 18.0, 20.0), Vec3::new(ax, 72.0, 170.0)) < -4.0
        }) && p.z > -60.0
    };
    for side in [-1.0f32, 1.0] {
        let hilum = Vec3::new(side * 48.0, 12.0, 15.0);
        let mut stack = Vec::new();
        for n in 0..6 {
            let ang = n as f32 * 1.05;
            let dir = Vec3::new(side * 0.8, ang.cos() * 0.6, ang.sin() * 0.9).normalize();
            stack.push((hilum, dir, 3.2f32, 0u32));
        }
        while let Some((start, dir, radius, depth)) = stack.pop() {
            let length = 34.0 * 0.78f32.powi(depth as i32);
            let end = start + dir * length;
            if !in_lung(end) {
                continue;
            }
            out.push(Capsule::new(start, end, radius, LUNG_VESSEL));
            if depth < 6 {
                for _ in 0..2 {
                    let jitter = Vec3::new(
                        rng.range(-0.7, 0.7) as f32,
                        rng.range(-0.7, 0.7) as f32,
                        rng.range(-0.7, 0.7) as f32,
                    );
                    let d = (dir + jitter).normalize();
                    stack.push((end, d, (radius * 0.72).max(0.45), depth + 1));
                }
            }
        }
    }
}

/// Catmull-Rom samples through control points.
fn spline(ctrl: &[Vec3], per_segment: usize) -> Vec<Vec3> {
    let mut pts = Vec::new();
    for s in 0..ctrl.len() - 1 {
        let p0 = ctrl[s.saturating_sub(1)];
        let (p1, p2) = (ctrl[s], ctrl[s + 1]);
        let p3 = ctrl[(s + 2).min(ctrl.len() - 1)];
        for n in 0..per_segment {
            let t = n as f32 / per_segment as f32;
            let t2 = t * t;
            let t3 = t2 * t;
            pts.push(
                0.5 * (2.0 * p1
                    + (p2 - p0) * t
                    + (2.0 * p0 - 5.0 * p1 + 4.0 * p2 - p3) * t2
                    + (3.0 * p1 - p0 - 3.0 * p2 + p3) * t3),
            );
        }
    }
    pts.push(ctrl[ctrl.len() - 1]);
    pts
}

/// Ascending aorta out of the heart, the arch, and the straight descending aorta; wall first,
/// then the contrast-filled lumen, so joints between segments stay open.
fn aorta(out: &mut Vec<Capsule>) {
    let [ax, ay] = AORTA_XY;
    let ctrl = [
        Vec3::new(6.0, -32.0, -30.0),
        Vec3::new(6.0, -24.0, 55.0),
        Vec3::new(10.0, -12.0, 84.0),
        Vec3::new(20.0, 10.0, 96.0),
        Vec3::new(28.0, 28.0, 88.0),
        Vec3::new(ax, ay, 66.0),
        Vec3::new(ax, ay, 50.0),
    ];
    let mut path = spline(&ctrl, 10);
    path.push(Vec3::new(ax, ay, -150.0));
    // Radius tapers from 14 mm (ascending) to AORTA_R (descending).
    let n = path.len();
    let radius = |s: usize| {
        if s + 2 >= n {
            AORTA_R
        } else {
            14.0 - (14.0 - AORTA_R) * s as f32 / (n - 2) as f32
        }
    };
    for pass in 0..2 {
        for s in 0..n - 1 {
            let r = radius(s);
            let (r, value) = if pass == 0 {
                (r + 1.8, VESSEL_WALL)
            } else {
                (r, BLOOD_CONTRAST)
            };
            out.push(Capsule::new(path[s], path[s + 1], r, value));
        }
    }
}

/// Ten pairs of ribs: cortical tube, marrow inside, costal cartilage to the sternum.
fn ribs(out: &mut Vec<Capsule>) {
    let (a, b, cy) = (144.0f32, 96.0f32, 12.0f32);
    let (phi0, phi1) = (1.22f32, -1.18f32);
    for r in 0..10 {
        let z0 = 122.0 - 26.0 * r as f32;
        for side in [-1.0f32, 1.0] {
            let mut pts = vec![Vec3::new(side * 16.0, 80.0, z0 + 2.0)];
            for n in 0..=36 {
                let u = n as f32 / 36.0;
                let phi = phi0 + (phi1 - phi0) * u;
                let z = z0 + 4.0 * (1.0 - u) * u - 38.0 * u.powf(1.3);
                pts.push(Vec3::new(side * a * phi.cos(), cy + b * phi.sin(), z));
            }
            let end = pts[pts.len() - 1];
            tube(out, &pts, 4.6, CORTICAL);
            tube(out, &pts, 2.6, CANCELLOUS);
            let sternum_edge = Vec3::new(side * 13.0, -90.0, (end.z + 18.0).min(100.0));
            if sternum_edge.z > -75.0 {
                out.push(Capsule::new(end, sternum_edge, 3.8, CARTILAGE));
            }
        }
    }
}

fn sternum_and_processes(out: &mut Vec<Capsule>) {
    for side in [-1.0f32, 1.0] {
        let (a, b) = (
            Vec3::new(side * 5.0, -92.0, -45.0),
            Vec3::new(side * 5.0, -92.0, 104.0),
        );
        out.push(Capsule::new(a, b, 6.0, CORTICAL * 0.85));
        out.push(Capsule::new(a, b, 4.0, CANCELLOUS));
    }
    // Spinous and transverse processes at each vertebra's mid-height.
    let mut zc = -280.0 + 16.5;
    while zc < 160.0 {
        if zc > -150.0 {
            out.push(Capsule::new(
                Vec3::new(0.0, 101.0, zc),
                Vec3::new(0.0, 126.0, zc - 12.0),
                4.2,
                CORTICAL * 0.8,
            ));
            for side in [-1.0f32, 1.0] {
                out.push(Capsule::new(
                    Vec3::new(side * 9.0, 86.0, zc),
                    Vec3::new(side * 31.0, 83.0, zc + 2.0),
                    3.8,
                    CORTICAL * 0.8,
                ));
            }
        }
        zc += 28.0;
    }
}

/// The braided stent: two families of helical wires (opposite hands) on a cylinder at the
/// lumen wall, closed by thinner zig-zag rings at both ends. Struts are Gaussian tubes added
/// to whatever surrounds them (blood, wall): sigma 0.40 mm for the braid and 0.22 mm for the
/// rings, so the rings' iso-1100 tubes are thinner than a 0.7 mm voxel and break up.
fn stent_slice(grid: &Grid, k: usize, v: &mut [f32]) {
    const WIRES: f32 = 6.0;
    const PITCH: f32 = 36.0;
    const SIGMA_BRAID: f32 = 0.40;
    const SIGMA_RING: f32 = 0.22;
    const RING_AMPLITUDE: f32 = 2.5;
    let z = grid.world(0, 0, k).z;
    let (z0, z1) = (STENT_Z[0], STENT_Z[1]);
    if z < z0 - 4.0 || z > z1 + 4.0 {
        return;
    }
    let [ax, ay] = AORTA_XY;
    // Just inside the lumen's edge, pressed against the wall.
    let radius = AORTA_R - 0.4;
    let reach = 2.0f32;
    let nx = grid.dims[0];
    let tau = std::f32::consts::TAU;
    let spacing = tau / WIRES;
    // Unrolled, a helix is a line of slope ds/dz = 2 pi R / P: perpendicular distance factor.
    let slant = 1.0 / (1.0 + (tau * radius / PITCH).powi(2)).sqrt();
    let ring_slope = 2.0 * RING_AMPLITUDE * 2.0 / (radius * spacing);
    let ring_slant = 1.0 / (1.0 + ring_slope * ring_slope).sqrt();
    let is = grid.range(0, ax - radius - reach, ax + radius + reach);
    for j in grid.range(1, ay - radius - reach, ay + radius + reach) {
        for i in is.clone() {
            let p = grid.world(i, j, k);
            let (dx, dy) = (p.x - ax, p.y - ay);
            let r = (dx * dx + dy * dy).sqrt();
            let dr = r - radius;
            if dr.abs() > reach {
                continue;
            }
            let theta = dy.atan2(dx);
            let mut best = 0.0f32;
            if z >= z0 && z <= z1 {
                for hand in [-1.0f32, 1.0] {
                    let phase = theta - hand * tau * (z - z0) / PITCH;
                    let d_theta = phase - (phase / spacing).round() * spacing;
                    let d = (d_theta * radius * slant).hypot(dr);
                    best = best.max((-d * d / (2.0 * SIGMA_BRAID * SIGMA_BRAID)).exp());
                }
            }
            for zr in [z0, z1] {
                // Zig-zag: a triangle wave in z with one apex per wire.
                let u = (theta / spacing).rem_euclid(1.0);
                let tri = (2.0 * u - 1.0).abs() * 2.0 - 1.0;
                let dz = (z - (zr + RING_AMPLITUDE * tri)) * ring_slant;
                let d = dz.hypot(dr);
                best = best.max((-d * d / (2.0 * SIGMA_RING * SIGMA_RING)).exp());
            }
            v[i + nx * j] += STRUT_AMPLITUDE * best;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn to_hu_rounds_as_round_does() {
        let want = |x: f32| x.round().clamp(-1024.0, 3071.0) as i16;
        // Every 1/1024 over the range and beyond, and each side of every half.
        let grid = (-1_200 * 1024..=3_200 * 1024).map(|i| i as f32 / 1024.0);
        let halves = (-2_400..=6_400).flat_map(|i| {
            let h = i as f32 / 2.0;
            [h.next_down(), h, h.next_up()]
        });
        for x in grid.chain(halves) {
            assert_eq!(to_hu(x), want(x), "{x}");
        }
        for x in [
            f32::NAN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            1e30,
            -1e30,
            -0.0,
        ] {
            assert_eq!(to_hu(x), want(x), "{x}");
        }
    }
}
