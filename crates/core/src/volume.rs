use crate::{Aabb, Error, Sample, SampleType};
use glam::{DAffine3, DVec3, Vec3};

/// A scalar volume on a regular grid, in its stored sample type, with a voxel-to-world affine.
///
/// Samples are x-fastest: voxel `(i, j, k)` is at `i + nx * (j + ny * k)`. Voxel centres are
/// the integer index points; the affine maps index space to world millimetres (LPS), so it
/// holds the spacing, the direction cosines, the origin and, for tilted gantries, a shear.
#[derive(Debug, Clone)]
pub struct Volume<T> {
    dims: [usize; 3],
    data: Vec<T>,
    voxel_to_world: DAffine3,
    world_to_voxel: DAffine3,
}

/// The value at local point `p` (each coordinate in `[0, 1]`) of the trilinear interpolant of a
/// cell's corners. Corner `i` sits at `(i & 1, (i >> 1) & 1, (i >> 2) & 1)`.
#[inline(always)]
pub fn trilinear(c: &[f32; 8], p: Vec3) -> f32 {
    let x00 = c[0] + (c[1] - c[0]) * p.x;
    let x10 = c[2] + (c[3] - c[2]) * p.x;
    let x01 = c[4] + (c[5] - c[4]) * p.x;
    let x11 = c[6] + (c[7] - c[6]) * p.x;
    let y0 = x00 + (x10 - x00) * p.y;
    let y1 = x01 + (x11 - x01) * p.y;
    y0 + (y1 - y0) * p.z
}

/// Why `a` cannot place a volume, if it cannot: a value that is not finite, or axes that span
/// no volume (a zero axis, or three that lie in a plane). The test is relative to the axes'
/// lengths, so a grid of tiny voxels is as good as one of large ones.
pub fn affine_problem(a: &DAffine3) -> Option<String> {
    let m = a.matrix3;
    let mut values = m
        .to_cols_array()
        .into_iter()
        .chain(a.translation.to_array());
    if let Some(v) = values.find(|v| !v.is_finite()) {
        return Some(format!("holds {v:?}"));
    }
    let lengths = m.x_axis.length() * m.y_axis.length() * m.z_axis.length();
    let det = m.determinant();
    if !(lengths.is_finite() && det.is_finite()) {
        return Some("has axes too long to work with (their volume overflows f64)".into());
    }
    // Also true for axes of zero length (0 <= 0); every value is finite here.
    if det.abs() <= 1e-9 * lengths {
        return Some("has axes that span no volume (a zero axis, or three in a plane)".into());
    }
    None
}

/// `a` as its three rows `[m0 m1 m2 t]`, for messages.
pub fn affine_rows(a: &DAffine3) -> String {
    let m = a.matrix3;
    let row = |r: usize| {
        format!(
            "[{:?} {:?} {:?} {:?}]",
            m.x_axis[r], m.y_axis[r], m.z_axis[r], a.translation[r]
        )
    };
    format!("{} {} {}", row(0), row(1), row(2))
}

impl<T: Sample> Volume<T> {
    /// A volume of `dims` voxels (each at least 1) holding `data` (x fastest), placed in the
    /// world by the invertible, finite `voxel_to_world` affine.
    pub fn new(dims: [usize; 3], data: Vec<T>, voxel_to_world: DAffine3) -> Result<Self, Error> {
        let err = |field, value| Error::Volume { field, value };
        if dims.contains(&0) {
            return Err(err("dims", format!("{dims:?} has a zero extent")));
        }
        // Voxel indices are handled as i32 and f32 in the walk; keep them exact.
        if dims.iter().any(|&d| d > (1 << 24)) {
            return Err(err("dims", format!("{dims:?} exceeds 2^24 along an axis")));
        }
        let count = dims[0]
            .checked_mul(dims[1])
            .and_then(|n| n.checked_mul(dims[2]))
            .ok_or_else(|| err("dims", format!("{dims:?} overflows")))?;
        if data.len() != count {
            return Err(err(
                "data",
                format!("holds {} samples, dims {dims:?} need {count}", data.len()),
            ));
        }
        if let Some(problem) = affine_problem(&voxel_to_world) {
            return Err(err(
                "affine",
                format!("{} {problem}", affine_rows(&voxel_to_world)),
            ));
        }
        Ok(Volume {
            dims,
            data,
            voxel_to_world,
            world_to_voxel: voxel_to_world.inverse(),
        })
    }

    /// A volume of `dims` voxels with spacing `spacing` (mm) along the world axes and the
    /// centre of voxel `(0, 0, 0)` at `origin`.
    pub fn with_spacing(
        dims: [usize; 3],
        data: Vec<T>,
        spacing: DVec3,
        origin: DVec3,
    ) -> Result<Self, Error> {
        if !spacing.is_finite() || spacing.min_element() <= 0.0 {
            return Err(Error::Volume {
                field: "spacing",
                value: format!("{} is not positive and finite", crate::xyz(spacing)),
            });
        }
        let affine = DAffine3::from_scale(spacing);
        Self::new(
            dims,
            data,
            DAffine3 {
                translation: origin,
                ..affine
            },
        )
    }

    /// The voxels `lo[a]..hi[a]` along each axis `a` (half-open), placed where they lay in
    /// the world: a cut-away view's volume. Each range must lie within the volume and hold a
    /// voxel.
    pub fn crop(&self, lo: [usize; 3], hi: [usize; 3]) -> Result<Volume<T>, Error> {
        if let Some(a) = (0..3).find(|&a| !(lo[a] < hi[a] && hi[a] <= self.dims[a])) {
            return Err(Error::Volume {
                field: "crop",
                value: format!(
                    "{}..{} along axis {} is not within its {} voxels",
                    lo[a],
                    hi[a],
                    ["i", "j", "k"][a],
                    self.dims[a]
                ),
            });
        }
        let dims = [hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]];
        let mut data = Vec::new();
        data.try_reserve_exact(dims[0] * dims[1] * dims[2])
            .map_err(|_| Error::Volume {
                field: "crop",
                value: format!("{dims:?} voxels do not fit in memory"),
            })?;
        for k in lo[2]..hi[2] {
            for j in lo[1]..hi[1] {
                let row = self.index(lo[0], j, k);
                data.extend_from_slice(&self.data[row..row + dims[0]]);
            }
        }
        let shift =
            DAffine3::from_translation(DVec3::new(lo[0] as f64, lo[1] as f64, lo[2] as f64));
        Volume::new(dims, data, self.voxel_to_world * shift)
    }

    /// Voxels per axis `[nx, ny, nz]`.
    #[inline]
    pub fn dims(&self) -> [usize; 3] {
        self.dims
    }
    /// The stored samples, x fastest.
    #[inline]
    pub fn samples(&self) -> &[T] {
        &self.data
    }
    /// Voxel index to world millimetres.
    #[inline]
    pub fn voxel_to_world(&self) -> DAffine3 {
        self.voxel_to_world
    }
    /// World millimetres to voxel index.
    #[inline]
    pub fn world_to_voxel(&self) -> DAffine3 {
        self.world_to_voxel
    }
    /// Distance in mm between neighbouring voxel centres along each index axis.
    pub fn spacing(&self) -> DVec3 {
        let m = self.voxel_to_world.matrix3;
        DVec3::new(m.x_axis.length(), m.y_axis.length(), m.z_axis.length())
    }
    /// Whether there is at least one cell (two voxels along every axis).
    #[inline]
    pub fn has_cells(&self) -> bool {
        self.dims.iter().all(|&d| d >= 2)
    }
    /// The box of all cells in index space: `[0, dims - 1]` per axis.
    #[inline]
    pub fn cell_box(&self) -> Aabb {
        let hi = Vec3::new(
            (self.dims[0] - 1) as f32,
            (self.dims[1] - 1) as f32,
            (self.dims[2] - 1) as f32,
        );
        Aabb::new(Vec3::ZERO, hi)
    }
    /// The linear index of voxel `(i, j, k)`.
    #[inline(always)]
    pub fn index(&self, i: usize, j: usize, k: usize) -> usize {
        debug_assert!(i < self.dims[0] && j < self.dims[1] && k < self.dims[2]);
        i + self.dims[0] * (j + self.dims[1] * k)
    }
    /// The physical value of voxel `(i, j, k)`.
    #[inline(always)]
    pub fn value(&self, i: usize, j: usize, k: usize) -> f32 {
        self.data[self.index(i, j, k)].to_f32()
    }
    /// The 8 corner values of cell `c` (its lowest corner is voxel `c`), in [`trilinear`] order.
    #[inline(always)]
    pub fn cell_corners(&self, c: [u32; 3]) -> [f32; 8] {
        let (i, j, k) = (c[0] as usize, c[1] as usize, c[2] as usize);
        debug_assert!(i + 1 < self.dims[0] && j + 1 < self.dims[1] && k + 1 < self.dims[2]);
        let sx = 1;
        let sy = self.dims[0];
        let sz = self.dims[0] * self.dims[1];
        let b = self.index(i, j, k);
        let d = &self.data;
        [
            d[b].to_f32(),
            d[b + sx].to_f32(),
            d[b + sy].to_f32(),
            d[b + sy + sx].to_f32(),
            d[b + sz].to_f32(),
            d[b + sz + sx].to_f32(),
            d[b + sz + sy].to_f32(),
            d[b + sz + sy + sx].to_f32(),
        ]
    }

    /// The cell holding index-space point `p`, clamped to the grid, and `p` in its local frame.
    #[inline]
    fn locate(&self, p: Vec3) -> ([u32; 3], Vec3) {
        let mut cell = [0u32; 3];
        let mut local = Vec3::ZERO;
        for a in 0..3 {
            let top = (self.dims[a] - 1) as f32;
            let x = p[a].clamp(0.0, top);
            // x >= 0 (or NaN, which casts to 0 as its floor does): truncation is the floor.
            let c = (x as u32).min(self.dims[a].saturating_sub(2) as u32);
            cell[a] = c;
            local[a] = x - c as f32;
        }
        (cell, local)
    }

    /// The trilinear interpolant at index-space point `p` (clamped into the grid).
    /// Needs [`Volume::has_cells`].
    pub fn sample(&self, p: Vec3) -> f32 {
        let (cell, local) = self.locate(p);
        trilinear(&self.cell_corners(cell), local)
    }

    /// The central-difference gradient at voxel `(i, j, k)` in index space (one-sided at the
    /// border).
    #[inline]
    pub fn voxel_gradient(&self, i: usize, j: usize, k: usize) -> Vec3 {
        let at = [i, j, k];
        let mut g = Vec3::ZERO;
        for a in 0..3 {
            let lo = at[a].saturating_sub(1);
            let hi = (at[a] + 1).min(self.dims[a] - 1);
            if hi == lo {
                continue;
            }
            let (mut p, mut q) = (at, at);
            p[a] = lo;
            q[a] = hi;
            g[a] = (self.value(q[0], q[1], q[2]) - self.value(p[0], p[1], p[2])) / (hi - lo) as f32;
        }
        g
    }

    /// The trilinearly interpolated central-difference gradient at index-space point `p`
    /// (clamped into the grid), in index space. Needs [`Volume::has_cells`].
    pub fn gradient(&self, p: Vec3) -> Vec3 {
        let (c, l) = self.locate(p);
        let (i, j, k) = (c[0] as usize, c[1] as usize, c[2] as usize);
        let dims = self.dims;
        let mut g = [Vec3::ZERO; 8];
        if i >= 1 && j >= 1 && k >= 1 && i + 2 < dims[0] && j + 2 < dims[1] && k + 2 < dims[2] {
            // Every corner has both neighbours on every axis: the central differences of
            // `voxel_gradient`, the same arithmetic, without its border cases. The 48
            // neighbours are 32 voxels: the 8 corners, read once, and one beyond each corner
            // along each axis.
            let strides = [1, dims[0], dims[0] * dims[1]];
            let d = &self.data;
            let b = self.index(i, j, k);
            let offset = |n: usize| (0..3).map(|a| ((n >> a) & 1) * strides[a]).sum::<usize>();
            let inner: [f32; 8] = std::array::from_fn(|n| d[b + offset(n)].to_f32());
            for (n, slot) in g.iter_mut().enumerate() {
                let o = b + offset(n);
                let diff = |a: usize| {
                    let (s, bit) = (strides[a], 1 << a);
                    // The neighbour on the cell's side is a corner; the other lies beyond.
                    let (below, above) = if n & bit == 0 {
                        (d[o - s].to_f32(), inner[n | bit])
                    } else {
                        (inner[n & !bit], d[o + s].to_f32())
                    };
                    (above - below) / 2.0
                };
                *slot = Vec3::new(diff(0), diff(1), diff(2));
            }
        } else {
            for (n, slot) in g.iter_mut().enumerate() {
                *slot = self.voxel_gradient(i + (n & 1), j + ((n >> 1) & 1), k + ((n >> 2) & 1));
            }
        }
        let lerp = |a: Vec3, b: Vec3, t: f32| a + (b - a) * t;
        let x00 = lerp(g[0], g[1], l.x);
        let x10 = lerp(g[2], g[3], l.x);
        let x01 = lerp(g[4], g[5], l.x);
        let x11 = lerp(g[6], g[7], l.x);
        lerp(lerp(x00, x10, l.y), lerp(x01, x11, l.y), l.z)
    }

    /// The smallest and largest sample (NaN samples ignored).
    pub fn value_range(&self) -> (f32, f32) {
        self.data
            .iter()
            .fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), s| {
                let v = s.to_f32();
                (lo.min(v), hi.max(v))
            })
    }
}

/// A volume of any supported sample type, for choosing the monomorphised code once per file.
#[derive(Debug, Clone)]
pub enum AnyVolume {
    /// Unsigned 8-bit samples.
    U8(Volume<u8>),
    /// Signed 16-bit samples.
    I16(Volume<i16>),
    /// Unsigned 16-bit samples.
    U16(Volume<u16>),
    /// 32-bit float samples.
    F32(Volume<f32>),
}

/// Expands `$body` once per sample type with `$v` bound to the typed volume.
#[macro_export]
macro_rules! with_volume {
    ($any:expr, $v:ident => $body:expr) => {
        match $any {
            $crate::AnyVolume::U8($v) => $body,
            $crate::AnyVolume::I16($v) => $body,
            $crate::AnyVolume::U16($v) => $body,
            $crate::AnyVolume::F32($v) => $body,
        }
    };
}

impl AnyVolume {
    /// The stored sample type.
    pub fn sample_type(&self) -> SampleType {
        with_volume!(self, v => sample_type_of(v))
    }
    /// Voxels per axis.
    pub fn dims(&self) -> [usize; 3] {
        with_volume!(self, v => v.dims())
    }
    /// Voxel index to world millimetres.
    pub fn voxel_to_world(&self) -> DAffine3 {
        with_volume!(self, v => v.voxel_to_world())
    }
    /// [`Volume::crop`] of whichever sample type.
    pub fn crop(&self, lo: [usize; 3], hi: [usize; 3]) -> Result<AnyVolume, Error> {
        Ok(with_volume!(self, v => v.crop(lo, hi)?.into()))
    }
}

fn sample_type_of<T: Sample>(_: &Volume<T>) -> SampleType {
    T::TYPE
}

macro_rules! any_from {
    ($t:ty, $arm:ident) => {
        impl From<Volume<$t>> for AnyVolume {
            fn from(v: Volume<$t>) -> Self {
                AnyVolume::$arm(v)
            }
        }
    };
}
any_from!(u8, U8);
any_from!(i16, I16);
any_from!(u16, U16);
any_from!(f32, F32);

#[cfg(test)]
mod tests {
    use super::*;

    fn ramp() -> Volume<i16> {
        // value = i + 10 j + 100 k, linear, so trilinear and gradients are exact.
        let dims = [3, 4, 5];
        let mut data = Vec::new();
        for k in 0..5 {
            for j in 0..4 {
                for i in 0..3 {
                    data.push((i + 10 * j + 100 * k) as i16);
                }
            }
        }
        Volume::with_spacing(
            dims,
            data,
            DVec3::new(0.5, 1.0, 2.0),
            DVec3::new(10.0, 0.0, 0.0),
        )
        .unwrap()
    }

    #[test]
    fn a_crop_keeps_its_voxels_where_they_lay() {
        let v = ramp();
        let c = v.crop([1, 2, 1], [3, 4, 4]).unwrap();
        assert_eq!(c.dims(), [2, 2, 3]);
        for k in 0..3 {
            for j in 0..2 {
                for i in 0..2 {
                    assert_eq!(c.value(i, j, k), v.value(i + 1, j + 2, k + 1));
                    let at = |vol: &Volume<i16>, p: [usize; 3]| {
                        vol.voxel_to_world().transform_point3(DVec3::new(
                            p[0] as f64,
                            p[1] as f64,
                            p[2] as f64,
                        ))
                    };
                    assert_eq!(at(&c, [i, j, k]), at(&v, [i + 1, j + 2, k + 1]));
                }
            }
        }
        assert_eq!(v.crop([0; 3], [3, 4, 5]).unwrap().samples(), v.samples());
        for (lo, hi) in [
            ([0, 0, 0], [4, 4, 5]),
            ([2, 0, 0], [2, 4, 5]),
            ([0, 3, 0], [3, 2, 5]),
        ] {
            let e = v
                .crop(lo, hi)
                .expect_err("a crop beyond the volume")
                .to_string();
            assert!(e.contains("is not within its"), "{e}");
        }
    }

    #[test]
    fn samples_and_gradients_of_a_linear_field_are_exact() {
        let v = ramp();
        assert_eq!(v.value(2, 3, 4), 432.0);
        assert_eq!(v.sample(Vec3::new(1.5, 2.25, 3.5)), 1.5 + 22.5 + 350.0);
        assert_eq!(
            v.gradient(Vec3::new(0.2, 2.9, 3.99)),
            Vec3::new(1.0, 10.0, 100.0)
        );
        assert_eq!(v.cell_corners([1, 2, 3])[7], (2 + 30 + 400) as f32);
        assert_eq!(v.spacing(), DVec3::new(0.5, 1.0, 2.0));
        assert_eq!(
            v.voxel_to_world()
                .transform_point3(DVec3::new(2.0, 0.0, 0.0))
                .x,
            11.0
        );
        assert_eq!(v.value_range(), (0.0, 432.0));
    }

    #[test]
    fn gradient_inside_repeats_the_voxel_gradients_bit_for_bit() {
        // A non-linear field (so rounding matters), every cell probed at a few points, the
        // interior fast path against the trilinear blend of `voxel_gradient`s.
        let dims = [6, 5, 7];
        let data: Vec<f32> = (0..dims.iter().product::<usize>())
            .map(|n| ((n * 7919 % 1009) as f32 * 0.37).sin() * 1000.0)
            .collect();
        let v = Volume::new(dims, data, DAffine3::IDENTITY).unwrap();
        let lerp = |a: Vec3, b: Vec3, t: f32| a + (b - a) * t;
        let mut interior = 0;
        for k in 0..dims[2] - 1 {
            for j in 0..dims[1] - 1 {
                for i in 0..dims[0] - 1 {
                    for l in [Vec3::new(0.1, 0.7, 0.3), Vec3::new(0.9, 0.2, 0.55)] {
                        let base = Vec3::new(i as f32, j as f32, k as f32);
                        let p = base + l;
                        let l = p - base;
                        let g: [Vec3; 8] = std::array::from_fn(|n| {
                            v.voxel_gradient(i + (n & 1), j + (n >> 1 & 1), k + (n >> 2 & 1))
                        });
                        let x00 = lerp(g[0], g[1], l.x);
                        let x10 = lerp(g[2], g[3], l.x);
                        let x01 = lerp(g[4], g[5], l.x);
                        let x11 = lerp(g[6], g[7], l.x);
                        let want = lerp(lerp(x00, x10, l.y), lerp(x01, x11, l.y), l.z);
                        assert_eq!(v.gradient(p), want, "cell {i} {j} {k}, local {l}");
                        // The cells `gradient` takes its fast path for.
                        interior += usize::from(
                            i >= 1
                                && j >= 1
                                && k >= 1
                                && i + 2 < dims[0]
                                && j + 2 < dims[1]
                                && k + 2 < dims[2],
                        );
                    }
                }
            }
        }
        assert!(interior > 20, "{interior}");
    }

    #[test]
    fn rejects_inconsistent_volumes() {
        let id = DAffine3::IDENTITY;
        assert!(Volume::<u8>::new([0, 1, 1], vec![], id).is_err());
        assert!(Volume::<u8>::new([2, 2, 2], vec![0; 7], id).is_err());
        assert!(Volume::<u8>::new([1, 1, 1], vec![0], DAffine3::from_scale(DVec3::ZERO)).is_err());
        // Degenerate is relative to the axes' lengths: tiny voxels are fine, axes in a plane
        // are not, whatever their length.
        let tiny = DAffine3::from_scale(DVec3::splat(1e-5));
        assert!(Volume::<u8>::new([1, 1, 1], vec![0], tiny).is_ok());
        let flat = DAffine3::from_mat3(glam::DMat3::from_cols(
            DVec3::X * 1e3,
            DVec3::new(1.0, 1e-10, 0.0) * 1e3,
            DVec3::Z * 1e3,
        ));
        let e = Volume::<u8>::new([1, 1, 1], vec![0], flat).unwrap_err();
        assert!(e.to_string().contains("span no volume"), "{e}");
        // Axes whose volume overflows are called that, not flat.
        let huge = DAffine3::from_scale(DVec3::splat(1e308));
        let e = Volume::<u8>::new([1, 1, 1], vec![0], huge).unwrap_err();
        assert!(e.to_string().contains("overflows f64"), "{e}");
        let nan = DAffine3::from_translation(DVec3::new(0.0, f64::NAN, 0.0));
        let e = Volume::<u8>::new([1, 1, 1], vec![0], nan).unwrap_err();
        assert!(e.to_string().contains("holds NaN"), "{e}");
        assert!(
            Volume::<u8>::with_spacing([1, 1, 1], vec![0], DVec3::new(1.0, -1.0, 1.0), DVec3::ZERO)
                .is_err()
        );
        assert!(
            Volume::<u8>::with_spacing(
                [1, 1, 1],
                vec![0],
                DVec3::new(1.0, f64::NAN, 1.0),
                DVec3::ZERO
            )
            .is_err()
        );
    }
}
