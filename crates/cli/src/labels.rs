//! `render --label`: a segmentation (a label map: FreeSurfer's `aseg.mgz`, an atlas such as
//! AAL, TotalSegmentator's NIfTI) drawn as surfaces, each group of labels in its own colour.
//!
//! Thresholds cannot do this: a ray from outside crosses the lowest threshold first whatever
//! label it meets, so every label would take the first threshold's colour, and a label
//! between two others cannot be singled out by a range. Each group instead becomes a mask of
//! its own (1 where a voxel holds one of its labels, else 0), rendered at 0.5, the surface
//! halfway between the label's voxel centres and its neighbours', as a binary segmentation
//! is usually drawn; the nearest hit of the groups' frames is kept per pixel.

use crate::args::usage;
use anyhow::Result;
use firsthit_core::{AnyVolume, Volume, glam::DVec3};
use firsthit_pipeline::{Choice, Frame, MinMaxOctree, Progress, prepare, render_prepared};
use rayon::prelude::*;
use std::path::Path;

/// The most `--label` groups: each costs a byte per voxel and an octree.
pub const MAX_GROUPS: usize = 16;

/// The groups' default colours (sRGB), one for each of [`MAX_GROUPS`], told apart on the
/// dark background (found by a review: the thresholds' five colours cycled, so that groups
/// 1, 6, 11 and 16 looked alike).
const PALETTE: [[u8; 3]; MAX_GROUPS] = [
    [0xE8, 0xD5, 0xB0], // ivory
    [0xD9, 0x53, 0x4F], // red
    [0x5B, 0x9B, 0xD5], // blue
    [0x70, 0xAD, 0x47], // green
    [0xF0, 0xA0, 0x30], // orange
    [0xA7, 0x7B, 0xCA], // purple
    [0x4D, 0xC3, 0xC8], // cyan
    [0xE3, 0x77, 0xC2], // pink
    [0xC9, 0xC9, 0x3A], // olive
    [0x9C, 0x6B, 0x4E], // brown
    [0x30, 0x70, 0xD0], // deep blue
    [0xB0, 0xE0, 0x70], // lime
    [0xF0, 0x80, 0x80], // salmon
    [0xC0, 0x40, 0xF0], // violet
    [0x30, 0x90, 0x50], // dark green
    [0xA0, 0xA0, 0xA0], // grey
];

/// [`PALETTE`] in linear light, as shading takes colours.
pub fn palette() -> Vec<[f32; 3]> {
    PALETTE.iter().map(|c| c.map(crate::args::linear)).collect()
}

/// The labels of one `--label`: integers and inclusive ranges of them, and names to be
/// looked up in a label table (`--label-names`), as given.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Group {
    /// Inclusive ranges, each `lo <= hi`.
    ranges: Vec<(i64, i64)>,
    /// Names not yet looked up.
    names: Vec<String>,
    /// The first label given: its number, or its name's first number once looked up.
    first: Option<i64>,
    /// As typed, for messages.
    pub text: String,
}

/// The longest label table read (FreeSurfer's own LUT is under 1 MB).
const MAX_TABLE_BYTES: u64 = 16 << 20;

/// A label's number, name and colour (sRGB bytes, where its line gives one).
pub type Entry = (i64, String, Option<[u8; 3]>);

/// A label table (`--label-names FILE`): a label's number, its name and perhaps its colour
/// per line, as FreeSurfer's `FreeSurferColorLUT.txt` and 3D Slicer's colour tables
/// (`17 Left-Hippocampus 220 216 20 0`), MRIcron's atlas tables (`37 Hippocampus_L 4101`)
/// and ITK-SNAP's label descriptions (`17 220 216 20 1 1 1 "Left-Hippocampus"`) write them;
/// `#` starts a comment.
#[derive(Debug, Clone, Default)]
pub struct Table {
    pub entries: Vec<Entry>,
    /// Each number's first entry (found by a review: a scan per label was quadratic).
    index: std::collections::HashMap<i64, usize>,
}

impl Table {
    /// Reads `path`, refusing, with its line, a line whose first word is not a label's
    /// number or that names none.
    pub fn read(path: &Path) -> Result<Table> {
        use std::io::Read;
        let shown = path.display();
        let file =
            std::fs::File::open(path).map_err(|e| anyhow::anyhow!("--label-names {shown}: {e}"))?;
        let mut bytes = Vec::new();
        file.take(MAX_TABLE_BYTES + 1)
            .read_to_end(&mut bytes)
            .map_err(|e| anyhow::anyhow!("--label-names {shown}: {e}"))?;
        if bytes.len() as u64 > MAX_TABLE_BYTES {
            anyhow::bail!(
                "--label-names {shown}: longer than {MAX_TABLE_BYTES} bytes: no label table"
            );
        }
        let text = String::from_utf8_lossy(&bytes);
        // A byte-order mark, as some editors save one (found by a review).
        let text = text.strip_prefix('\u{feff}').unwrap_or(&text);
        let mut entries = Vec::new();
        for (n, line) in text.lines().enumerate() {
            let line = line.split('#').next().unwrap_or("").trim();
            if line.is_empty() {
                continue;
            }
            let bad = |why: &str| {
                anyhow::anyhow!("--label-names {shown}: line {}: {why}: {line:?}", n + 1)
            };
            let mut words = line.split_whitespace();
            let number: i64 = words
                .next()
                .and_then(|w| w.parse().ok())
                .ok_or_else(|| bad("its first word is not a label's number"))?;
            let byte = |w: &str| w.parse::<u8>().ok();
            let (name, color) = if let (Some(a), Some(b)) = (line.find('"'), line.rfind('"')) {
                // ITK-SNAP: the name quoted last, the colour the three words after the number.
                let rgb: Vec<u8> = line[..a]
                    .split_whitespace()
                    .skip(1)
                    .take(3)
                    .filter_map(byte)
                    .collect();
                let name = line.get(a + 1..b).unwrap_or("").trim().to_string();
                (name, <[u8; 3]>::try_from(rgb).ok())
            } else {
                let name = words.next().unwrap_or("").to_string();
                let rest: Vec<&str> = words.collect();
                // Three bytes after the name (and perhaps an alpha): a colour; MRIcron's
                // single code after it is none.
                let rgb: Option<Vec<u8>> =
                    (rest.len() >= 3).then(|| rest[..3].iter().filter_map(|w| byte(w)).collect());
                (name, rgb.and_then(|v| <[u8; 3]>::try_from(v).ok()))
            };
            if name.is_empty() {
                return Err(bad("it names no label"));
            }
            entries.push((number, name, color));
        }
        if entries.is_empty() {
            anyhow::bail!("--label-names {shown}: no label in it");
        }
        let mut index = std::collections::HashMap::new();
        for (i, e) in entries.iter().enumerate() {
            index.entry(e.0).or_insert(i);
        }
        Ok(Table { entries, index })
    }

    /// The entry of label `number`, if the table has one.
    pub fn of(&self, number: i64) -> Option<&Entry> {
        self.index.get(&number).map(|&i| &self.entries[i])
    }

    /// The numbers of the labels named `name`, in any case.
    /// The colour (linear) the table gives `group`'s first label, if any.
    pub fn color(&self, group: &Group) -> Option<[f32; 3]> {
        let rgb = self.of(group.first()?)?.2?;
        Some(rgb.map(crate::args::linear))
    }

    fn numbers(&self, name: &str) -> Vec<i64> {
        self.entries
            .iter()
            .filter(|e| e.1.eq_ignore_ascii_case(name))
            .map(|e| e.0)
            .collect()
    }
}

/// The largest label magnitude taken: beyond it f32 samples no longer hold every integer.
pub const MAX_LABEL: i64 = 1 << 24;

/// Parses `--label`'s value: labels and ranges, comma-separated (`37`, `37,38`, `1-34`,
/// `-2`, `-5--3`).
pub fn parse_group(s: &str) -> Result<Group, String> {
    let number = |w: &str| -> Result<i64, String> {
        let w = w.trim();
        let digits = w.strip_prefix('-').unwrap_or(w);
        let beyond = || format!("{w} is beyond the labels taken, -{MAX_LABEL}..={MAX_LABEL}");
        let v: i64 = w.parse().map_err(|_| {
            // Found by a review: 20 digits were called no whole number.
            if !digits.is_empty() && digits.bytes().all(|b| b.is_ascii_digit()) {
                beyond()
            } else {
                format!("{w:?} is not a whole number (a label)")
            }
        })?;
        // Found by a review: `abs` wrapped i64::MIN round to itself.
        if v.unsigned_abs() > MAX_LABEL as u64 {
            return Err(format!(
                "{v} is beyond the labels taken, -{MAX_LABEL}..={MAX_LABEL}"
            ));
        }
        Ok(v)
    };
    let mut ranges = Vec::new();
    let mut names = Vec::new();
    // The first item's number; a name first is looked up in `resolved`.
    let mut first = None;
    for (k, item) in s.split(',').enumerate() {
        let item = item.trim();
        if item.is_empty() {
            return Err(format!(
                "{s:?}: an empty label; give labels as 3 or 3,7 or 1-34"
            ));
        }
        // Anything but a number or a range of them is a name: Left-Hippocampus, and also
        // FreeSurfer's 3rd-Ventricle (found by a review: read as the number 3rd), or ITK-SNAP's
        // names with spaces.
        if !number_or_range(item) {
            names.push(item.to_string());
            continue;
        }
        // A range's dash: one after the first character (which may be a minus sign).
        let dash = item
            .char_indices()
            .skip(1)
            .find(|&(i, c)| c == '-' && !item[..i].ends_with('-'))
            .map(|(i, _)| i);
        let (lo, hi) = match dash {
            Some(i) => (number(&item[..i])?, number(&item[i + 1..])?),
            None => {
                let v = number(item)?;
                (v, v)
            }
        };
        if lo > hi {
            return Err(format!("{item:?}: the range runs down ({lo} > {hi})"));
        }
        if k == 0 {
            first = Some(lo);
        }
        ranges.push((lo, hi));
    }
    Ok(Group {
        ranges: merged(ranges),
        first,
        names,
        text: s.trim().to_string(),
    })
}

/// Whether `item` is a whole number (`37`, `-3`) or a range of them (`1-34`, `-5--3`), spaces
/// about the dash allowed.
fn number_or_range(item: &str) -> bool {
    let t: String = item.chars().filter(|c| !c.is_whitespace()).collect();
    let int = |s: &str| {
        let d = s.strip_prefix('-').unwrap_or(s);
        !d.is_empty() && d.bytes().all(|b| b.is_ascii_digit())
    };
    int(&t)
        || t.char_indices()
            .skip(1)
            .any(|(i, c)| c == '-' && int(&t[..i]) && int(&t[i + 1..]))
}

/// Whether a name looks like a number gone wrong (`2.5`, `3-x`, `1-`): said so where no
/// table could name it.
fn numberish(name: &str) -> bool {
    let d = name.strip_prefix('-').unwrap_or(name);
    d.starts_with(|c: char| c.is_ascii_digit())
}

/// `ranges` sorted and those that overlap or touch joined, so that a value is looked up by
/// bisection (found by a review: thousands of labels were scanned one by one per voxel).
fn merged(mut ranges: Vec<(i64, i64)>) -> Vec<(i64, i64)> {
    ranges.sort_unstable();
    let mut out: Vec<(i64, i64)> = Vec::with_capacity(ranges.len());
    for (lo, hi) in ranges {
        match out.last_mut() {
            Some(last) if lo <= last.1.saturating_add(1) => last.1 = last.1.max(hi),
            _ => out.push((lo, hi)),
        }
    }
    out
}

impl Group {
    /// The group with its names looked up in `table` (read from `path`), each a label of its
    /// own; refused where a name is given without a table, or is not in it.
    pub fn resolved(&self, table: Option<(&Table, &Path)>) -> Result<Group, String> {
        if self.names.is_empty() {
            return Ok(self.clone());
        }
        let Some((table, path)) = table else {
            let name = &self.names[0];
            return Err(if numberish(name) {
                format!(
                    "--label {}: {name:?} is not a whole number (a label) or a range of them (nor, without --label-names FILE, a name)",
                    self.text
                )
            } else {
                format!(
                    "--label {}: {name:?} is a name: give --label-names FILE, a label table that names it",
                    self.text
                )
            });
        };
        let mut ranges = self.ranges.clone();
        let mut first = self.first;
        for name in &self.names {
            let numbers = table.numbers(name);
            if first.is_none() {
                first = numbers.first().copied();
            }
            if numbers.is_empty() {
                let lower = name.to_ascii_lowercase();
                let like: Vec<&str> = table
                    .entries
                    .iter()
                    .map(|e| e.1.as_str())
                    .filter(|n| n.to_ascii_lowercase().contains(&lower))
                    .take(5)
                    .collect();
                let hint = if like.is_empty() {
                    String::new()
                } else {
                    format!(" (it names {})", like.join(", "))
                };
                return Err(format!(
                    "--label {}: no label of {} is named {name:?}{hint}",
                    self.text,
                    path.display()
                ));
            }
            ranges.extend(numbers.into_iter().map(|n| (n, n)));
        }
        Ok(Group {
            ranges: merged(ranges),
            names: Vec::new(),
            first,
            text: self.text.clone(),
        })
    }

    /// Whether a voxel of physical value `v` holds one of the labels: `v` rounded to the
    /// nearest whole number, halves to even as NumPy rounds them (a float label map, or one
    /// scaled, holds them within rounding).
    pub fn holds(&self, v: f32) -> bool {
        if !v.is_finite() {
            return false;
        }
        let r = f64::from(v).round_ties_even();
        if r.abs() > MAX_LABEL as f64 {
            return false;
        }
        let r = r as i64;
        // The last range starting at or below r.
        let i = self.ranges.partition_point(|&(lo, _)| lo <= r);
        i > 0 && r <= self.ranges[i - 1].1
    }

    /// The group's first label as given (whose colour a table gives it).
    pub fn first(&self) -> Option<i64> {
        self.first
    }
}

/// The mask of `group` in `volume`: a u8 volume on the same grid, 1 where a voxel holds one
/// of its labels, else 0; and how many voxels do.
pub fn mask(volume: &AnyVolume, group: &Group) -> Result<(AnyVolume, u64)> {
    // Integer samples looked up in a table of every value their type holds, from `lo`, each
    // sample's place in it `index`.
    fn by_table<T: Copy + Sync>(
        samples: &[T],
        group: &Group,
        lo: i64,
        len: usize,
        index: impl Fn(T) -> usize + Sync,
    ) -> Vec<u8> {
        let table: Vec<bool> = (0..len)
            .map(|i| group.holds((lo + i as i64) as f32))
            .collect();
        samples
            .par_iter()
            .map(|&s| u8::from(table[index(s)]))
            .collect()
    }
    let data: Vec<u8> = match volume {
        AnyVolume::U8(v) => by_table(v.samples(), group, 0, 256, usize::from),
        AnyVolume::U16(v) => by_table(v.samples(), group, 0, 65536, usize::from),
        AnyVolume::I16(v) => by_table(v.samples(), group, -32768, 65536, |s| {
            (i32::from(s) + 32768) as usize
        }),
        AnyVolume::F32(v) => v
            .samples()
            .par_iter()
            .map(|&s| u8::from(group.holds(s)))
            .collect(),
    };
    firsthit_core::with_volume!(volume, v => {
        let count = data.par_iter().map(|&b| u64::from(b)).sum();
        let mask = Volume::new(v.dims(), data, v.voxel_to_world())?;
        Ok((mask.into(), count))
    })
}

/// The box of voxel indices (first, last) where `mask` is set, `None` where it nowhere is.
pub fn bounds(mask: &AnyVolume) -> Option<([usize; 3], [usize; 3])> {
    let AnyVolume::U8(m) = mask else {
        return None;
    };
    let [nx, ny, _] = m.dims();
    let slice = nx * ny;
    if slice == 0 {
        return None;
    }
    m.samples()
        .par_chunks(slice)
        .enumerate()
        .filter_map(|(z, s)| {
            let (mut lo, mut hi) = ([usize::MAX; 2], [0usize; 2]);
            for (i, _) in s.iter().enumerate().filter(|(_, b)| **b != 0) {
                let (x, y) = (i % nx, i / nx);
                lo = [lo[0].min(x), lo[1].min(y)];
                hi = [hi[0].max(x), hi[1].max(y)];
            }
            (lo[0] != usize::MAX).then_some(([lo[0], lo[1], z], [hi[0], hi[1], z]))
        })
        .reduce_with(|(a, b), (c, d)| {
            (
                std::array::from_fn(|k| a[k].min(c[k])),
                std::array::from_fn(|k| b[k].max(d[k])),
            )
        })
}

/// A group's mask, the threshold its surface is drawn at, and its octree (for the
/// cell-based renderer).
#[derive(Debug)]
pub struct Layer {
    pub mask: AnyVolume,
    pub iso: f32,
    pub octree: Option<MinMaxOctree>,
}

/// `mask` (0 and 1) smoothed `passes` times by a 1-2-1 filter along each axis in turn (the
/// edges repeated beyond the volume), as 0..=255, to be drawn at 127.5: a rounder surface
/// about where the mask's is, but a part one voxel thin fades below the threshold and is
/// lost. `None` for no passes.
pub fn smooth(mask: &AnyVolume, passes: u32) -> Result<Option<AnyVolume>> {
    if passes == 0 {
        return Ok(None);
    }
    let AnyVolume::U8(m) = mask else {
        anyhow::bail!("a label mask is u8");
    };
    let dims = m.dims();
    let mut field: Vec<f32> = m.samples().iter().map(|&b| f32::from(b) * 255.0).collect();
    let [nx, ny, nz] = dims;
    let slice = nx * ny;
    let mut out = vec![0.0f32; field.len()];
    // One filter: the value before, at and after each sample along the axis, the edge's own
    // where there is none.
    let filter = |b: f32, c: f32, a: f32| 0.25 * b + 0.5 * c + 0.25 * a;
    for _ in 0..passes {
        for axis in 0..3 {
            if slice == 0 {
                break;
            }
            let f = &field;
            // A slice of z at a time, in parallel, its rows walked without a division.
            out.par_chunks_mut(slice).enumerate().for_each(|(z, o)| {
                let base = z * slice;
                match axis {
                    0 => {
                        for y in 0..ny {
                            let row = base + y * nx;
                            for x in 0..nx {
                                let before = row + x.saturating_sub(1);
                                let after = row + (x + 1).min(nx - 1);
                                o[y * nx + x] = filter(f[before], f[row + x], f[after]);
                            }
                        }
                    }
                    1 => {
                        for y in 0..ny {
                            let row = base + y * nx;
                            let before = base + y.saturating_sub(1) * nx;
                            let after = base + (y + 1).min(ny - 1) * nx;
                            for x in 0..nx {
                                o[y * nx + x] = filter(f[before + x], f[row + x], f[after + x]);
                            }
                        }
                    }
                    _ => {
                        let before = z.saturating_sub(1) * slice;
                        let after = (z + 1).min(nz - 1) * slice;
                        for (i, o) in o.iter_mut().enumerate() {
                            *o = filter(f[before + i], f[base + i], f[after + i]);
                        }
                    }
                }
            });
            std::mem::swap(&mut field, &mut out);
        }
    }
    let data: Vec<u8> = field
        .iter()
        .map(|&v| v.round().clamp(0.0, 255.0) as u8)
        .collect();
    Ok(Some(Volume::new(dims, data, m.voxel_to_world())?.into()))
}

/// One frame of `layers` from `camera`: each mask rendered at 0.5, the nearest hit kept per
/// pixel, its `iso` the index of its group (so that the palette colours groups); the counts
/// and times summed, the rays per pixel too, the pixels hit those of the whole.
pub fn render_layers<'a>(
    choice: Choice,
    layers: impl IntoIterator<Item = &'a Layer>,
    camera: &firsthit_core::Camera,
    progress: &dyn Progress,
) -> Result<Frame> {
    let mut whole: Option<Frame> = None;
    for (g, layer) in layers.into_iter().enumerate() {
        let iso = firsthit_core::IsoSet::new(&[layer.iso])?;
        let mut frame = render_prepared(
            choice,
            &layer.mask,
            layer.octree.as_ref(),
            &iso,
            camera,
            progress,
        )?;
        // At most MAX_GROUPS groups: the index fits.
        let index = g as u8;
        for hit in frame.hits.pixels_mut().iter_mut().flatten() {
            hit.iso = index;
        }
        match whole.as_mut() {
            None => whole = Some(frame),
            Some(w) => merge(w, &frame),
        }
    }
    let mut whole = whole.ok_or_else(|| anyhow::anyhow!("--label: no group to render"))?;
    whole.stats.pixels_hit = whole.hits.pixels().iter().filter(|h| h.is_some()).count() as u64;
    Ok(whole)
}

/// `frame` into `whole`: the nearer hit per pixel, counts and times added.
fn merge(whole: &mut Frame, frame: &Frame) {
    for (w, f) in whole.hits.pixels_mut().iter_mut().zip(frame.hits.pixels()) {
        if let Some(f) = f
            && w.is_none_or(|w| f.t < w.t)
        {
            *w = Some(*f);
        }
    }
    if let (Some(w), Some(f)) = (whole.rays_per_pixel.as_mut(), &frame.rays_per_pixel) {
        for (a, b) in w.pixels_mut().iter_mut().zip(f.pixels()) {
            *a = a.saturating_add(*b);
        }
    }
    let (s, o) = (&mut whole.stats, &frame.stats);
    s.add_counts(o);
    s.seconds += o.seconds;
    s.octree_seconds += o.octree_seconds;
    s.raster_seconds += o.raster_seconds;
    s.rays_seconds += o.rays_seconds;
    s.est_seconds += o.est_seconds;
    s.holes_seconds += o.holes_seconds;
}

/// How messages name a group and its smoothing: as `render`'s flags (`--label 17`,
/// `--smooth 2`) or as `view`'s groups and command (`group 17`, `smooth 2`).
#[derive(Debug, Clone, Copy)]
pub struct Named {
    pub group: &'static str,
    pub smooth: &'static str,
}

/// `render`'s flags.
pub const FLAGS: Named = Named {
    group: "--label",
    smooth: "--smooth",
};

/// `--label`'s flags checked as `render` and `view` take them, before any volume is read: at
/// most [`MAX_GROUPS`] groups, the table read and the groups' names looked up in it;
/// `--smooth` only with groups, and `--label-names` too unless `later` (view's `label`
/// command names groups later).
pub fn checked(
    groups: &[Group],
    smooth: u32,
    names: Option<&Path>,
    later: bool,
) -> Result<(Vec<Group>, Option<Table>)> {
    if smooth > 0 && groups.is_empty() {
        return Err(usage(
            "--smooth smooths the masks of --label groups: it needs --label",
        ));
    }
    if groups.len() > MAX_GROUPS {
        return Err(usage(format!(
            "--label given {} times: at most {MAX_GROUPS} groups (each costs a byte per voxel); put labels in one group as --label 3,7,10-12",
            groups.len(),
        )));
    }
    let table = match names {
        Some(path) if groups.is_empty() && !later => {
            return Err(usage(format!(
                "--label-names {} names the labels of --label: it needs --label",
                path.display()
            )));
        }
        Some(path) => Some(Table::read(path)?),
        None => None,
    };
    let resolved = groups
        .iter()
        .map(|g| g.resolved(table.as_ref().zip(names)))
        .collect::<Result<_, String>>()
        .map_err(usage)?;
    Ok((resolved, table))
}

/// A group found in a volume: its mask, how many voxels hold it, and the box of their
/// indices (first, last).
#[derive(Debug)]
pub struct Found {
    pub mask: AnyVolume,
    pub voxels: u64,
    pub bounds: ([usize; 3], [usize; 3]),
}

/// `group` in `volume` (named `name`); refused where no voxel holds it, naming the values
/// there are and the group as `named` says.
pub fn find(volume: &AnyVolume, name: &str, group: &Group, named: Named) -> Result<Found> {
    let (mask, voxels) = mask(volume, group)?;
    let Some(bounds) = bounds(&mask) else {
        let (lo, hi) = firsthit_core::with_volume!(volume, v => v.value_range());
        return Err(usage(format!(
            "{} {}: no voxel of {name} holds that label (its values run {} .. {}; `firsthit info --labels` lists a label map's labels)",
            named.group,
            group.text,
            crate::plot::number_label(lo),
            crate::plot::number_label(hi)
        )));
    };
    Ok(Found {
        mask,
        voxels,
        bounds,
    })
}

/// The world corners of the box of all the voxels of groups found in `volume` with these
/// `bounds`, half a voxel round their centres (a lone voxel has a box): what the default
/// views frame.
pub fn framed<'a>(
    volume: &AnyVolume,
    bounds: impl IntoIterator<Item = &'a ([usize; 3], [usize; 3])>,
) -> [DVec3; 8] {
    let (mut lo, mut hi) = ([usize::MAX; 3], [0usize; 3]);
    for (a, b) in bounds {
        for k in 0..3 {
            lo[k] = lo[k].min(a[k]);
            hi[k] = hi[k].max(b[k]);
        }
    }
    firsthit_pipeline::experiments::box_corners(
        volume,
        lo.map(|i| i as f64 - 0.5),
        hi.map(|i| i as f64 + 0.5),
    )
}

/// The layer `group`'s `mask` is drawn from: smoothed `smooth` times (drawn at 127.5) or not
/// (at 0.5), with its octree; refused where smoothing leaves it below its threshold
/// everywhere (the group and smoothing named as `named` says).
pub fn layer(
    choice: Choice,
    mask: AnyVolume,
    group: &Group,
    smooth: u32,
    named: Named,
) -> Result<Layer> {
    let (mask, iso) = match self::smooth(&mask, smooth)? {
        Some(smoothed) => (smoothed, 127.5),
        None => (mask, 0.5),
    };
    let (_, top) = firsthit_core::with_volume!(&mask, v => v.value_range());
    if top < iso {
        return Err(usage(format!(
            "{} {} {} {smooth}: the smoothed mask nowhere reaches half way ({top} of 255 at most): the group's parts are too thin for it; give a smaller {}",
            named.group, group.text, named.smooth, named.smooth
        )));
    }
    let octree = prepare(choice, &mask)?;
    Ok(Layer { mask, iso, octree })
}

/// The colours (linear) the `groups` are drawn in: each group its own of `given` (`--color`),
/// else its first label's colour in `table`, else the first default colour no group has yet
/// (found by a review: one `--color` for three groups overrode the table, and without a
/// table it coloured them all; a group added on view's page after one was left out took a
/// colour another had).
pub fn colors(groups: &[Group], table: Option<&Table>, given: &[[f32; 3]]) -> Vec<[f32; 3]> {
    let own: Vec<Option<[f32; 3]>> = groups
        .iter()
        .enumerate()
        .map(|(i, g)| given.get(i).copied().or_else(|| table?.color(g)))
        .collect();
    fill(&own, &palette())
}

/// Each surface's colour: its `own` where it has one, else the first of `defaults` that no
/// surface has yet (the defaults cycled once all are taken).
pub fn fill(own: &[Option<[f32; 3]>], defaults: &[[f32; 3]]) -> Vec<[f32; 3]> {
    let mut free = defaults
        .iter()
        .filter(|c| !own.contains(&Some(**c)))
        .copied()
        .collect::<Vec<_>>()
        .into_iter();
    own.iter()
        .enumerate()
        .map(|(i, c)| c.unwrap_or_else(|| free.next().unwrap_or(defaults[i % defaults.len()])))
        .collect()
}

/// The names `table` gives the labels of `group`.
pub fn names<'a>(table: &'a Table, group: &Group) -> Vec<&'a str> {
    table
        .entries
        .iter()
        .filter(|e| group.holds(e.0 as f32))
        .map(|e| e.1.as_str())
        .collect()
}

impl Layer {
    /// Whether the layer's surface encloses the point `p` (world mm).
    pub fn holds(&self, p: DVec3) -> bool {
        crate::render::value_at(&self.mask, p).is_some_and(|v| v > self.iso)
    }

    /// Whether the layer holds every corner of its volume: the background, or a label
    /// filling the volume, whose surface is much of the volume's own box.
    pub fn holds_corners(&self) -> bool {
        firsthit_pipeline::experiments::corners(&self.mask)
            .iter()
            .all(|&c| self.holds(c))
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn labels_and_ranges_are_read_and_bad_ones_refused() {
        let g = parse_group("37, 38,40-42").unwrap();
        for (v, holds) in [
            (37.0, true),
            (38.0, true),
            (39.0, false),
            (40.0, true),
            (41.6, true),
            (42.4, true),
            (42.5, true),
            (43.5, false),
            (36.5, false),
            (37.5, true),
            (f32::NAN, false),
            (f32::INFINITY, false),
        ] {
            assert_eq!(g.holds(v), holds, "{v}");
        }
        let neg = parse_group("-5--3,-1").unwrap();
        assert!(neg.holds(-4.0) && neg.holds(-1.0) && !neg.holds(-2.0) && !neg.holds(3.0));
        // A range as wide as the labels taken costs nothing (it is not listed out).
        assert!(parse_group("0-16777216").unwrap().holds(123_456.0));
        // Ranges that overlap or touch are joined, the rest kept apart, whatever the order.
        let g = parse_group("9-12,1,3,2,5-7,6-8,20").unwrap();
        assert_eq!(g.ranges, vec![(1, 3), (5, 12), (20, 20)]);
        for v in 0..=21 {
            let want = (1..=3).contains(&v) || (5..=12).contains(&v) || v == 20;
            assert_eq!(g.holds(v as f32), want, "{v}");
        }
        assert_eq!(g.first(), Some(9), "the first given, not the least");
        // Thousands of labels: one range.
        let many: Vec<String> = (1000..=6000).map(|l| l.to_string()).collect();
        assert_eq!(
            parse_group(&many.join(",")).unwrap().ranges,
            vec![(1000, 6000)]
        );
        assert_eq!(parse_group(" 37 , 38 ").unwrap().text, "37 , 38");
        for (bad, needle) in [
            ("", "an empty label"),
            ("3,,4", "an empty label"),
            ("x y", "\"x y\" is a name: give --label-names FILE"),
            ("3-x", "\"3-x\" is not a whole number"),
            ("2.5", "\"2.5\" is not a whole number"),
            ("9-3", "the range runs down (9 > 3)"),
            ("1-", "\"1-\" is not a whole number"),
            ("99999999999", "beyond the labels taken"),
            ("99999999999999999999", "beyond the labels taken"),
            // Found by a review: i64::MIN's abs wrapped round to itself.
            ("-9223372036854775808--1", "beyond the labels taken"),
            ("-16777217", "beyond the labels taken"),
        ] {
            // Refused as it is read, or (a name, with no table to look it up in) after.
            let e = parse_group(bad).and_then(|g| g.resolved(None)).unwrap_err();
            assert!(e.contains(needle), "{bad:?}: {e}");
        }
    }

    #[test]
    fn smoothing_spreads_a_mask_as_its_filter_does_and_keeps_a_thick_part() {
        // A 7^3 mask of a 3^3 cube at the centre, smoothed once: each axis 1-2-1 in turn.
        let n = 7;
        let data: Vec<u8> = (0..n * n * n)
            .map(|i| {
                let (x, y, z) = (i % n, (i / n) % n, i / (n * n));
                u8::from([x, y, z].iter().all(|c| (2..5).contains(c)))
            })
            .collect();
        let volume: AnyVolume = Volume::new([n; 3], data, firsthit_core::glam::DAffine3::IDENTITY)
            .unwrap()
            .into();
        assert!(smooth(&volume, 0).unwrap().is_none());
        let AnyVolume::U8(s) = smooth(&volume, 1).unwrap().unwrap() else {
            panic!("u8")
        };
        // Along one axis the cube's profile 0 0 1 1 1 0 0 becomes 0 .25 .75 1 .75 .25 0.
        let profile = [0.0, 0.25, 0.75, 1.0, 0.75, 0.25, 0.0];
        for z in 0..n {
            for y in 0..n {
                for x in 0..n {
                    let want = 255.0 * profile[x] * profile[y] * profile[z];
                    let got = f64::from(s.samples()[x + n * (y + n * z)]);
                    assert!(
                        (got - want).abs() <= 0.5,
                        "({x}, {y}, {z}): {got} for {want}"
                    );
                }
            }
        }
        // The centre stays above 127.5; a lone voxel fades below it.
        assert_eq!(s.samples()[3 + n * (3 + n * 3)], 255);
        let mut lone = vec![0u8; n * n * n];
        lone[3 + n * (3 + n * 3)] = 1;
        let lone: AnyVolume = Volume::new([n; 3], lone, firsthit_core::glam::DAffine3::IDENTITY)
            .unwrap()
            .into();
        let AnyVolume::U8(l) = smooth(&lone, 1).unwrap().unwrap() else {
            panic!("u8")
        };
        assert_eq!(l.samples()[3 + n * (3 + n * 3)], 32, "255 / 8");
    }

    fn table(text: &str) -> Result<Table> {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("lut.txt");
        std::fs::write(&path, text).unwrap();
        Table::read(&path)
    }

    #[test]
    fn label_tables_of_each_kind_are_read_and_names_looked_up() {
        // FreeSurfer's LUT (colour and alpha), MRIcron's atlas table (a code, no colour),
        // ITK-SNAP's descriptions (the name quoted last), comments, blank lines and CRLF.
        let t = table(
            "#No. Label Name:   R   G   B   A\r\n\r\n\
             0   Unknown        0   0   0   0\r\n\
             17  Left-Hippocampus   220 216  20   0 # a comment\n\
             37 Hippocampus_L 4101\n\
             53    255   0   0        1  1  1    \"Right Hippo campus\"\n",
        )
        .unwrap();
        assert_eq!(
            t.entries,
            vec![
                (0, "Unknown".to_string(), Some([0, 0, 0])),
                (17, "Left-Hippocampus".to_string(), Some([220, 216, 20])),
                (37, "Hippocampus_L".to_string(), None),
                (53, "Right Hippo campus".to_string(), Some([255, 0, 0])),
            ]
        );
        let path = Path::new("lut.txt");
        let g = parse_group("left-hippocampus,HIPPOCAMPUS_L,5").unwrap();
        let r = g.resolved(Some((&t, path))).unwrap();
        assert!(r.holds(17.0) && r.holds(37.0) && r.holds(5.0) && !r.holds(53.0));
        assert_eq!(r.first(), Some(17), "the first given");
        let e = g.resolved(None).unwrap_err();
        assert!(e.contains("is a name: give --label-names FILE"), "{e}");
        let e = parse_group("Hippo")
            .unwrap()
            .resolved(Some((&t, path)))
            .unwrap_err();
        assert!(
            e.contains("no label of lut.txt is named \"Hippo\" (it names Left-Hippocampus, Hippocampus_L, Right Hippo campus)"),
            "{e}"
        );
        // A name with spaces (ITK-SNAP's), and one that starts with a digit (FreeSurfer's
        // 3rd-Ventricle: found by a review, read as the number 3rd).
        let r = parse_group("right hippo campus")
            .unwrap()
            .resolved(Some((&t, path)))
            .unwrap();
        assert!(r.holds(53.0) && !r.holds(17.0));
        let t3 = table("14 3rd-Ventricle 204 182 142 0\n").unwrap();
        let r = parse_group("3rd-ventricle")
            .unwrap()
            .resolved(Some((&t3, path)))
            .unwrap();
        assert!(r.holds(14.0) && !r.holds(3.0));
        // A byte-order mark before the first line.
        assert_eq!(
            table("\u{feff}5 Five\n").unwrap().entries,
            vec![(5, "Five".to_string(), None)]
        );
        for (bad, needle) in [
            (
                "x 1 2 3\n",
                "line 1: its first word is not a label's number: \"x 1 2 3\"",
            ),
            ("# only\n\n", "no label in it"),
            ("3\n", "line 1: it names no label"),
            ("4 \"\" 1 2 3\n", "it names no label"),
        ] {
            let e = table(bad).unwrap_err().to_string();
            assert!(e.contains(needle), "{bad:?}: {e}");
        }
    }

    /// `c` (sRGB bytes) in CIELAB (D65).
    fn lab(c: [u8; 3]) -> [f64; 3] {
        let lin = c.map(|v| {
            let v = f64::from(v) / 255.0;
            if v <= 0.04045 {
                v / 12.92
            } else {
                ((v + 0.055) / 1.055).powf(2.4)
            }
        });
        let xyz = [
            (0.4124 * lin[0] + 0.3576 * lin[1] + 0.1805 * lin[2]) / 0.95047,
            0.2126 * lin[0] + 0.7152 * lin[1] + 0.0722 * lin[2],
            (0.0193 * lin[0] + 0.1192 * lin[1] + 0.9505 * lin[2]) / 1.08883,
        ];
        let f = xyz.map(|t| {
            if t > 0.008856 {
                t.cbrt()
            } else {
                7.787 * t + 16.0 / 116.0
            }
        });
        [
            116.0 * f[1] - 16.0,
            500.0 * (f[0] - f[1]),
            200.0 * (f[1] - f[2]),
        ]
    }

    #[test]
    fn the_default_colours_are_sixteen_apart() {
        // Found by a review: a sum of byte differences let olive and yellow pass (CIELAB
        // 8 apart). Every two at least 18 apart (a just noticeable difference is about 2.3),
        // none darker than L* 45 on the dark background.
        for (i, a) in PALETTE.iter().enumerate() {
            assert!(lab(*a)[0] >= 45.0, "{a:?} too dark");
            for b in &PALETTE[i + 1..] {
                let (p, q) = (lab(*a), lab(*b));
                let d =
                    ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt();
                assert!(d >= 18.0, "{a:?} and {b:?}: {d:.1} apart");
            }
        }
        for (i, a) in PALETTE.iter().enumerate() {
            for b in &PALETTE[i + 1..] {
                let d: i32 = a
                    .iter()
                    .zip(b)
                    .map(|(&x, &y)| (i32::from(x) - i32::from(y)).abs())
                    .sum();
                assert!(d >= 60, "{a:?} and {b:?} too alike");
            }
        }
    }

    #[test]
    fn each_group_takes_its_colour_the_tables_or_its_default() {
        let groups: Vec<Group> = ["17", "53", "4", "99"]
            .iter()
            .map(|t| parse_group(t).unwrap())
            .collect();
        let defaults = palette();
        let given = [[0.5, 0.25, 0.0]];
        // Found by a review: one --color, without a table, coloured every group.
        assert_eq!(
            colors(&groups, None, &given),
            vec![given[0], defaults[0], defaults[1], defaults[2]]
        );
        let mut table = Table::default();
        for (n, rgb) in [(53, [255u8, 0, 0]), (4, [0, 0, 255])] {
            table.index.insert(n, table.entries.len());
            table.entries.push((n, format!("l{n}"), Some(rgb)));
        }
        let c = colors(&groups, Some(&table), &given);
        assert_eq!(c[0], given[0]);
        assert_eq!(c[1], [1.0, 0.0, 0.0]);
        assert_eq!(c[2], [0.0, 0.0, 1.0]);
        assert_eq!(c[3], defaults[0]);
        // Defaults another group has are passed over (view's page gives the groups kept
        // their colours when one is left out, then adds one).
        let kept = [defaults[0], defaults[2]];
        assert_eq!(
            colors(&groups[..3], None, &kept),
            vec![defaults[0], defaults[2], defaults[1]]
        );
    }

    #[test]
    fn a_mask_holds_the_groups_voxels_on_the_same_grid() {
        let affine = firsthit_core::glam::DAffine3::from_scale(DVec3::new(0.5, 1.0, 2.0));
        let data: Vec<i16> = (0..4 * 3 * 2).map(|i| (i % 5) as i16).collect();
        let volume: AnyVolume = Volume::new([4, 3, 2], data.clone(), affine).unwrap().into();
        let (mask, count) = mask(&volume, &parse_group("1,3-4").unwrap()).unwrap();
        assert_eq!(mask.dims(), [4, 3, 2]);
        assert_eq!(mask.voxel_to_world(), affine);
        let AnyVolume::U8(m) = &mask else {
            panic!("a mask of u8")
        };
        let want: Vec<u8> = data
            .iter()
            .map(|&v| u8::from([1, 3, 4].contains(&v)))
            .collect();
        assert_eq!(m.samples(), &want[..]);
        assert_eq!(count, want.iter().map(|&b| u64::from(b)).sum::<u64>());
        // The box of its voxels; none for a group no voxel holds.
        let (lo, hi) = bounds(&mask).unwrap();
        let set: Vec<[usize; 3]> = (0..24)
            .filter(|&i| want[i] == 1)
            .map(|i| [i % 4, (i / 4) % 3, i / 12])
            .collect();
        for k in 0..3 {
            assert_eq!(lo[k], set.iter().map(|p| p[k]).min().unwrap());
            assert_eq!(hi[k], set.iter().map(|p| p[k]).max().unwrap());
        }
        let (none, n) = super::mask(&volume, &parse_group("9").unwrap()).unwrap();
        assert_eq!((bounds(&none), n), (None, 0));
        // Each sample type alike (u8 and u16 by table, f32 rounded).
        for v in [
            AnyVolume::from(
                Volume::new([4, 3, 2], data.iter().map(|&x| x as u8).collect(), affine).unwrap(),
            ),
            AnyVolume::from(
                Volume::new([4, 3, 2], data.iter().map(|&x| x as u16).collect(), affine).unwrap(),
            ),
            AnyVolume::from(
                Volume::new(
                    [4, 3, 2],
                    data.iter().map(|&x| f32::from(x) + 0.3).collect(),
                    affine,
                )
                .unwrap(),
            ),
        ] {
            let (m, c) = super::mask(&v, &parse_group("1,3-4").unwrap()).unwrap();
            let AnyVolume::U8(m) = &m else { panic!("u8") };
            assert_eq!((m.samples(), c), (&want[..], count));
        }
    }
}
