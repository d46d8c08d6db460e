//! `firsthit slice`: one plane of the volume as a grey picture, as a radiology viewer shows
//! an axial, coronal or sagittal slice, with the lines where thresholds cross it, each in a
//! colour of its own: to see where a threshold puts a surface (does 150 HU take the vessel
//! wall, does 1100 take every strut?) before rendering it.
//!
//! The plane is one of the patient's (LPS world axes), not a voxel slice, so that an oblique
//! or flipped volume shows the way the patient lay: each pixel's centre is a world point,
//! sampled by the same trilinear interpolant the renderers cast through.

use crate::args::{Plane, SliceArgs, srgb, usage};
use crate::render::{Source, Written, check_output};
use anyhow::{Context, Result};
use firsthit_core::{AnyVolume, IsoSet, Volume, glam::DVec3, glam::Vec3};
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

    /// The plane `s` names, as `--plane` takes it, in any case.
    pub fn parse(s: &str) -> Option<Plane> {
        clap::ValueEnum::from_str(s, true).ok()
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

/// A slice sampled: `w` x `h` values, row 0 at the top, `None` outside the volume (or where
/// it holds no number).
struct Sampled {
    w: usize,
    h: usize,
    values: Vec<Option<f32>>,
    /// The top left pixel's centre (world mm).
    origin: DVec3,
}

impl Sampled {
    /// The pixels left of, right of, above and below pixel `(x, y)`, those there are.
    fn neighbours(&self, x: usize, y: usize) -> [Option<usize>; 4] {
        let (w, h) = (self.w, self.h);
        [
            (x > 0).then(|| y * w + x - 1),
            (x + 1 < w).then(|| y * w + x + 1),
            (y > 0).then(|| (y - 1) * w + x),
            (y + 1 < h).then(|| (y + 1) * w + x),
        ]
    }
}

/// `x` mm as messages say it: to a thousandth, without a `-0`.
fn mm(x: f64) -> String {
    let r = (x * 1000.0).round() / 1000.0;
    format!("{}", if r == 0.0 { 0.0 } else { r })
}

/// The voxel axis of `volume` nearest the plane's `normal`.
fn normal_axis(volume: &AnyVolume, normal: DVec3) -> usize {
    let m = volume.voxel_to_world().matrix3;
    let axes = [m.x_axis, m.y_axis, m.z_axis];
    let along = |k: usize| axes[k].normalize_or_zero().dot(normal).abs();
    (0..3)
        .max_by(|&a, &b| along(a).total_cmp(&along(b)))
        .unwrap_or(2)
}

/// The point `--index N` names: the centre of voxel slice `n` of the voxel axis nearest the
/// plane's `normal`, at the middle of the other two; refused past the last slice.
fn index_point(volume: &AnyVolume, normal: DVec3, n: usize) -> Result<DVec3> {
    let dims = volume.dims();
    let axis = normal_axis(volume, normal);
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
    Ok(volume
        .voxel_to_world()
        .transform_point3(DVec3::from_array(c)))
}

/// `v` with every axis of one voxel doubled (the copy a voxel further on), so that the
/// trilinear interpolant, which needs two along each axis, reads a lone image: sampled at
/// the first, it gives the image's own values.
fn padded<T: firsthit_core::Sample>(v: &Volume<T>) -> Result<Volume<T>> {
    let d = v.dims();
    let p = d.map(|n| n.max(2));
    let mut data = Vec::with_capacity(p[0] * p[1] * p[2]);
    for k in 0..p[2] {
        for j in 0..p[1] {
            for i in 0..p[0] {
                let at = |x: usize, n: usize| x.min(n - 1);
                data.push(v.samples()[v.index(at(i, d[0]), at(j, d[1]), at(k, d[2]))]);
            }
        }
    }
    Ok(Volume::new(p, data, v.voxel_to_world())?)
}

/// The volume's values on the plane through `at` with axes `right` and `up`, at pixels of
/// `pixel` mm covering the volume's box of voxel centres as seen along the plane, or a
/// square `extent` mm wide about `at`: each pixel's centre within half a voxel of a voxel
/// centre's box (the voxels' own extent: a tilted series' outer slices are whole) sampled
/// there, trilinearly or, `nearest`, by its nearest voxel.
fn sample(
    volume: &AnyVolume,
    at: DVec3,
    (right, up): (DVec3, DVec3),
    pixel: f64,
    extent: Option<f64>,
    nearest: bool,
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
            "pixels of {} mm give {w}x{h} pixels for {} x {} mm: more than {MAX_SIDE} a side or {MAX_PIXELS} in all; give a larger --pixel (or a smaller --extent)",
            mm(pixel),
            mm(hi[0] - lo[0]),
            mm(hi[1] - lo[1])
        )));
    }
    let (w, h) = (w as usize, h as usize);
    let mut values = vec![None; w * h];
    firsthit_core::with_volume!(volume, v => {
        let thin;
        let src = if v.has_cells() {
            v
        } else {
            thin = padded(v)?;
            &thin
        };
        let to_voxel = v.world_to_voxel();
        let top = Vec3::from_array(v.dims().map(|n| (n - 1) as f32));
        values.par_chunks_mut(w).enumerate().for_each(|(row, out)| {
            let y = hi[1] - row as f64 * pixel;
            for (col, o) in out.iter_mut().enumerate() {
                let x = lo[0] + col as f64 * pixel;
                let q = to_voxel.transform_point3(at + right * x + up * y).as_vec3();
                let inside = q.cmpge(Vec3::splat(-0.5)).all() && q.cmple(top + 0.5).all();
                let q = q.clamp(Vec3::ZERO, top);
                let value = if nearest {
                    let r = q.round();
                    src.value(r.x as usize, r.y as usize, r.z as usize)
                } else {
                    src.sample(q)
                };
                *o = (inside && !value.is_nan()).then_some(value);
            }
        });
    });
    let origin = at + right * lo[0] + up * hi[1];
    Ok(Sampled {
        w,
        h,
        values,
        origin,
    })
}

/// The window's lowest and highest value (black and white): `--window C,W`, else the file's
/// own, else the slice's 1st and 99th percentiles (nearest rank); and how it was chosen.
fn window(
    given: Option<(f64, f64)>,
    file: Option<(f64, f64)>,
    values: &[Option<f32>],
) -> ((f64, f64), &'static str) {
    match (given, file) {
        (Some((c, w)), _) => return ((c - w / 2.0, c + w / 2.0), "--window"),
        (None, Some((c, w))) => return ((c - w / 2.0, c + w / 2.0), "the file's"),
        (None, None) => {}
    }
    let mut v: Vec<f32> = values.iter().flatten().copied().collect();
    v.sort_by(f32::total_cmp);
    let rank = |p: f64| {
        let n = v.len();
        let r = ((p * n as f64).ceil() as usize).clamp(1, n.max(1));
        v.get(r - 1).map_or(0.0, |&x| f64::from(x))
    };
    let (lo, hi) = (rank(0.01), rank(0.99));
    if hi > lo {
        ((lo, hi), "the slice's 1st to 99th percentile")
    } else {
        ((lo - 0.5, lo + 0.5), "the slice's one value")
    }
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
                    let neighbours = s.neighbours(x, y);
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

/// What a slice is drawn from: `slice`'s flags, or `view`'s state.
pub(crate) struct Request<'a> {
    pub plane: Plane,
    pub at: Option<DVec3>,
    pub index: Option<usize>,
    pub extent: Option<f64>,
    pub pixel: Option<f64>,
    pub window: Option<(f64, f64)>,
    /// The window the file suggests, used where none is given.
    pub file_window: Option<(f64, f64)>,
    /// Ascending.
    pub iso: &'a [f32],
    pub colors: &'a [[f32; 3]],
    pub nearest: bool,
    pub orientation: bool,
    /// A point marked with a small cross (`view`'s look-at point).
    pub mark: Option<DVec3>,
    /// How messages name the point `at` (`--at`, or `view`'s look-at point).
    pub point: &'a str,
    /// Label groups whose outlines are drawn, each in its colour, and the label map they
    /// are looked up in (the volume itself where none).
    pub groups: &'a [(crate::labels::Group, [f32; 3])],
    pub labels: Option<&'a AnyVolume>,
}

/// A slice drawn: its RGB bytes and size, and a line that says what it shows.
pub(crate) struct Picture {
    pub rgb: Vec<u8>,
    pub w: u32,
    pub h: u32,
    pub summary: String,
    /// Whether the mark (if one was asked for) fell within the picture.
    pub marked: bool,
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
    if args.colors.len() > iso.len() + args.labels.len() {
        return Err(usage(match iso.len() + args.labels.len() {
            0 => "--color colours the lines of --iso thresholds and --label groups: give --iso or --label".to_string(),
            n => format!(
                "--color given {} times for {n} line(s) (thresholds, then --label groups): the extra colours would never be used",
                args.colors.len()
            ),
        }));
    }
    let (groups, table) =
        crate::labels::checked(&args.labels, 0, args.label_names.as_deref(), false)?;
    // Strong colours on the grey, every line its own: those given (thresholds first), a
    // group's table colour, else the defaults no other line has.
    let own: Vec<Option<[f32; 3]>> = (0..iso.len())
        .map(|i| args.colors.get(i).copied())
        .chain(groups.iter().enumerate().map(|(i, g)| {
            let given = args.colors.get(iso.len() + i).copied();
            given.or_else(|| table.as_ref()?.color(g))
        }))
        .collect();
    let lines = crate::labels::fill(&own, &crate::labels::palette()[1..]);
    let (iso_colors, group_colors) = lines.split_at(iso.len());
    let groups: Vec<(crate::labels::Group, [f32; 3])> = groups
        .into_iter()
        .zip(group_colors.iter().copied())
        .collect();
    let map = match &args.label_map {
        Some(path) => Some(
            Source::File(path)
                .load_thin(&firsthit_io::Options::default())?
                .0,
        ),
        None => None,
    };
    let (volume, name, file_window) = source.load_thin(&options)?;
    let picture = picture(
        &volume,
        &name,
        &Request {
            plane: args.plane,
            at: args.at,
            index: args.index,
            extent: args.extent,
            pixel: args.pixel,
            window: args.window,
            file_window,
            iso: &iso,
            colors: iso_colors,
            nearest: args.nearest,
            orientation: args.orientation,
            mark: args.mark,
            point: "--at",
            groups: &groups,
            labels: map.as_ref(),
        },
    )?;
    let (w, h) = (picture.w, picture.h);
    image::save_buffer(
        &args.output,
        &picture.rgb,
        w,
        h,
        image::ExtendedColorType::Rgb8,
    )
    .with_context(|| format!("writing {}", args.output.display()))?;
    note!("{} -> {}", picture.summary, args.output.display());
    Ok(())
}

/// The slice `r` asks for of `volume` (named `name`).
pub(crate) fn picture(volume: &AnyVolume, name: &str, r: &Request) -> Result<Picture> {
    let (right, up, normal) = r.plane.axes();
    let middle = {
        let axis = normal_axis(volume, normal);
        index_point(volume, normal, (volume.dims()[axis] - 1) / 2)?
    };
    let at = match (r.at, r.index) {
        (Some(at), _) => at,
        (None, Some(n)) => index_point(volume, normal, n)?,
        // The middle voxel slice (found by a review: the box's centre fell between two
        // slices of an even count, a blend of both).
        (None, None) => middle,
    };
    // Without --extent only the plane's depth counts: the point moved along the plane to
    // the volume's middle (found by a review: --at 1e308,0,0 drew a 1x4 picture).
    let at = match r.extent {
        Some(_) => at,
        None => middle + normal * (at - middle).dot(normal),
    };
    // The plane must cut the voxels' box (half a voxel round their centres).
    let dims = volume.dims();
    let voxels = firsthit_pipeline::experiments::box_corners(
        volume,
        [-0.5; 3],
        dims.map(|n| n as f64 - 0.5),
    );
    let (near, far) = voxels
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &c| {
            (a.min(c.dot(normal)), b.max(c.dot(normal)))
        });
    let depth = at.dot(normal);
    if !(near..=far).contains(&depth) {
        let axis = match r.plane {
            Plane::Axial => "z",
            Plane::Coronal => "y",
            Plane::Sagittal => "x",
        };
        // In the axis' own sign (the sagittal plane is seen along -x).
        let sign = normal.dot(DVec3::ONE);
        let (a, b) = if sign < 0.0 {
            (-far, -near)
        } else {
            (near, far)
        };
        let point = match r.at {
            Some(p) => format!("{} {}", r.point, firsthit_core::xyz(p)),
            None => format!("--index {}", r.index.unwrap_or(0)),
        };
        return Err(usage(format!(
            "{point}: the {} plane at {axis} = {} mm misses {name}, whose voxels span {axis} = {} .. {} mm",
            r.plane.name(),
            mm(depth * sign),
            mm(a),
            mm(b)
        )));
    }
    let finest = firsthit_core::with_volume!(volume, v => v.spacing().min_element());
    // A region's own 512 pixels across, else the volume's finest spacing.
    let pixel = match (r.pixel, r.extent) {
        (Some(p), _) => p,
        (None, Some(e)) => e / 511.0,
        (None, None) => finest,
    };
    let sampled = sample(volume, at, (right, up), pixel, r.extent, r.nearest)?;
    if sampled.values.iter().all(Option::is_none) {
        let why = if sampled.w * sampled.h > 64 || r.extent.is_none() {
            "every value there is NaN"
        } else {
            "its pixels miss the volume's voxels (a smaller --pixel?)"
        };
        return Err(anyhow::anyhow!(
            "{name}: nothing to draw of the {} plane through {},{},{} mm ({}x{} pixels of {} mm): {why}",
            r.plane.name(),
            mm(at.x),
            mm(at.y),
            mm(at.z),
            sampled.w,
            sampled.h,
            mm(pixel)
        ));
    }
    let (range, how) = window(r.window, r.file_window, &sampled.values);
    // Lines in strong colours on the grey (the surfaces' own, ivory first, would vanish in
    // bone): those given, then the defaults no line has.
    let mut palette = firsthit_pipeline::Palette::default();
    let own: Vec<Option<[f32; 3]>> = (0..r.iso.len()).map(|i| r.colors.get(i).copied()).collect();
    palette.surfaces = crate::labels::fill(&own, &crate::labels::palette()[1..]);
    let mut rgb = draw(&sampled, range, r.iso, &palette);
    let (w, h) = (sampled.w as u32, sampled.h as u32);
    let mut marked = true;
    let top_left = sampled.origin;
    if !r.groups.is_empty() {
        let map = r.labels.unwrap_or(volume);
        let grid = (top_left, right * pixel, -up * pixel);
        outline(
            &mut rgb,
            &sampled,
            &member(map, grid, &sampled, r.groups),
            r.groups,
        );
    }
    if let Some(p) = r.mark {
        // The point's pixel: its offset from the picture's top left corner along the axes.
        let x = ((p - top_left).dot(right) / pixel).round();
        let y = ((top_left - p).dot(up) / pixel).round();
        marked = (0.0..f64::from(w)).contains(&x) && (0.0..f64::from(h)).contains(&y);
        mark(&mut rgb, (w, h), (x, y));
    }
    if r.orientation {
        rgb = crate::plot::orientation_labels(rgb, w, h, right.to_array(), up.to_array());
    }
    let summary = format!(
        "{} slice of {name} through {},{},{} mm: {w}x{h} pixels of {} mm, window {},{} ({how})",
        r.plane.name(),
        mm(at.x),
        mm(at.y),
        mm(at.z),
        mm(pixel),
        mm((range.0 + range.1) / 2.0),
        mm(range.1 - range.0),
    );
    Ok(Picture {
        rgb,
        w,
        h,
        summary,
        marked,
    })
}

/// For each pixel of `s` (its centre at `origin + col * step_x + row * step_y`, world mm),
/// the first of `groups` that holds the value of the nearest voxel of the label map `map`
/// there (none outside it, or outside the slice's volume).
fn member(
    map: &AnyVolume,
    (origin, step_x, step_y): (DVec3, DVec3, DVec3),
    s: &Sampled,
    groups: &[(crate::labels::Group, [f32; 3])],
) -> Vec<Option<u8>> {
    let mut out = vec![None; s.w * s.h];
    firsthit_core::with_volume!(map, v => {
        let to_voxel = v.world_to_voxel();
        let dims = v.dims();
        out.par_chunks_mut(s.w).enumerate().for_each(|(row, o)| {
            for (col, m) in o.iter_mut().enumerate() {
                if s.values[row * s.w + col].is_none() {
                    continue;
                }
                let p = origin + step_x * col as f64 + step_y * row as f64;
                let q = to_voxel.transform_point3(p).round();
                let inside = (0..3).all(|k| q[k] >= 0.0 && q[k] <= (dims[k] - 1) as f64);
                if inside {
                    let value = v.value(q.x as usize, q.y as usize, q.z as usize);
                    *m = groups
                        .iter()
                        .position(|(g, _)| g.holds(value))
                        .map(|g| g as u8);
                }
            }
        });
    });
    out
}

/// Each pixel of a group with a neighbour (left, right, above or below) outside it drawn in
/// the group's colour: the groups' outlines, just inside them.
fn outline(
    rgb: &mut [u8],
    s: &Sampled,
    member: &[Option<u8>],
    groups: &[(crate::labels::Group, [f32; 3])],
) {
    let (w, h) = (s.w, s.h);
    for y in 0..h {
        for x in 0..w {
            let Some(g) = member[y * w + x] else {
                continue;
            };
            let edge = s
                .neighbours(x, y)
                .iter()
                .any(|n| n.is_none_or(|n| member[n] != Some(g)));
            if edge {
                let c = groups[usize::from(g)].1.map(srgb);
                rgb[(y * w + x) * 3..(y * w + x) * 3 + 3].copy_from_slice(&c);
            }
        }
    }
}

/// A yellow cross, 13 pixels wide, at pixel `(x, y)` of the `w` x `h` picture `rgb` (what
/// of it falls within).
fn mark(rgb: &mut [u8], (w, h): (u32, u32), (x, y): (f64, f64)) {
    const ARM: i64 = 6;
    // Far beyond the picture: nothing to draw (and no sum to overflow).
    let far = f64::from(w.max(h)) + 2.0 * ARM as f64;
    if !(x.abs() <= far && y.abs() <= far) {
        return;
    }
    let (cx, cy) = (x as i64, y as i64);
    let mut put = |px: i64, py: i64| {
        if (0..i64::from(w)).contains(&px) && (0..i64::from(h)).contains(&py) {
            let i = (py as usize * w as usize + px as usize) * 3;
            rgb[i..i + 3].copy_from_slice(&[0xFF, 0xD7, 0x00]);
        }
    };
    for d in -ARM..=ARM {
        if d.abs() > 1 {
            put(cx + d, cy);
            put(cx, cy + d);
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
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
        let s = sample(&v, DVec3::new(1.5, 1.0, 1.0), (r, u), 1.0, None, false).unwrap();
        assert_eq!((s.w, s.h), (4, 3));
        assert_eq!(s.values[0], Some(1.0));
        assert_eq!(s.values[3], Some(301.0));
        assert_eq!(s.values[2 * 4], Some(21.0));
        // Coronal at j = 2: superior (k = 1) at the top.
        let (r, u, _) = Plane::Coronal.axes();
        let s = sample(&v, DVec3::new(1.5, 2.0, 0.5), (r, u), 1.0, None, false).unwrap();
        assert_eq!((s.w, s.h), (4, 2));
        assert_eq!(s.values[..4], [21.0, 121.0, 221.0, 321.0].map(Some));
        // Sagittal at i = 3: anterior (j = 0) on the left, superior on top.
        let (r, u, _) = Plane::Sagittal.axes();
        let s = sample(&v, DVec3::new(3.0, 1.0, 0.5), (r, u), 1.0, None, false).unwrap();
        assert_eq!((s.w, s.h), (3, 2));
        assert_eq!(s.values[..3], [301.0, 311.0, 321.0].map(Some));
        // A flipped volume (x running to the patient's right) shows the patient alike.
        let flipped = ramp(DAffine3::from_scale(DVec3::new(-1.0, 1.0, 1.0)));
        let (r, u, _) = Plane::Axial.axes();
        let s = sample(
            &flipped,
            DVec3::new(-1.5, 1.0, 1.0),
            (r, u),
            1.0,
            None,
            false,
        )
        .unwrap();
        assert_eq!(s.values[0], Some(301.0));
        assert_eq!(s.values[3], Some(1.0));
    }

    #[test]
    fn an_extent_is_a_square_about_the_point() {
        let v = ramp(DAffine3::IDENTITY);
        let (r, u, _) = Plane::Axial.axes();
        let s = sample(&v, DVec3::new(2.0, 1.0, 0.0), (r, u), 1.0, Some(2.0), false).unwrap();
        assert_eq!((s.w, s.h), (3, 3));
        // x 1..=3 from the left, y 0..=2 from the top (anterior), z 0.
        assert_eq!(s.values[..3], [100.0, 200.0, 300.0].map(Some));
        assert_eq!(s.values[6..], [120.0, 220.0, 320.0].map(Some));
        // Beyond the volume: nothing.
        let s = sample(&v, DVec3::new(3.0, 1.0, 0.0), (r, u), 1.0, Some(2.0), false).unwrap();
        assert_eq!(s.values[2], None);
    }

    #[test]
    fn between_voxels_the_interpolant_or_the_nearest_voxel_is_drawn() {
        let v = ramp(DAffine3::IDENTITY);
        let (r, u, _) = Plane::Axial.axes();
        // Pixels at x 1 and 2, y 0.5 (the top row, anterior) and 1.5, z 0.5: half a voxel
        // off in y and z, the mean of the neighbours (trilinear), or the nearest voxel,
        // ties rounded away from zero.
        let at = DVec3::new(1.5, 1.0, 0.5);
        let s = sample(&v, at, (r, u), 1.0, Some(1.0), false).unwrap();
        assert_eq!((s.w, s.h), (2, 2));
        assert_eq!(s.values, [105.5, 205.5, 115.5, 215.5].map(Some));
        let s = sample(&v, at, (r, u), 1.0, Some(1.0), true).unwrap();
        assert_eq!(s.values, [111.0, 211.0, 121.0, 221.0].map(Some));
    }

    #[test]
    fn a_lone_image_is_drawn_and_nan_is_no_value() {
        // One image of 4 x 2, its last voxel NaN (which, as in the renderers, makes its
        // cells' interpolant NaN: no value there).
        let mut data: Vec<f32> = (0..8).map(|i| i as f32).collect();
        data[3] = f32::NAN;
        let v: AnyVolume = Volume::new([4, 2, 1], data, DAffine3::IDENTITY)
            .unwrap()
            .into();
        let (r, u, _) = Plane::Axial.axes();
        let s = sample(&v, DVec3::new(1.5, 0.5, 0.0), (r, u), 1.0, None, false).unwrap();
        assert_eq!((s.w, s.h), (4, 2));
        let values = [
            Some(0.0),
            Some(1.0),
            None,
            None,
            Some(4.0),
            Some(5.0),
            None,
            None,
        ];
        assert_eq!(s.values, values);
        // The nearest voxel: only the NaN one itself is none.
        let s = sample(&v, DVec3::new(1.5, 0.5, 0.0), (r, u), 1.0, None, true).unwrap();
        assert_eq!(s.values[2..4], [Some(2.0), None]);
        // The voxels' half-voxel extent counts, beyond it nothing.
        let s = sample(&v, DVec3::new(1.5, 0.5, 0.4), (r, u), 1.0, None, false).unwrap();
        assert_eq!(s.values[0], Some(0.0));
        let s = sample(&v, DVec3::new(1.5, 0.5, 0.6), (r, u), 1.0, None, false).unwrap();
        assert!(s.values.iter().all(Option::is_none));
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
            origin: DVec3::ZERO,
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
        assert_eq!(window(None, None, &values).0, (1.0, 99.0));
        assert_eq!(
            window(Some((40.0, 400.0)), None, &values).0,
            (-160.0, 240.0)
        );
        // A file's window unless one is given.
        assert_eq!(window(None, Some((0.0, 10.0)), &values).0, (-5.0, 5.0));
        assert_eq!(
            window(Some((40.0, 400.0)), Some((0.0, 10.0)), &values).0,
            (-160.0, 240.0)
        );
        assert_eq!(window(None, None, &[Some(7.0)]).0, (6.5, 7.5));
        assert_eq!(window(None, None, &[None]).0, (-0.5, 0.5));
    }
}
