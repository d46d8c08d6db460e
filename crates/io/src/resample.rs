//! Resampling a sheared volume (a gantry tilt) onto an orthogonal grid, for readers that
//! refuse a shear: what `firsthit convert --deshear` writes.
//!
//! The new grid keeps the first axis' direction and spacing, turns the second and third
//! into the nearest orthogonal ones (Gram-Schmidt, in that order: for a tilt, the rows stay
//! and the slice axis becomes the slices' normal), spaced by the old axes' components along
//! them (the distance between rows, between slices), and reaches over every old voxel
//! centre. Each new voxel takes the trilinear interpolant of the old voxels at its centre;
//! a voxel beyond the old grid takes the volume's smallest value (outside the scan: air).
//! For a gantry tilt the new slices lie on the old ones, so the interpolation is in-plane
//! only, and a value that varies linearly in space is kept to rounding.

use crate::{Error, Progress};
use firsthit_core::{
    AnyVolume, Sample, Volume,
    glam::{DAffine3, DMat3, DVec3},
    with_volume,
};
use rayon::prelude::*;
use std::path::Path;

/// A resampled grid may hold at most this many times the old grid's voxels: a shear steep
/// enough to need more is refused, not answered with a volume mostly made of padding.
pub const MAX_GROWTH: usize = 4;

/// Coordinates this close to a whole voxel index (in voxels) are taken as on it: the
/// grid's extent and the test for lying inside the old grid are not thrown by rounding.
const ON_GRID: f64 = 1e-6;

/// An orthogonal grid's geometry for a volume's affine: the linear part's orthonormal
/// directions, their spacings, and the new grid's extent in voxels and origin.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Grid {
    /// The orthogonal voxel-to-world affine.
    pub voxel_to_world: DAffine3,
    /// Voxels per axis.
    pub dims: [usize; 3],
}

/// The order in which Gram-Schmidt takes the axes of a `dims` grid with linear part `m`, so
/// that it turns the axis a shear moved, whatever the axes' order in the file: the axis
/// turned is the one whose two others are nearest to orthogonal (for a gantry tilt, the
/// rows and columns), taken last. Where two choices keep an orthogonal pair (a tilt about
/// the row direction leaves the rows orthogonal to both others) the coarser axis is turned
/// (the slices: the values are then interpolated along the finer one, within each slice),
/// and on a tie the later. An axis of one voxel is turned before any other: its direction
/// is free (no two voxels along it to place), so turning it costs nothing.
pub(crate) fn axis_order(m: DMat3, dims: [usize; 3]) -> [usize; 3] {
    let c = [m.x_axis, m.y_axis, m.z_axis];
    let cos = |i: usize, j: usize| (c[i].dot(c[j]) / (c[i].length() * c[j].length())).abs();
    let others = |t: usize| [[1, 2], [0, 2], [0, 1]][t];
    let best_cos = (0..3)
        .filter(|&t| dims[t] == 1 || (0..3).all(|a| dims[a] > 1))
        .map(|t| {
            let [i, j] = others(t);
            cos(i, j)
        })
        .fold(f64::INFINITY, f64::min);
    let turned = (0..3)
        .max_by(|&s, &t| {
            let fit = |t: usize| {
                let [i, j] = others(t);
                cos(i, j) <= best_cos + 1e-9
            };
            (dims[s] == 1)
                .cmp(&(dims[t] == 1))
                .then(fit(s).cmp(&fit(t)))
                .then(c[s].length().total_cmp(&c[t].length()))
                .then(s.cmp(&t))
        })
        .unwrap_or(2);
    let [i, j] = others(turned);
    [i, j, turned]
}

/// The orthonormal directions (in index order) that Gram-Schmidt in `order` makes of the
/// columns of `m`: the first kept, the second made orthogonal to it, the third to both.
/// Each keeps a positive component along its column, so the handedness is `m`'s.
pub(crate) fn orthonormal(m: DMat3, order: [usize; 3]) -> DMat3 {
    let c = [m.x_axis, m.y_axis, m.z_axis];
    let mut u = [DVec3::ZERO; 3];
    for (n, &a) in order.iter().enumerate() {
        let mut v = c[a];
        for &b in &order[..n] {
            v -= u[b] * u[b].dot(c[a]);
        }
        u[a] = v.normalize();
    }
    DMat3::from_cols(u[0], u[1], u[2])
}

/// The orthogonal grid [`deshear`] resamples a `dims` volume placed by `a` onto.
pub fn orthogonal_grid(dims: [usize; 3], a: DAffine3) -> Grid {
    let m = a.matrix3;
    let frame = orthonormal(m, axis_order(m, dims));
    let (u, v, w) = (frame.x_axis, frame.y_axis, frame.z_axis);
    // The spacing along each new axis: the old axis' component along it (the distance
    // between rows, between slices); an axis of one voxel keeps its length.
    let along = |d: DVec3, c: DVec3, n: usize| if n == 1 { c.length() } else { d.dot(c) };
    let spacing = DVec3::new(
        along(u, m.x_axis, dims[0]),
        along(v, m.y_axis, dims[1]),
        along(w, m.z_axis, dims[2]),
    );
    // Every old voxel centre lies within the box of the eight corner centres.
    let (mut lo, mut hi) = (DVec3::INFINITY, DVec3::NEG_INFINITY);
    for corner in 0..8 {
        let far = |axis: usize| {
            if corner >> axis & 1 == 1 {
                (dims[axis] - 1) as f64
            } else {
                0.0
            }
        };
        let at = frame.transpose() * (m * DVec3::new(far(0), far(1), far(2))) / spacing;
        lo = lo.min(at);
        hi = hi.max(at);
    }
    let snap = |x: f64, round: fn(f64) -> f64| {
        if (x - x.round()).abs() <= ON_GRID {
            x.round()
        } else {
            round(x)
        }
    };
    let lo = DVec3::from_array(lo.to_array().map(|x| snap(x, f64::floor)));
    let hi = DVec3::from_array(hi.to_array().map(|x| snap(x, f64::ceil)));
    let linear = DMat3::from_cols(u * spacing.x, v * spacing.y, w * spacing.z);
    let extent = hi - lo;
    Grid {
        voxel_to_world: DAffine3::from_mat3_translation(linear, a.translation + linear * lo),
        dims: extent.to_array().map(|e| e as usize + 1),
    }
}

/// What [`deshear`] made.
#[derive(Debug)]
pub struct Desheared {
    /// The resampled volume, in the old sample type.
    pub volume: AnyVolume,
    /// What was done, for the user: the tilt, the new grid, the padding.
    pub note: String,
}

/// `volume` (from the file `path`, named in errors) resampled onto its [`orthogonal_grid`],
/// in its own sample type (integers rounded). Refused when the new grid would hold more than
/// [`MAX_GROWTH`] times the voxels. `progress` is told of each new slice.
pub fn deshear(
    volume: &AnyVolume,
    path: &Path,
    progress: &dyn Progress,
) -> Result<Desheared, Error> {
    with_volume!(volume, v => deshear_typed(v, path, progress))
}

/// A sample type that interpolated values are stored back into.
trait FromF64: Sample {
    fn from_f64(x: f64) -> Self;
}
impl FromF64 for u8 {
    fn from_f64(x: f64) -> Self {
        x.round().clamp(0.0, 255.0) as u8
    }
}
impl FromF64 for i16 {
    fn from_f64(x: f64) -> Self {
        x.round().clamp(-32768.0, 32767.0) as i16
    }
}
impl FromF64 for u16 {
    fn from_f64(x: f64) -> Self {
        x.round().clamp(0.0, 65535.0) as u16
    }
}
impl FromF64 for f32 {
    fn from_f64(x: f64) -> Self {
        x as f32
    }
}

/// Where an index-space coordinate `x` falls on an axis of `n` voxels: the lower voxel, the
/// upper one and the weight of the upper; `None` beyond the grid. A coordinate within
/// rounding of a voxel lies on it (weight exactly 0 or 1), so that a tilt's new slices read
/// their old slice alone.
fn axis_weight(x: f64, n: usize) -> Option<(usize, usize, f64)> {
    let last = (n - 1) as f64;
    if !(-ON_GRID..=last + ON_GRID).contains(&x) {
        return None;
    }
    if n == 1 {
        return Some((0, 0, 0.0));
    }
    let x = if (x - x.round()).abs() <= ON_GRID {
        x.round()
    } else {
        x
    };
    let x = x.clamp(0.0, last);
    let lower = (x.floor() as usize).min(n - 2);
    Some((lower, lower + 1, x - lower as f64))
}

fn deshear_typed<T: FromF64>(
    v: &Volume<T>,
    path: &Path,
    progress: &dyn Progress,
) -> Result<Desheared, Error>
where
    Volume<T>: Into<AnyVolume>,
{
    let dims = v.dims();
    let grid = orthogonal_grid(dims, v.voxel_to_world());
    let old_count: usize = dims.iter().product();
    let count = grid.dims.iter().try_fold(1usize, |n, &d| n.checked_mul(d));
    let too_many = |count: String| {
        Error::invalid(
            path,
            "affine",
            format!(
                "shears the grid too far to resample: the orthogonal grid over it would hold \
                 {count} voxels ({}x{}x{}), more than {MAX_GROWTH} times the volume's {old_count}",
                grid.dims[0], grid.dims[1], grid.dims[2]
            ),
        )
    };
    let count = match count {
        Some(c) if c <= MAX_GROWTH.saturating_mul(old_count) => c,
        Some(c) => return Err(too_many(c.to_string())),
        None => return Err(too_many("more than 2^64".into())),
    };
    let (min, _) = v.value_range();
    let pad = if min.is_finite() { f64::from(min) } else { 0.0 };
    // New index space to old index space, in f64 throughout.
    let to_old = v.world_to_voxel() * grid.voxel_to_world;
    let samples = v.samples();
    let value = |i: usize, j: usize, k: usize| f64::from(samples[v.index(i, j, k)].to_f32());
    let [nx, ny, nz] = grid.dims;
    progress.begin("resampling", nz as u64);
    let slices: Vec<(Vec<T>, usize)> = (0..nz)
        .into_par_iter()
        .map(|k| {
            let mut out = Vec::with_capacity(nx * ny);
            let mut padded = 0;
            for j in 0..ny {
                for i in 0..nx {
                    let p = to_old.transform_point3(DVec3::new(i as f64, j as f64, k as f64));
                    let at = (
                        axis_weight(p.x, dims[0]),
                        axis_weight(p.y, dims[1]),
                        axis_weight(p.z, dims[2]),
                    );
                    let (Some((x0, x1, tx)), Some((y0, y1, ty)), Some((z0, z1, tz))) = at else {
                        padded += 1;
                        out.push(T::from_f64(pad));
                        continue;
                    };
                    // A neighbour of weight 0 is left out, so that a NaN or an infinity
                    // (masked voxels) reaches only the voxels it weighs in.
                    let lerp = |a: f64, b: f64, t: f64| {
                        if t == 0.0 {
                            a
                        } else if t == 1.0 {
                            b
                        } else {
                            a * (1.0 - t) + b * t
                        }
                    };
                    let plane = |z| {
                        lerp(
                            lerp(value(x0, y0, z), value(x1, y0, z), tx),
                            lerp(value(x0, y1, z), value(x1, y1, z), tx),
                            ty,
                        )
                    };
                    out.push(T::from_f64(lerp(plane(z0), plane(z1), tz)));
                }
            }
            progress.step();
            (out, padded)
        })
        .collect();
    let mut data = Vec::with_capacity(count);
    let mut padded = 0;
    for (slice, p) in slices {
        data.extend(slice);
        padded += p;
    }
    let m = v.voxel_to_world().matrix3;
    let s = grid.voxel_to_world.matrix3;
    let short = |x: f64| firsthit_core::number((x * 1e4).round() / 1e4);
    let spacing = [s.x_axis, s.y_axis, s.z_axis].map(|c| short(c.length()));
    // The axes Gram-Schmidt turned, and by how much (for a tilt, the slice axis k alone).
    let turned: Vec<String> = [
        (m.x_axis, s.x_axis),
        (m.y_axis, s.y_axis),
        (m.z_axis, s.z_axis),
    ]
    .iter()
    .zip(["i", "j", "k"])
    .map(|((old, new), name)| (name, old.angle_between(*new).to_degrees()))
    .filter(|&(_, degrees)| degrees > 1e-3)
    .map(|(name, degrees)| format!("{name} by {} degrees", short(degrees)))
    .collect();
    let note = format!(
        "resampled (trilinear) onto an orthogonal grid of {nx}x{ny}x{nz} voxels at {} mm \
         (index axis {} turned to make it orthogonal); {padded} voxels ({:.1} %) lie \
         beyond the scan and hold its smallest value, {}",
        spacing.join(" x "),
        turned.join(", "),
        100.0 * padded as f64 / count as f64,
        firsthit_core::number(pad),
    );
    let volume = Volume::new(grid.dims, data, grid.voxel_to_world)
        .map_err(|e| Error::invalid(path, "affine", format!("resampled: {e}")))?;
    Ok(Desheared {
        volume: volume.into(),
        note,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A gantry tilt as DICOM gives it: rows along x, columns along y, and slices that step
    /// along z with a shift along y.
    fn tilted(degrees: f64) -> DAffine3 {
        let t = degrees.to_radians();
        DAffine3::from_mat3_translation(
            DMat3::from_cols(
                DVec3::new(0.7, 0.0, 0.0),
                DVec3::new(0.0, 0.7, 0.0),
                DVec3::new(0.0, 1.25 * t.tan(), 1.25),
            ),
            DVec3::new(-100.0, -80.0, 30.0),
        )
    }

    /// A value linear in world position, which the trilinear interpolant keeps exactly.
    fn linear(p: DVec3) -> f64 {
        0.5 * p.x - 0.25 * p.y + 2.0 * p.z + 7.0
    }

    fn volume_of(dims: [usize; 3], a: DAffine3, f: impl Fn(DVec3) -> f64) -> Volume<f32> {
        let mut data = Vec::new();
        for k in 0..dims[2] {
            for j in 0..dims[1] {
                for i in 0..dims[0] {
                    let p = a.transform_point3(DVec3::new(i as f64, j as f64, k as f64));
                    data.push(f(p) as f32);
                }
            }
        }
        Volume::new(dims, data, a).expect("a volume")
    }

    /// The columns of `m` are orthogonal, to rounding.
    fn orthogonal(m: DMat3) -> bool {
        let c = [m.x_axis, m.y_axis, m.z_axis];
        (0..3).all(|i| {
            (i + 1..3).all(|j| c[i].dot(c[j]).abs() <= 1e-12 * c[i].length() * c[j].length())
        })
    }

    #[test]
    fn a_gantry_tilt_keeps_rows_and_slices_and_widens_the_columns() {
        let dims = [20, 16, 12];
        let grid = orthogonal_grid(dims, tilted(15.0));
        let m = grid.voxel_to_world.matrix3;
        assert!(orthogonal(m), "{m:?}");
        assert_eq!(m.x_axis, DVec3::new(0.7, 0.0, 0.0));
        assert!((m.y_axis - DVec3::new(0.0, 0.7, 0.0)).length() < 1e-12);
        assert!((m.z_axis - DVec3::new(0.0, 0.0, 1.25)).length() < 1e-12);
        // The last slice is shifted by 11 * 1.25 tan 15° = 3.684 mm = 5.26 rows along y.
        assert_eq!(grid.dims, [20, 16 + 6, 12]);
    }

    #[test]
    fn the_new_grid_reaches_over_every_old_voxel() {
        for (dims, a) in [
            ([20, 16, 12], tilted(15.0)),
            ([20, 16, 12], tilted(-25.0)),
            (
                [9, 7, 5],
                DAffine3::from_cols_array(&[
                    0.9, 0.1, -0.2, 0.3, 1.1, 0.05, 0.4, -0.3, 2.0, 5.0, -3.0, 1.0,
                ]),
            ),
        ] {
            let grid = orthogonal_grid(dims, a);
            assert!(orthogonal(grid.voxel_to_world.matrix3));
            let to_new = grid.voxel_to_world.inverse() * a;
            for k in 0..dims[2] {
                for j in 0..dims[1] {
                    for i in 0..dims[0] {
                        let p = to_new.transform_point3(DVec3::new(i as f64, j as f64, k as f64));
                        for (x, n) in p.to_array().into_iter().zip(grid.dims) {
                            assert!(
                                (-ON_GRID..=(n - 1) as f64 + ON_GRID).contains(&x),
                                "old voxel {i},{j},{k} at {p} beyond the new {:?}",
                                grid.dims
                            );
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn a_linear_field_is_kept_where_the_scan_reaches_and_padded_beyond() {
        for (dims, a) in [
            ([20, 16, 12], tilted(15.0)),
            ([20, 16, 12], tilted(-30.0)),
            (
                [9, 7, 5],
                DAffine3::from_cols_array(&[
                    0.9, 0.1, -0.2, 0.3, 1.1, 0.05, 0.4, -0.3, 2.0, 5.0, -3.0, 1.0,
                ]),
            ),
        ] {
            let old = volume_of(dims, a, linear);
            let (min, _) = old.value_range();
            let out = deshear(&old.clone().into(), Path::new("t.nii"), &crate::Silent)
                .expect("resamples");
            let AnyVolume::F32(new) = out.volume else {
                panic!("the sample type changed")
            };
            let to_old = old.world_to_voxel() * new.voxel_to_world();
            let [nx, ny, nz] = new.dims();
            let (mut inside, mut beyond) = (0, 0);
            for k in 0..nz {
                for j in 0..ny {
                    for i in 0..nx {
                        let got = new.value(i, j, k);
                        let q = DVec3::new(i as f64, j as f64, k as f64);
                        let p = to_old.transform_point3(q);
                        let within = p
                            .to_array()
                            .into_iter()
                            .zip(dims)
                            .all(|(x, n)| (-ON_GRID..=(n - 1) as f64 + ON_GRID).contains(&x));
                        if within {
                            inside += 1;
                            let want = linear(new.voxel_to_world().transform_point3(q));
                            assert!(
                                (f64::from(got) - want).abs() <= 1e-4 * (1.0 + want.abs()),
                                "voxel {i},{j},{k}: {got} for {want}"
                            );
                        } else {
                            beyond += 1;
                            assert_eq!(got, min, "voxel {i},{j},{k} beyond the scan");
                        }
                    }
                }
            }
            assert!(inside >= dims.iter().product::<usize>() / 2, "{inside}");
            assert!(
                beyond > 0,
                "a sheared grid's box has corners the scan missed"
            );
            assert!(
                out.note.contains(&format!("{beyond} voxels")),
                "{}",
                out.note
            );
        }
    }

    #[test]
    fn a_tilt_moves_values_only_within_their_slice() {
        // Integers, varying across the slices: a tilt's resampling never mixes two slices.
        let dims = [8, 10, 6];
        let a = tilted(20.0);
        let mut data = Vec::new();
        for k in 0..dims[2] {
            data.extend(std::iter::repeat_n(100 * k as i16, dims[0] * dims[1]));
        }
        let old = Volume::new(dims, data, a).expect("a volume");
        let out = deshear(&old.into(), Path::new("t.nii"), &crate::Silent).expect("resamples");
        let AnyVolume::I16(new) = out.volume else {
            panic!("the sample type changed")
        };
        let [nx, ny, nz] = new.dims();
        assert_eq!(nz, dims[2]);
        for k in 0..nz {
            let values: std::collections::BTreeSet<i16> = (0..ny)
                .flat_map(|j| (0..nx).map(move |i| (i, j)))
                .map(|(i, j)| new.samples()[new.index(i, j, k)])
                .collect();
            // The slice's own value, and the padding (the smallest value, 0) beside it.
            let want: std::collections::BTreeSet<i16> = [0, 100 * k as i16].into();
            assert_eq!(values, want, "slice {k}");
        }
        assert!(out.note.contains("20 degrees"), "{}", out.note);
    }

    /// Found by a review (a bug in the code): Gram-Schmidt always turned the third axis, so a
    /// tilted series stored slice axis first was resampled across its slices.
    #[test]
    fn a_tilt_is_found_whatever_the_order_of_the_axes() {
        let t = tilted(20.0).matrix3;
        let a = DAffine3::from_mat3_translation(
            DMat3::from_cols(t.z_axis, t.x_axis, t.y_axis),
            DVec3::ZERO,
        );
        let dims = [6, 8, 10];
        let mut data = Vec::new();
        for _ in 0..dims[2] {
            for _ in 0..dims[1] {
                data.extend((0..dims[0]).map(|i| 100 * i as i16));
            }
        }
        let old = Volume::new(dims, data, a).expect("a volume");
        let out = deshear(&old.into(), Path::new("t.nii"), &crate::Silent).expect("resamples");
        let AnyVolume::I16(new) = out.volume else {
            panic!("the sample type changed")
        };
        let [nx, ny, nz] = new.dims();
        assert_eq!(nx, dims[0], "{}", out.note);
        let m = new.voxel_to_world().matrix3;
        assert!((m.x_axis.length() - 1.25).abs() < 1e-12, "{m:?}");
        for i in 0..nx {
            let values: std::collections::BTreeSet<i16> = (0..nz)
                .flat_map(|k| (0..ny).map(move |j| (j, k)))
                .map(|(j, k)| new.samples()[new.index(i, j, k)])
                .collect();
            let want: std::collections::BTreeSet<i16> = [0, 100 * i as i16].into();
            assert_eq!(values, want, "slice {i}");
        }
        assert!(out.note.contains("axis i by 20 degrees"), "{}", out.note);
    }

    /// Found by a review (a bug in the code): a neighbour of weight 0 still entered the
    /// interpolation, and a NaN there (or an infinity, as inf - inf) made NaNs of voxels it
    /// does not weigh in, across slices too.
    #[test]
    fn a_nan_voxel_reaches_only_the_voxels_it_weighs_in() {
        let dims = [8, 10, 6];
        let a = tilted(20.0);
        let mut old = volume_of(dims, a, linear);
        let at = old.index(3, 4, 2);
        let mut data = old.samples().to_vec();
        data[at] = f32::NAN;
        data[old.index(6, 7, 4)] = f32::INFINITY;
        old = Volume::new(dims, data, a).expect("a volume");
        let out = deshear(&old.into(), Path::new("t.nii"), &crate::Silent).expect("resamples");
        let AnyVolume::F32(new) = out.volume else {
            panic!("the sample type changed")
        };
        let [nx, ny, nz] = new.dims();
        let mut nan = Vec::new();
        let mut inf = Vec::new();
        for k in 0..nz {
            for j in 0..ny {
                for i in 0..nx {
                    let v = new.value(i, j, k);
                    if v.is_nan() {
                        nan.push([i, j, k]);
                    } else if v.is_infinite() {
                        inf.push([i, j, k]);
                    }
                }
            }
        }
        // In-plane along y only (x lies on the old columns): at most two voxels, in slice 2.
        assert!(!nan.is_empty() && nan.len() <= 2, "{nan:?}");
        assert!(nan.iter().all(|p| p[0] == 3 && p[2] == 2), "{nan:?}");
        assert!(!inf.is_empty() && inf.len() <= 2, "{inf:?}");
        assert!(inf.iter().all(|p| p[0] == 6 && p[2] == 4), "{inf:?}");
    }

    /// Found by a review (a bug in the code): an axis of one voxel, whose direction is free,
    /// counted as sheared, and the grid over it was refused as too large.
    #[test]
    fn an_axis_of_one_voxel_is_free() {
        let dims = [20, 1, 20];
        let a = DAffine3::from_mat3_translation(
            DMat3::from_cols(DVec3::X, DVec3::Y, DVec3::new(0.0, 0.4, 1.0)),
            DVec3::ZERO,
        );
        assert_eq!(axis_order(a.matrix3, dims), [0, 2, 1]);
        assert!(!crate::needs_deshear(dims, a));
        let grid = orthogonal_grid(dims, a);
        assert_eq!(grid.dims, dims);
        assert!(orthogonal(grid.voxel_to_world.matrix3));
    }

    #[test]
    fn a_shear_too_steep_is_refused_naming_the_sizes() {
        let a = DAffine3::from_mat3_translation(
            DMat3::from_cols(DVec3::X, DVec3::Y, DVec3::new(0.0, 50.0, 1.0)),
            DVec3::ZERO,
        );
        let old = Volume::new([4, 4, 40], vec![0u8; 640], a).expect("a volume");
        let e = deshear(&old.into(), Path::new("t.nii"), &crate::Silent)
            .expect_err("a steep shear")
            .to_string();
        assert!(
            e.starts_with("t.nii: affine shears the grid too far") && e.contains("4x1954x40"),
            "{e}"
        );
    }
}
