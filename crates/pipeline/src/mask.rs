//! Which cells of a box are boundary cells, one bit each, so that a local ray can pass a
//! cell wholly in its start class without reading its eight corners.
//!
//! A cell is a boundary cell of a class when the range of its corner values (NaNs ignored,
//! `(+inf, -inf)` if all are NaN) is not within the class: exactly the test
//! [`trace_cells`](crate::reference::trace_cells) makes from the corners, for any thresholds.
//! Since a class is an interval, that is: some non-NaN corner lies outside the class, or all
//! eight are NaN (outside any class with a bound, and every class has one).

use firsthit_core::{ClassBounds, Sample, Volume};

/// The boundary cells of a box of cells `lo..hi`, a row of bits along x per (y, z).
#[derive(Debug, Default)]
pub(crate) struct BoundaryMask {
    lo: [u32; 3],
    ny: u32,
    rows: Vec<u32>,
    /// Per voxel row of the box: the voxels outside the class, and the NaN ones.
    out: Vec<u32>,
    nan: Vec<u32>,
}

impl BoundaryMask {
    /// The widest box along x, in cells: the rows are `u32`s of voxel bits.
    pub(crate) const MAX_CELLS_X: u32 = 31;

    /// Recomputes the mask for the cells `lo..hi` of `volume` and the class `bounds`, reusing
    /// the buffers. `false` (and no mask) if the box is wider than [`Self::MAX_CELLS_X`].
    pub(crate) fn build<T: Sample>(
        &mut self,
        volume: &Volume<T>,
        bounds: ClassBounds,
        lo: [u32; 3],
        hi: [u32; 3],
    ) -> bool {
        let n = [hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]];
        if n[0] > Self::MAX_CELLS_X {
            return false;
        }
        let (vy, vz) = (n[1] as usize + 1, n[2] as usize + 1);
        self.out.clear();
        self.nan.clear();
        let data = volume.samples();
        for k in lo[2]..=hi[2] {
            for j in lo[1]..=hi[1] {
                let b = volume.index(lo[0] as usize, j as usize, k as usize);
                let (mut out, mut nan) = (0u32, 0u32);
                for (i, s) in data[b..=b + n[0] as usize].iter().enumerate() {
                    let v = s.to_f32();
                    out |= u32::from(!v.is_nan() && !bounds.contains(v)) << i;
                    nan |= u32::from(v.is_nan()) << i;
                }
                self.out.push(out);
                self.nan.push(nan);
            }
        }
        let cells = (1u32 << n[0]) - 1;
        self.rows.clear();
        for k in 0..vz - 1 {
            for j in 0..vy - 1 {
                let at = |jj: usize, kk: usize| (kk * vy) + jj;
                let quad = [at(j, k), at(j + 1, k), at(j, k + 1), at(j + 1, k + 1)];
                let out = quad.iter().fold(0, |m, &q| m | self.out[q]);
                let nan = quad.iter().fold(u32::MAX, |m, &q| m & self.nan[q]);
                // Cell i has the voxels i and i + 1 along x.
                self.rows
                    .push(((out | out >> 1) | (nan & nan >> 1)) & cells);
            }
        }
        self.lo = lo;
        self.ny = n[1];
        true
    }

    /// Whether cell `c` (in the box) is a boundary cell.
    #[inline(always)]
    pub(crate) fn boundary(&self, c: [u32; 3]) -> bool {
        let row = (c[2] - self.lo[2]) * self.ny + (c[1] - self.lo[1]);
        self.rows[row as usize] >> (c[0] - self.lo[0]) & 1 == 1
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use firsthit_core::{IsoSet, glam::DAffine3};

    /// The corner test of `trace_cells`, written out.
    fn by_corners<T: Sample>(volume: &Volume<T>, bounds: ClassBounds, c: [u32; 3]) -> bool {
        let (lo, hi) = volume
            .cell_corners(c)
            .iter()
            .fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), &v| {
                (lo.min(v), hi.max(v))
            });
        !bounds.contains_range(lo, hi)
    }

    #[test]
    fn the_mask_is_the_corner_test_for_every_cell_and_class() {
        // Values around two thresholds, with their exact values, signed zeros, infinities and
        // NaNs (alone and in whole cells) among them.
        let dims = [12, 5, 6];
        let special = [
            -1.0,
            0.0,
            -0.0,
            10.0,
            10.5,
            20.0,
            25.0,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::NAN,
        ];
        let data: Vec<f32> = (0..dims.iter().product::<usize>())
            .map(|n| {
                let (i, j, k) = (n % dims[0], n / dims[0] % dims[1], n / (dims[0] * dims[1]));
                if (2..=4).contains(&i) && (1..=2).contains(&j) && (2..=3).contains(&k) {
                    f32::NAN // a block of NaN: cells NaN throughout
                } else {
                    special[(n * 7919 + n / 3) % special.len()]
                }
            })
            .collect();
        let v = Volume::new(dims, data, DAffine3::IDENTITY).unwrap();
        let iso = IsoSet::new(&[10.0, 20.0]).unwrap();
        let mut mask = BoundaryMask::default();
        let (mut boundary, mut inside) = (0, 0);
        for class in 0..3 {
            let bounds = iso.bounds(class);
            for (lo, hi) in [
                ([0, 0, 0], [11, 4, 5]),
                ([3, 1, 2], [9, 3, 5]),
                ([5, 2, 1], [6, 3, 2]),
            ] {
                assert!(mask.build(&v, bounds, lo, hi));
                for k in lo[2]..hi[2] {
                    for j in lo[1]..hi[1] {
                        for i in lo[0]..hi[0] {
                            let want = by_corners(&v, bounds, [i, j, k]);
                            assert_eq!(
                                mask.boundary([i, j, k]),
                                want,
                                "class {class} cell {i} {j} {k}"
                            );
                            boundary += usize::from(want);
                            inside += usize::from(!want);
                        }
                    }
                }
            }
        }
        assert!(boundary > 50 && inside > 20, "{boundary} {inside}");
    }

    #[test]
    fn a_box_too_wide_for_a_row_of_bits_gets_no_mask() {
        let v = Volume::new([40, 2, 2], vec![0i16; 160], DAffine3::IDENTITY).unwrap();
        let iso = IsoSet::new(&[1.0]).unwrap();
        let mut mask = BoundaryMask::default();
        assert!(!mask.build(&v, iso.bounds(0), [0, 0, 0], [32, 1, 1]));
        assert!(mask.build(&v, iso.bounds(0), [0, 0, 0], [31, 1, 1]));
        assert!(!mask.boundary([30, 0, 0]));
    }
}
