//! `firsthit slice`: one plane of the volume as a grey picture, as a radiology viewer shows
//! an axial, coronal or sagittal slice, with the lines where thresholds cross it, each in a
//! colour of its own: to see where a threshold puts a surface (does 150 HU take the vessel
//! wall, does 1100 take every strut?) before rendering it.
//!
//! The plane is one of the patient's (LPS world axes), not a voxel slice, so that an oblique
//! or flipped volume shows the way the patient lay: each pixel's centre is a world point,
//! sampled by the same trilinear interpolant the renderers cast through.

use crate::args::{Plane, SliceArgs, usage};
use crate::render::{Source, Written, check_output, palette};
use anyhow::{Context, Result};
use firsthit_core::{AnyVolume, IsoSet, glam::DVec3, glam::Vec3};
use rayon::prelude::*;

/// The most pixels a side, and in all, as `render --size` takes.
const MAX_SIDE: usize = 16384;
const MAX_PIXELS: usize = 8192 * 8192;

impl Plane {
    /// The picture's right and up (world, unit) and the direction it is seen along, as
    /// radiology shows the plane: axial from the feet (the patient's right on the left,
    /// anterior up), coronal from the front (superior up), sagittal from the patient's left
    /// (anterior on the left).
    pub fn axes(self) -> (DVec3, DVec3, DVec3) {
        match self {
            Plane::Axial => (DVec3::X, DVec3::NEG_Y, DVec3::Z),
            Plane::Coronal => (DVec3::X, DVec3::Z, DVec3::Y),
            Plane::Sagittal => (DVec3::Y, DVec3::Z, DVec3::NEG_X),
        }
    }

    /// The plane's name, as `--plane` takes it.
    pub fn name(self) -> &'static str {
        match self {
            Plane::Axial => "axial",
            Plane::Coronal => "coronal",
            Plane::Sagittal => "sagittal",
        }
    }
}

/// A slice sampled: `w` x `h` values, row 0 at the top, `None` outside the volume.
struct Sampled {
    w: usize,
    h: usize,
    values: Vec<Option<f32>>,
}

/// The point `--index N` names: voxel slice `n` of the voxel axis nearest the plane's
/// `normal`, at the middle of the other two; refused past the last slice.
fn index_point(volume: &AnyVolume, normal: DVec3, n: usize) -> Result<DVec3> {
    let m = volume.voxel_to_world();
    let dims = volume.dims();
    let axes = [m.matrix3.x_axis, m.matrix3.y_axis, m.matrix3.z_axis];
    let axis = (0..3)
        .max_by(|&a, &b| {
            let along = |k: usize| axes[k].normalize_or_zero().dot(normal).abs();
            along(a).total_cmp(&along(b))
        })
        .unwrap_or(2);
    if n >= dims[axis] {
        return Err(usage(format!(
            "--index {n}: the volume has {} slices along voxel axis {} (the one nearest the plane's normal), 0 to {}",
            dims[axis],
            ["i", "j", "k"][axis],
            dims[axis] - 1
        )));
    }
    let mut c = dims.map(|d| (d.max(1) - 1) as f64 / 2.0);
    c[axis] = n as f64;
    Ok(m.transform_point3(DVec3::from_array(c)))
}

/// The volume's values on the plane through `at` with axes `right` and `up`, at pixels of
/// `pixel` mm covering the volume's box as seen along the plane, or a square `extent` mm
/// wide about `at`.
fn sample(
    volume: &AnyVolume,
    at: DVec3,
    (right, up): (DVec3, DVec3),
    pixel: f64,
    extent: Option<f64>,
) -> Result<Sampled> {
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    match extent {
        Some(e) => (lo, hi) = ([-e / 2.0; 2], [e / 2.0; 2]),
        None => {
            for c in firsthit_pipeline::experiments::corners(volume) {
                let q = [(c - at).dot(right), (c - at).dot(up)];
                for k in 0..2 {
                    lo[k] = lo[k].min(q[k]);
                    hi[k] = hi[k].max(q[k]);
                }
            }
        }
    }
    // Pixel centres from the box's least corner on, one a pixel, up to its greatest (a
    // volume's voxel centres, where the spacing is the pixel's).
    let count = |k: usize| ((hi[k] - lo[k]) / pixel + 1e-6).floor() + 1.0;
    let (w, h) = (count(0), count(1));
    if w > MAX_SIDE as f64 || h > MAX_SIDE as f64 || w * h > MAX_PIXELS as f64 {
        return Err(usage(format!(
            "--pixel {pixel} mm gives {w}x{h} pixels for {:.1} x {:.1} mm: more than {MAX_SIDE} a side or {MAX_PIXELS} in all; give a larger --pixel",
            hi[0] - lo[0],
            hi[1] - lo[1]
        )));
    }
    let (w, h) = (w as usize, h as usize);
    let mut values = vec![None; w * h];
    firsthit_core::with_volume!(volume, v => {
        let to_voxel = v.world_to_voxel();
        let top = v.cell_box().max;
        // Within a thousandth of a voxel of the box: a border voxel's centre, as rounding
        // puts it either side.
        const SLACK: f32 = 1e-3;
        values.par_chunks_mut(w).enumerate().for_each(|(row, out)| {
            let y = hi[1] - row as f64 * pixel;
            for (col, o) in out.iter_mut().enumerate() {
                let x = lo[0] + col as f64 * pixel;
                let q = to_voxel.transform_point3(at + right * x + up * y).as_vec3();
                let inside = q.cmpge(Vec3::splat(-SLACK)).all() && q.cmple(top + SLACK).all();
                *o = inside.then(|| v.sample(q.clamp(Vec3::ZERO, top)));
            }
        });
    });
    Ok(Sampled { w, h, values })
}

/// The window's lowest and highest value (black and white): `--window C,W`, else the
/// slice's 1st and 99th percentiles (nearest rank), and how it was chosen.
fn window(given: Option<(f64, f64)>, values: &[Option<f32>]) -> ((f64, f64), String) {
    if let Some((c, w)) = given {
        return ((c - w / 2.0, c + w / 2.0), "--window".into());
    }
    let mut v: Vec<f32> = values.iter().flatten().copied().collect();
    v.sort_by(f32::total_cmp);
    let rank = |p: f64| {
        let n = v.len();
        let r = ((p * n as f64).ceil() as usize).clamp(1, n);
        f64::from(v[r - 1])
    };
    let (lo, hi) = (rank(0.01), rank(0.99));
    if hi > lo {
        ((lo, hi), "the slice's 1st to 99th percentile".into())
    } else {
        ((lo - 0.5, lo + 0.5), "the slice's one value".into())
    }
}

/// `v` as an sRGB byte of linear light.
fn srgb(c: f32) -> u8 {
    (c.clamp(0.0, 1.0).powf(1.0 / 2.2) * 255.0).round() as u8
}

/// The slice's RGB bytes: the window's grey, the background outside the volume, and each
/// pixel at or above a threshold next to one below it (left, right, above or below) in that
/// threshold's colour (the highest such threshold's).
fn draw(
    s: &Sampled,
    (lo, hi): (f64, f64),
    iso: &[f32],
    palette: &firsthit_pipeline::Palette,
) -> Vec<u8> {
    let background = palette.background.map(srgb);
    let colours: Vec<[u8; 3]> = (0..iso.len())
        .map(|i| palette.surface(i as u8).map(srgb))
        .collect();
    let (w, h) = (s.w, s.h);
    let mut px = vec![0u8; w * h * 3];
    px.par_chunks_mut(w * 3).enumerate().for_each(|(y, row)| {
        for x in 0..w {
            let rgb = match s.values[y * w + x] {
                None => background,
                Some(v) => {
                    let neighbours = [
                        (x > 0).then(|| y * w + x - 1),
                        (x + 1 < w).then(|| y * w + x + 1),
                        (y > 0).then(|| (y - 1) * w + x),
                        (y + 1 < h).then(|| (y + 1) * w + x),
                    ];
                    let edge = iso.iter().rposition(|&t| {
                        v >= t
                            && neighbours
                                .iter()
                                .flatten()
                                .any(|&n| s.values[n].is_some_and(|u| u < t))
                    });
                    match edge {
                        Some(i) => colours[i],
                        None => {
                            let g = ((f64::from(v) - lo) / (hi - lo)).clamp(0.0, 1.0);
                            [(g * 255.0).round() as u8; 3]
                        }
                    }
                }
            };
            row[x * 3..x * 3 + 3].copy_from_slice(&rgb);
        }
    });
    px
}

pub fn run(args: &SliceArgs) -> Result<()> {
    let (source, options) = Source::of(&args.input, args.demo, &args.raw, "slice")?;
    check_output("-o", &args.output, Written::Png)?;
    let iso = if args.iso.is_empty() {
        Vec::new()
    } else {
        IsoSet::new(&args.iso)
            .map_err(|e| usage(format!("--iso: {e}")))?
            .values()
            .to_vec()
    };
    if args.colors.len() > iso.len() {
        return Err(usage(format!(
            "--color given {} times for {} threshold(s) {iso:?}: the extra colours would never be used",
            args.colors.len(),
            iso.len()
        )));
    }
    let (volume, name) = source.load(&options)?;
    let (right, up, normal) = args.plane.axes();
    let at = match (args.at, args.index) {
        (Some(at), _) => at,
        (None, Some(n)) => index_point(&volume, normal, n)?,
        (None, None) => {
            let corners = firsthit_pipeline::experiments::corners(&volume);
            corners.iter().fold(DVec3::ZERO, |s, &c| s + c) / 8.0
        }
    };
    // The plane must cut the volume's box.
    let along: Vec<f64> = firsthit_pipeline::experiments::corners(&volume)
        .iter()
        .map(|&c| c.dot(normal))
        .collect();
    let (near, far) = along
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &d| {
            (a.min(d), b.max(d))
        });
    let depth = at.dot(normal);
    let slack = 1e-6 * (1.0 + near.abs().max(far.abs()));
    if depth < near - slack || depth > far + slack {
        let axis = match args.plane {
            Plane::Axial => "z",
            Plane::Coronal => "y",
            Plane::Sagittal => "x",
        };
        let (a, b) = if normal.dot(DVec3::ONE) < 0.0 {
            (-far, -near)
        } else {
            (near, far)
        };
        return Err(usage(format!(
            "--at {}: the {} plane at {axis} = {} mm misses {name}, whose voxel centres run {axis} = {a} .. {b} mm",
            firsthit_core::xyz(at),
            args.plane.name(),
            at.dot(normal.abs()),
        )));
    }
    let finest = firsthit_core::with_volume!(&volume, v => v.spacing().min_element());
    // A region's own 512 pixels across, else the volume's finest spacing.
    let pixel = match (args.pixel, args.extent) {
        (Some(p), _) => p,
        (None, Some(e)) => e / 511.0,
        (None, None) => finest,
    };
    let sampled = sample(&volume, at, (right, up), pixel, args.extent)?;
    if sampled.values.iter().all(Option::is_none) {
        return Err(anyhow::anyhow!(
            "{name}: the {} plane through {} mm holds none of its voxels' cells",
            args.plane.name(),
            firsthit_core::xyz(at)
        ));
    }
    let (range, how) = window(args.window, &sampled.values);
    // Lines in strong colours on the grey (the surfaces' own, ivory first, would vanish in
    // bone), or those given.
    let mut palette = palette(args.demo, true, &args.colors);
    if args.colors.is_empty() {
        palette.surfaces = crate::labels::palette()[1..].to_vec();
    }
    let mut bytes = draw(&sampled, range, &iso, &palette);
    let (w, h) = (sampled.w as u32, sampled.h as u32);
    if args.orientation {
        bytes = crate::plot::orientation_labels(bytes, w, h, right.to_array(), up.to_array());
    }
    image::save_buffer(&args.output, &bytes, w, h, image::ExtendedColorType::Rgb8)
        .with_context(|| format!("writing {}", args.output.display()))?;
    let centre = (range.0 + range.1) / 2.0;
    note!(
        "{} slice of {name} through {:.1},{:.1},{:.1} mm: {w}x{h} pixels of {} mm, window {},{} ({how}) -> {}",
        args.plane.name(),
        at.x,
        at.y,
        at.z,
        crate::plot::number_label(pixel as f32),
        crate::plot::number_label(centre as f32),
        crate::plot::number_label((range.1 - range.0) as f32),
        args.output.display()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use firsthit_core::Volume;
    use firsthit_core::glam::DAffine3;

    /// A 4 x 3 x 2 volume of value 100 i + 10 j + k, 1 mm apart, origin 0.
    fn ramp(affine: DAffine3) -> AnyVolume {
        let mut data = Vec::new();
        for k in 0..2 {
            for j in 0..3 {
                for i in 0..4 {
                    data.push((100 * i + 10 * j + k) as i16);
                }
            }
        }
        Volume::new([4, 3, 2], data, affine).unwrap().into()
    }

    #[test]
    fn planes_are_seen_as_radiology_shows_them() {
        let v = ramp(DAffine3::IDENTITY);
        // Axial at k = 1: x (i) to the right, anterior (j = 0) at the top.
        let (r, u, _) = Plane::Axial.axes();
        let s = sample(&v, DVec3::new(1.5, 1.0, 1.0), (r, u), 1.0, None).unwrap();
        assert_eq!((s.w, s.h), (4, 3));
        assert_eq!(s.values[0], Some(1.0));
        assert_eq!(s.values[3], Some(301.0));
        assert_eq!(s.values[2 * 4], Some(21.0));
        // Coronal at j = 2: superior (k = 1) at the top.
        let (r, u, _) = Plane::Coronal.axes();
        let s = sample(&v, DVec3::new(1.5, 2.0, 0.5), (r, u), 1.0, None).unwrap();
        assert_eq!((s.w, s.h), (4, 2));
        assert_eq!(s.values[..4], [21.0, 121.0, 221.0, 321.0].map(Some));
        // Sagittal at i = 3: anterior (j = 0) on the left, superior on top.
        let (r, u, _) = Plane::Sagittal.axes();
        let s = sample(&v, DVec3::new(3.0, 1.0, 0.5), (r, u), 1.0, None).unwrap();
        assert_eq!((s.w, s.h), (3, 2));
        assert_eq!(s.values[..3], [301.0, 311.0, 321.0].map(Some));
        // A flipped volume (x running to the patient's right) shows the patient alike.
        let flipped = ramp(DAffine3::from_scale(DVec3::new(-1.0, 1.0, 1.0)));
        let (r, u, _) = Plane::Axial.axes();
        let s = sample(&flipped, DVec3::new(-1.5, 1.0, 1.0), (r, u), 1.0, None).unwrap();
        assert_eq!(s.values[0], Some(301.0));
        assert_eq!(s.values[3], Some(1.0));
    }

    #[test]
    fn an_extent_is_a_square_about_the_point() {
        let v = ramp(DAffine3::IDENTITY);
        let (r, u, _) = Plane::Axial.axes();
        let s = sample(&v, DVec3::new(2.0, 1.0, 0.0), (r, u), 1.0, Some(2.0)).unwrap();
        assert_eq!((s.w, s.h), (3, 3));
        // x 1..=3 from the left, y 0..=2 from the top (anterior), z 0.
        assert_eq!(s.values[..3], [100.0, 200.0, 300.0].map(Some));
        assert_eq!(s.values[6..], [120.0, 220.0, 320.0].map(Some));
        // Beyond the volume: nothing.
        let s = sample(&v, DVec3::new(3.0, 1.0, 0.0), (r, u), 1.0, Some(2.0)).unwrap();
        assert_eq!(s.values[2], None);
    }

    #[test]
    fn index_names_a_voxel_slice_and_is_refused_past_the_last() {
        let v = ramp(DAffine3::IDENTITY);
        assert_eq!(
            index_point(&v, DVec3::Z, 1).unwrap(),
            DVec3::new(1.5, 1.0, 1.0)
        );
        assert_eq!(
            index_point(&v, DVec3::NEG_X, 3).unwrap(),
            DVec3::new(3.0, 1.0, 0.5)
        );
        let e = index_point(&v, DVec3::Y, 3).unwrap_err().to_string();
        assert!(e.contains("3 slices along voxel axis j"), "{e}");
    }

    #[test]
    fn a_threshold_is_drawn_on_the_pixels_at_or_above_it_next_to_one_below() {
        let s = Sampled {
            w: 4,
            h: 1,
            values: vec![Some(0.0), Some(10.0), Some(20.0), None],
        };
        let palette = firsthit_pipeline::Palette::default();
        let px = draw(&s, (0.0, 20.0), &[5.0, 15.0], &palette);
        let pixel = |i: usize| [px[i * 3], px[i * 3 + 1], px[i * 3 + 2]];
        assert_eq!(pixel(0), [0; 3]);
        assert_eq!(pixel(1), palette.surface(0).map(srgb));
        assert_eq!(pixel(2), palette.surface(1).map(srgb));
        assert_eq!(pixel(3), palette.background.map(srgb));
        // No threshold: the window's grey.
        let px = draw(&s, (0.0, 20.0), &[], &palette);
        assert_eq!(px[3..9], [128, 128, 128, 255, 255, 255]);
    }

    #[test]
    fn the_default_window_spans_the_slices_percentiles() {
        let values: Vec<Option<f32>> = (1..=100).map(|v| Some(v as f32)).chain([None]).collect();
        assert_eq!(window(None, &values).0, (1.0, 99.0));
        assert_eq!(window(Some((40.0, 400.0)), &values).0, (-160.0, 240.0));
        assert_eq!(window(None, &[Some(7.0)]).0, (6.5, 7.5));
    }
}
