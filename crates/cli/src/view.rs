//! `firsthit view`: one volume, loaded once (its octree built once), rendered again after
//! every command read from standard input: a threshold, a turn of the camera, a step along a
//! vessel. The picture is rewritten in place for an image viewer that reloads it.
//!
//! A command changes a copy of the view's [`State`]; the copy replaces the state only once
//! its camera and thresholds are accepted, so a refused command leaves the view as it was.

use crate::args::{
    Demo, ViewArgs, parse_fov, parse_hex_color, parse_intersection, parse_iso, parse_renderer,
    parse_size, parse_vec3, usage,
};
use crate::fly::rotate;
use crate::labels::{Group, Layer, Table};
use crate::render::{
    FOV_ANGIOSCOPY, FOV_OUTSIDE, Source, Written, check_eyes, check_output, palette,
};
use anyhow::{Context, Result};
use firsthit_core::{AnyVolume, Camera, IsoSet, glam::DVec3};
use firsthit_pipeline::{Choice, IntersectionKind, RendererKind, render_prepared, shade};
use firsthit_pipeline::{MinMaxOctree, prepare};
use std::io::{BufRead, IsTerminal, Read, Write};
use std::path::{Path, PathBuf};

mod serve;

/// The longest command line read; a longer one is refused (a stream without newlines is not
/// read into memory whole).
const MAX_LINE: usize = 4096;

/// What the picture is rendered from: every field `firsthit render` takes as a flag.
#[derive(Debug, Clone, PartialEq)]
struct State {
    iso: Vec<f32>,
    /// Whether thresholds were given (by `--iso` or `iso`), not the demo's own: the
    /// angioscopy demo's colours go with its own thresholds only, as in `render`.
    iso_given: bool,
    /// Hex RRGGBB, as `--color` takes them.
    colors: Vec<String>,
    eye: DVec3,
    look_at: DVec3,
    up: DVec3,
    fov: f64,
    size: (u32, u32),
    renderer: RendererKind,
    intersection: IntersectionKind,
    /// The edges labelled with the patient directions they face (`--orientation`).
    orientation: bool,
    /// A label map's groups, drawn instead of the thresholds where there are any
    /// (`--label`, `label`), their names looked up.
    groups: Vec<Group>,
    /// How many times the groups' masks are smoothed (`--smooth`, `smooth`).
    smooth: u32,
}

/// One command of a line.
#[derive(Debug, Clone, PartialEq)]
enum Command {
    Iso(Vec<f32>),
    /// Label groups as typed (names looked up before the state takes them).
    Label(Vec<Group>),
    Smooth(u32),
    Color(Vec<String>),
    Orbit(f64),
    Tilt(f64),
    Roll(f64),
    Turn(f64),
    Pitch(f64),
    Zoom(f64),
    Forward(f64),
    Eye(DVec3),
    LookAt(DVec3),
    Up(DVec3),
    Fov(f64),
    Size((u32, u32)),
    Front,
    Renderer(RendererKind),
    Intersection(IntersectionKind),
    Orientation(bool),
    Pick((u32, u32)),
    /// The distance between the surface points under two pixels.
    Measure((u32, u32), (u32, u32)),
    Center((u32, u32)),
    Save(PathBuf),
    /// A slice through the look-at point, written to a PNG.
    Slice(crate::args::Plane, PathBuf),
    /// A crop of the volume as loaded, or none.
    Crop(Option<firsthit_io::Crop>),
    /// A frame of a 4-D file.
    Frame(usize),
    /// Another DICOM series of the folder or DICOMDIR.
    Series(String),
    Show,
    Help,
    Quit,
}

const HELP: &str = "\
iso V [V ...]        thresholds          color RRGGBB ...   surface colours (alone: defaults)
label G [G ...]      a label map's groups instead (17, 17,53, 1-34, a name)
smooth N             the groups' masks smoothed N times (0..=8) first
orbit DEG            eye around the look-at point and up, to the right (negative: left)
tilt DEG             eye around the look-at point, over the top
roll DEG             camera about its view direction, clockwise (the picture anticlockwise)
turn DEG             view direction about the eye and up, to the right (negative: left)
pitch DEG            view direction about the eye, upwards (negative: down)
zoom F               F times closer to the look-at point (F < 1: away)
forward MM           eye and look-at along the view direction (negative: back)
eye X,Y,Z   look-at X,Y,Z   up X,Y,Z   fov DEG   size WxH   front (the first view)
renderer cell|reference   intersection fast[:K]|exact|trivial
orientation on|off   the edges labelled with the patient directions they face (L, A, S ...)
pick X Y             the surface point under pixel X Y (0 0: top left), and its distance
measure X1 Y1 X2 Y2  the distance between the surface points under two pixels
center X Y           look at the surface point under pixel X Y (then orbit about it)
crop I0:I1,J0:J1,K0:K1   crop off   a cut-away: only those voxels (as render --crop)
frame N              frame N (0 first) of a 4-D file, the camera and crop kept
series UID           another DICOM series of the folder or DICOMDIR (its first frame)
slice axial|coronal|sagittal OUT.png   the plane through the look-at point (firsthit slice)
save OUT.png (not from a browser)   show (the render command)   help   quit
several commands per line: a; b
(angles within -360..=360 degrees)";

/// A finite number of degrees, millimetres or a factor, named `what` in errors.
fn number(w: &str) -> Result<f64, String> {
    match w.parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        Ok(_) => Err(format!("{w:?} is not finite")),
        Err(_) => Err(format!("{w:?} is not a number")),
    }
}

/// One value for `parse` (the flag's own parser), none after it.
fn one<T>(
    words: &[&str],
    what: &str,
    parse: impl Fn(&str) -> Result<T, String>,
) -> Result<T, String> {
    match words {
        [w] => parse(w),
        [] => Err(format!("needs {what}")),
        [_, extra, ..] => Err(format!(
            "takes one value ({what}); {extra:?} is one too many"
        )),
    }
}

/// A pixel's column and row, two whole numbers.
fn pixel(words: &[&str]) -> Result<(u32, u32), String> {
    match words {
        [x, y] => {
            let n = |w: &str| {
                w.parse::<u32>()
                    .map_err(|_| format!("{w:?} is not a pixel column or row (0, 1, 2, ...)"))
            };
            Ok((n(x)?, n(y)?))
        }
        [_] | [] => Err("needs a pixel's column and row, X Y".into()),
        [_, _, extra, ..] => Err(format!("takes X Y; {extra:?} is one too many")),
    }
}

/// A name in quotes, as `show` prints one with spaces, is the name within them.
fn unquoted(given: &str) -> &str {
    ['\'', '"']
        .iter()
        .find_map(|&q| {
            given
                .strip_prefix(q)
                .and_then(|g| g.strip_suffix(q))
                .filter(|g| !g.contains(q))
        })
        .unwrap_or(given)
}

/// Where the `n`th word of `text` (trimmed) ends, the rest following it.
fn name_start(text: &str, n: usize) -> usize {
    let t = text.trim();
    let mut end = 0;
    for _ in 0..n {
        let rest = &t[end..];
        let skip = rest.len() - rest.trim_start().len();
        let word = rest.trim_start();
        end += skip + word.find(char::is_whitespace).unwrap_or(word.len());
    }
    end
}

/// `text` split at white space, a word in quotes (`'...'` or `"..."`, as `show` quotes a
/// label's name with spaces) taken whole, without them.
fn quoted_words(text: &str) -> Result<Vec<String>, String> {
    let mut words = Vec::new();
    let mut rest = text.trim_start();
    while let Some(c) = rest.chars().next() {
        let (word, after) = if c == '\'' || c == '"' {
            let end = rest[1..]
                .find(c)
                .ok_or_else(|| format!("{rest:?}: the quote is not closed"))?;
            let after = &rest[end + 2..];
            // Found by a review: '38'x was taken as two groups.
            if after.starts_with(|a: char| !a.is_whitespace()) {
                let next = after.chars().next().map_or(0, char::len_utf8);
                return Err(format!(
                    "{:?}: a space is needed after the closing quote",
                    &rest[..end + 2 + next]
                ));
            }
            (&rest[1..1 + end], after)
        } else {
            let end = rest.find(char::is_whitespace).unwrap_or(rest.len());
            (&rest[..end], &rest[end..])
        };
        words.push(word.to_string());
        rest = after.trim_start();
    }
    Ok(words)
}

/// Parses one command (`iso 450`, `orbit -30`, ...). The error names what is wrong.
fn parse_command(text: &str) -> Result<Command, String> {
    let words: Vec<&str> = text.split_whitespace().collect();
    let Some((&name, rest)) = words.split_first() else {
        return Err("empty command".into());
    };
    let degrees = |rest: &[&str]| {
        let deg = one(rest, "degrees", number)?;
        if deg.abs() > 360.0 {
            return Err(format!("{} is not within -360..=360 degrees", rest[0]));
        }
        Ok(deg)
    };
    let cmd = match name {
        "iso" if rest.is_empty() => return Err("needs a threshold or more".into()),
        "iso" => Command::Iso(
            rest.iter()
                .map(|w| parse_iso(w))
                .collect::<Result<_, _>>()?,
        ),
        "label" if rest.is_empty() => {
            return Err("needs a group of labels or more (17, 17,53, 1-34, a name)".into());
        }
        "label" => Command::Label(
            quoted_words(text.trim()[name.len()..].trim())?
                .iter()
                .map(|w| crate::labels::parse_group(w))
                .collect::<Result<_, _>>()?,
        ),
        "smooth" => Command::Smooth(one(rest, "passes, 0..=8", |w| match w.parse::<u32>() {
            Ok(n) if n <= 8 => Ok(n),
            _ => Err(format!("{w:?} is not a number of passes, 0..=8")),
        })?),
        "color" | "colour" => Command::Color(
            rest.iter()
                .map(|w| parse_hex_color(w))
                .collect::<Result<_, _>>()?,
        ),
        "orbit" => Command::Orbit(degrees(rest)?),
        "tilt" => Command::Tilt(degrees(rest)?),
        "roll" => Command::Roll(degrees(rest)?),
        "turn" => Command::Turn(degrees(rest)?),
        "pitch" => Command::Pitch(degrees(rest)?),
        "zoom" => {
            let f = one(rest, "a factor", number)?;
            if f <= 0.0 {
                return Err(format!("{} is not a positive factor", rest[0]));
            }
            Command::Zoom(f)
        }
        "forward" => Command::Forward(one(rest, "mm", number)?),
        "eye" => Command::Eye(one(rest, "X,Y,Z", parse_vec3)?),
        "look-at" => Command::LookAt(one(rest, "X,Y,Z", parse_vec3)?),
        "up" => Command::Up(one(rest, "X,Y,Z", parse_vec3)?),
        "fov" => Command::Fov(one(rest, "degrees", parse_fov)?),
        "size" => Command::Size(one(rest, "WxH", parse_size)?),
        "renderer" => Command::Renderer(one(rest, "cell or reference", parse_renderer)?),
        "intersection" => {
            Command::Intersection(one(rest, "fast[:K], exact or trivial", parse_intersection)?)
        }
        "orientation" => Command::Orientation(one(rest, "on or off", |w| {
            match w.to_ascii_lowercase().as_str() {
                "on" => Ok(true),
                "off" => Ok(false),
                _ => Err(format!("{w:?} is not on or off")),
            }
        })?),
        "crop" => Command::Crop(one(rest, "I0:I1,J0:J1,K0:K1 or off", |w| {
            if w.eq_ignore_ascii_case("off") {
                Ok(None)
            } else {
                crate::args::parse_crop(w).map(Some)
            }
        })?),
        "series" => Command::Series(one(rest, "a SeriesInstanceUID", |w| Ok(w.to_string()))?),
        "frame" => Command::Frame(one(rest, "a frame number (0 first)", |w| {
            w.parse::<usize>()
                .map_err(|_| format!("{w:?} is not a frame number (0, 1, 2, ...)"))
        })?),
        "pick" => Command::Pick(pixel(rest)?),
        "measure" => match rest {
            [x1, y1, x2, y2] => Command::Measure(pixel(&[x1, y1])?, pixel(&[x2, y2])?),
            [_, _, _, _, extra, ..] => {
                return Err(format!("takes X1 Y1 X2 Y2; {extra:?} is one too many"));
            }
            _ => return Err("needs two pixels' columns and rows, X1 Y1 X2 Y2".into()),
        },
        "center" | "centre" => Command::Center(pixel(rest)?),
        // The rest of the command is the name, spaces and all.
        "save" if rest.is_empty() => return Err("needs a file name".into()),
        "save" => {
            let given = text.trim()[name.len()..].trim();
            Command::Save(PathBuf::from(unquoted(given)))
        }
        "slice" => {
            let Some((&plane, name)) = rest.split_first() else {
                return Err("needs a plane and a file name: slice axial OUT.png".into());
            };
            let plane = crate::args::Plane::parse(plane)
                .ok_or_else(|| format!("{plane:?} is not axial, coronal or sagittal"))?;
            if name.is_empty() {
                return Err("needs a file name after the plane: slice axial OUT.png".into());
            }
            // The rest of the command is the name, spaces and all.
            let given = unquoted(text.trim()[name_start(text, 2)..].trim());
            if given.is_empty() {
                return Err("needs a file name after the plane: slice axial OUT.png".into());
            }
            Command::Slice(plane, PathBuf::from(given))
        }
        "front" | "show" | "help" | "quit" | "exit" if !rest.is_empty() => {
            return Err(format!("takes no value; {:?} is one too many", rest[0]));
        }
        "front" => Command::Front,
        "show" => Command::Show,
        "help" => Command::Help,
        "quit" | "exit" => Command::Quit,
        other => {
            return Err(format!("{other:?} is not a command (help lists them)"));
        }
    };
    Ok(cmd)
}

impl State {
    /// The camera of this state.
    fn camera(&self) -> Result<Camera, firsthit_core::Error> {
        let (w, h) = self.size;
        Camera::new(self.eye, self.look_at, self.up, self.fov, w, h)
    }

    /// The state after `cmd`, which must change the picture (not `save`, `show`, ...), its
    /// camera accepted. `front(state)` is the eye, look-at and up of the default view for
    /// that state's field of view and size.
    ///
    /// Every turn rotates eye, look-at and up together about an axis through the eye or the
    /// look-at point, so the camera turns as a whole (no roll creeps in where `up` is not at
    /// right angles to the view) and the opposite turn undoes it.
    fn apply(
        &self,
        cmd: &Command,
        front: &dyn Fn(&State) -> (DVec3, DVec3, DVec3),
    ) -> Result<State, String> {
        let mut s = self.clone();
        // The camera's own axes: the view is a valid camera (checked when it was made).
        let camera = self.camera().map_err(|e| e.to_string())?;
        let offset = s.eye - s.look_at;
        match cmd {
            Command::Iso(values) => {
                s.iso = values.clone();
                s.iso_given = true;
                // From label groups to thresholds: the groups' colours and smoothing let
                // go (found by a review: the colours the page had given the groups were
                // kept, and refused a single threshold).
                if !s.groups.is_empty() {
                    s.colors.clear();
                    s.smooth = 0;
                }
                s.groups.clear();
            }
            Command::Label(groups) => {
                if s.groups.is_empty() {
                    s.colors.clear();
                }
                s.groups = groups.clone();
            }
            Command::Smooth(_) if s.groups.is_empty() => {
                return Err("smooths the masks of label groups: draw some first (label 17)".into());
            }
            Command::Smooth(n) => s.smooth = *n,
            Command::Color(colors) => s.colors = colors.clone(),
            // About `up` (which the rotation keeps), the eye moving to the right.
            Command::Orbit(deg) => s.eye = s.look_at + rotate(offset, s.up, *deg),
            Command::Tilt(deg) => {
                // About the image's right axis, the eye moving up: up turns with it.
                let axis = -camera.right();
                s.eye = s.look_at + rotate(offset, axis, *deg);
                s.up = rotate(s.up, axis, *deg);
            }
            Command::Roll(deg) => s.up = rotate(s.up, camera.forward(), *deg),
            // The look-at point circles the eye: about `up` (to the right), or about the
            // image's right (upwards, up turning with it).
            Command::Turn(deg) => s.look_at = s.eye + rotate(-offset, -s.up, *deg),
            Command::Pitch(deg) => {
                s.look_at = s.eye + rotate(-offset, camera.right(), *deg);
                s.up = rotate(s.up, camera.right(), *deg);
            }
            Command::Zoom(f) => s.eye = s.look_at + offset / *f,
            Command::Forward(mm) => {
                let step = camera.forward() * *mm;
                s.eye += step;
                s.look_at += step;
            }
            Command::Eye(p) => s.eye = *p,
            Command::LookAt(p) => s.look_at = *p,
            Command::Up(v) => s.up = *v,
            Command::Fov(f) => s.fov = *f,
            Command::Size(size) => s.size = *size,
            Command::Front => (s.eye, s.look_at, s.up) = front(&s),
            Command::Renderer(r) => s.renderer = *r,
            Command::Intersection(i) => s.intersection = *i,
            Command::Orientation(on) => s.orientation = *on,
            Command::Pick(_)
            | Command::Measure(..)
            | Command::Center(_)
            | Command::Save(_)
            | Command::Slice(..)
            | Command::Crop(_)
            | Command::Frame(_)
            | Command::Series(_)
            | Command::Show
            | Command::Help
            | Command::Quit => {}
        }
        if s.groups.len() > crate::labels::MAX_GROUPS {
            return Err(format!(
                "{} groups: at most {} (each costs a byte per voxel); put labels in one group as 3,7,10-12",
                s.groups.len(),
                crate::labels::MAX_GROUPS
            ));
        }
        if s.colors.len() > s.surfaces() {
            let of = if s.groups.is_empty() {
                format!("{} threshold(s) {:?}", s.iso.len(), s.iso)
            } else {
                format!("{} label group(s)", s.groups.len())
            };
            return Err(format!(
                "{} colours for {of}: the extra colours would never be used ('color' alone goes back to the default colours)",
                s.colors.len(),
            ));
        }
        IsoSet::new(&s.iso).map_err(|e| e.to_string())?;
        s.camera().map_err(|e| match (cmd, &e) {
            (
                Command::Zoom(_),
                firsthit_core::Error::Camera {
                    field: "look-at", ..
                },
            ) => {
                format!("the eye would reach the look-at point ({e})")
            }
            _ => e.to_string(),
        })?;
        Ok(s)
    }

    /// How many surfaces there are to colour: a threshold's or a label group's each.
    fn surfaces(&self) -> usize {
        match self.groups.len() {
            0 => self.iso.len(),
            n => n,
        }
    }

    /// The colours the surfaces are drawn in: `colors`, else the demo's or the default ones;
    /// label groups' as `render --label` colours them (from `table` too).
    fn palette(
        &self,
        demo: Option<Demo>,
        table: Option<&Table>,
    ) -> Result<firsthit_pipeline::Palette> {
        let colors: Vec<[f32; 3]> = self
            .colors
            .iter()
            .map(|c| crate::args::parse_color(c).map_err(usage))
            .collect::<Result<_>>()?;
        let mut palette = palette(demo, self.iso_given || !self.groups.is_empty(), &colors);
        if !self.groups.is_empty() {
            palette.surfaces = crate::labels::colors(&self.groups, table, &colors);
        }
        Ok(palette)
    }

    /// The `firsthit render` arguments (after `render INPUT`) that give this picture.
    fn render_flags(&self) -> Vec<String> {
        let v = |p: DVec3| format!("{},{},{}", p.x, p.y, p.z);
        let mut flags = Vec::new();
        if !self.groups.is_empty() {
            for g in &self.groups {
                flags.push(format!("--label={}", g.text));
            }
            if self.smooth > 0 {
                flags.push(format!("--smooth={}", self.smooth));
            }
        } else if self.iso_given {
            for t in &self.iso {
                flags.push(format!("--iso={t}"));
            }
        }
        flags.push(format!("--eye={}", v(self.eye)));
        flags.push(format!("--look-at={}", v(self.look_at)));
        flags.push(format!("--up={}", v(self.up)));
        flags.push(format!("--fov={}", self.fov));
        flags.push(format!("--size={}x{}", self.size.0, self.size.1));
        if self.renderer != RendererKind::default() {
            flags.push(format!("--renderer={}", self.renderer));
        }
        if self.intersection != IntersectionKind::default() {
            flags.push(format!("--intersection={}", self.intersection));
        }
        for c in &self.colors {
            flags.push(format!("--color={c}"));
        }
        if self.orientation {
            flags.push("--orientation".to_string());
        }
        flags
    }
}

/// `s` as one shell word.
pub(crate) fn shell_word(s: &str) -> String {
    let plain = !s.is_empty()
        && s.bytes()
            .all(|b| b.is_ascii_alphanumeric() || b"_-+=.,:/@%".contains(&b));
    if plain {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', r"'\''"))
    }
}

/// `path` as one shell word that `render` reads as a path (not as a flag); none for a name
/// that is not UTF-8, which a printed command could not give back.
pub(crate) fn path_word(path: &Path) -> Result<String, String> {
    let text = path
        .to_str()
        .ok_or_else(|| format!("{}: the name is not UTF-8 text", path.display()))?;
    Ok(if text.starts_with('-') {
        shell_word(&format!("./{text}"))
    } else {
        shell_word(text)
    })
}

/// The `render` words naming the input: the demo, or the file with the options it was read
/// with (`frame` the one drawn).
fn input_words(
    args: &ViewArgs,
    options: &firsthit_io::Options,
    crop: Option<&firsthit_io::Crop>,
) -> Result<Vec<String>, String> {
    let frame = options.frame;
    let mut words = Vec::new();
    if let Some(d) = args.demo {
        words.push(format!("--demo={}", crate::render::demo_name(d)));
    }
    if let Some(p) = &args.input {
        words.push(path_word(p)?);
    }
    let raw = &args.raw;
    if frame != 0 {
        words.push(format!("--frame={frame}"));
    }
    if let Some(uid) = &options.series {
        words.push(shell_word(&format!("--series={uid}")));
    }
    if let Some(crop) = crop {
        words.push(format!("--crop={}", crop.text()));
    }
    let v = |p: DVec3| format!("{},{},{}", p.x, p.y, p.z);
    if let (Some(d), Some(t)) = (raw.raw_dims, raw.raw_type) {
        words.push(format!("--raw-dims={},{},{}", d[0], d[1], d[2]));
        words.push(format!("--raw-type={}", t.name()));
        if raw.raw_endian == Some(firsthit_io::Endian::Big) {
            words.push("--raw-endian=big".into());
        }
        if let Some(s) = raw.raw_spacing {
            words.push(format!("--raw-spacing={}", v(s)));
        }
        if let Some(o) = raw.raw_offset {
            words.push(format!("--raw-offset={o}"));
        }
        if let Some(o) = raw.raw_origin {
            words.push(format!("--raw-origin={}", v(o)));
        }
    }
    Ok(words)
}

/// Writes the RGB picture `bytes` of `w` x `h` to `path` whole: into a file beside it, then
/// renamed over it, so a viewer never reads half a picture. A link is followed (its target
/// replaced), as writing through it would.
fn write_png(path: &Path, bytes: &[u8], w: u32, h: u32) -> Result<()> {
    let target = if path.is_symlink() {
        match std::fs::canonicalize(path) {
            Ok(t) => t,
            // A link to no file yet: its target, relative to the link's folder.
            Err(_) => match std::fs::read_link(path) {
                Ok(t) => path.parent().unwrap_or(Path::new("")).join(t),
                Err(_) => path.to_path_buf(),
            },
        }
    } else {
        path.to_path_buf()
    };
    // Short, whatever the name's length; the process id keeps two sessions apart.
    let tmp = target.with_file_name(format!(".firsthit-view-{}.png", std::process::id()));
    let written = image::save_buffer(&tmp, bytes, w, h, image::ExtendedColorType::Rgb8)
        .map_err(anyhow::Error::from)
        .and_then(|()| std::fs::rename(&tmp, &target).map_err(anyhow::Error::from));
    if written.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    written.with_context(|| format!("writing {}", path.display()))
}

/// Why a line could not be read.
#[derive(Debug, PartialEq)]
enum LineError {
    /// The input failed: the session cannot go on.
    Io(String),
    /// The line is not a command line (too long, not text); it has been read past.
    Bad(String),
}

/// Reads one line of at most [`MAX_LINE`] bytes (without its line end, `\n` or `\r\n`)
/// into `line`; false at the end of the input. A longer line is refused; with `read_past`
/// (the session goes on) it is first read to its end, in bounded pieces, so that the next
/// line is the one after it.
fn read_line(
    input: &mut impl BufRead,
    line: &mut String,
    read_past: bool,
) -> Result<bool, LineError> {
    let io = |e: std::io::Error| LineError::Io(format!("reading the commands: {e}"));
    let too_long = || LineError::Bad(format!("the line is longer than {MAX_LINE} bytes"));
    let mut bytes = Vec::new();
    // The longest line and its `\r\n`.
    let limit = MAX_LINE + 2;
    let n = input
        .by_ref()
        .take(limit as u64)
        .read_until(b'\n', &mut bytes)
        .map_err(io)?;
    if n == 0 {
        return Ok(false);
    }
    let ended = bytes.last() == Some(&b'\n');
    if ended {
        bytes.pop();
    }
    if bytes.last() == Some(&b'\r') {
        bytes.pop();
    }
    if !ended && n == limit {
        // Cut off: the rest of the line is still to come.
        if read_past {
            loop {
                let buf = input.fill_buf().map_err(io)?;
                if buf.is_empty() {
                    break;
                }
                match buf.iter().position(|&b| b == b'\n') {
                    Some(i) => {
                        input.consume(i + 1);
                        break;
                    }
                    None => {
                        let all = buf.len();
                        input.consume(all);
                    }
                }
            }
        }
        return Err(too_long());
    }
    if bytes.len() > MAX_LINE {
        return Err(too_long());
    }
    *line = String::from_utf8(bytes)
        .map_err(|_| LineError::Bad("the line is not UTF-8 text".into()))?;
    Ok(true)
}

/// `text` as typed, its control characters escaped (they would act on a terminal).
fn shown(text: &str) -> String {
    text.chars()
        .map(|c| {
            if c.is_control() {
                c.escape_default().to_string()
            } else {
                c.to_string()
            }
        })
        .collect()
}

/// A picture drawn: its RGB bytes, and the frame's hits with the camera they were found
/// with and what each surface is (its threshold or label group, for `pick`).
struct Drawn {
    rgb: Vec<u8>,
    hits: firsthit_pipeline::Image<Option<firsthit_pipeline::Hit>>,
    camera: Camera,
    surfaces: Vec<String>,
    seconds: f64,
    pixels_hit: u64,
}

/// What a command tells: a line of its output (standard output at a terminal), or a note
/// (standard error).
#[derive(Debug, Clone, PartialEq)]
enum Told {
    Out(String),
    Note(String),
}

/// The volume and what renders it.
struct Viewer<'a> {
    args: &'a ViewArgs,
    /// Where the volume comes from, and the options it was read with (uncropped).
    source: Source<'a>,
    options: firsthit_io::Options,
    /// The volume as loaded.
    full: AnyVolume,
    /// The crop rendered (`--crop`, or the last `crop` command) and the volume cut to it.
    crop: Option<firsthit_io::Crop>,
    cropped: Option<AnyVolume>,
    name: String,
    demo: Option<Demo>,
    /// Built the first time the cell-based renderer draws.
    octree: Option<MinMaxOctree>,
    /// The last picture drawn (one is drawn before the first command is read).
    drawn: Option<Drawn>,
    /// The eye, look-at and up the session started with.
    start: (DVec3, DVec3, DVec3),
    /// Whether that view was the framing from the front, to be worked out again for the
    /// current field of view and size (not given, nor the demo's own view from inside).
    framed: bool,
    /// Serving (`--serve`): what the commands tell, kept for the reply, not printed.
    told: Option<Vec<Told>>,
    /// How many pictures have been drawn.
    frames: u64,
    /// The least and greatest value of the volume rendered, once asked for (by the served
    /// page's sliders).
    range: Option<(f32, f32)>,
    /// The label table (`--label-names`) the groups' names are looked up in.
    table: Option<Table>,
    /// The label groups' layers for the volume rendered, built when a command changes the
    /// groups, their smoothing or the volume (and kept for a group drawn again).
    built: Vec<Built>,
    /// The groups the eye was last said to be inside.
    inside: Vec<String>,
    /// The display window the file suggests (for `slice`).
    window: crate::render::Window,
    /// Counts the volumes rendered (a crop, frame or series each a new one), so that what
    /// is drawn from the volume can be kept while it stays.
    generation: u64,
}

/// How messages name a group and its smoothing: as typed.
const NAMED: crate::labels::Named = crate::labels::Named {
    group: "group",
    smooth: "smooth",
};

/// A label group's layer in the volume rendered.
struct Built {
    group: Group,
    smooth: u32,
    layer: Layer,
    /// The box of its voxels' indices (first, last), for framing.
    bounds: ([usize; 3], [usize; 3]),
}

/// `group` in `volume` (named `name`) smoothed `smooth` times, its layer's octree built for
/// the cell-based renderer (the reference one leaves it be); `notes` gets a note where it
/// holds the volume's corners.
fn build(
    volume: &AnyVolume,
    name: &str,
    group: &Group,
    smooth: u32,
    notes: &mut Vec<String>,
) -> Result<Built> {
    let found = crate::labels::find(volume, name, group, NAMED)?;
    let layer = crate::labels::layer(Choice::default(), found.mask, group, smooth, NAMED)?;
    if layer.holds_corners() {
        notes.push(format!(
            "note: label {} holds the volume's corners (the background?): what is drawn is much of the volume's own box",
            group.text
        ));
    }
    Ok(Built {
        group: group.clone(),
        smooth,
        layer,
        bounds: found.bounds,
    })
}

/// The layers of `state`'s groups in `volume` (named `name`), each from `pool` where it
/// holds the group at the same smoothing, else built; the pool is emptied, but on failure
/// it is left as it was (and what was built let go: found by a review, the layers built
/// before a refused group stayed, and `front` framed them).
fn layers_of(
    volume: &AnyVolume,
    name: &str,
    state: &State,
    pool: &mut Vec<Built>,
    notes: &mut Vec<String>,
) -> Result<Vec<Built>> {
    enum From {
        Pool(usize),
        New(Box<Built>),
    }
    let spinner =
        crate::render::spinner("finding the label groups' voxels, building their octrees");
    let mut taken = vec![false; pool.len()];
    let plan = state
        .groups
        .iter()
        .map(|group| {
            let same = |b: &Built| b.group == *group && b.smooth == state.smooth;
            match (0..pool.len()).find(|&i| !taken[i] && same(&pool[i])) {
                Some(i) => {
                    taken[i] = true;
                    Ok(From::Pool(i))
                }
                None => {
                    build(volume, name, group, state.smooth, notes).map(|b| From::New(Box::new(b)))
                }
            }
        })
        .collect::<Result<Vec<_>>>();
    spinner.finish_and_clear();
    let mut old: Vec<Option<Built>> = std::mem::take(pool).into_iter().map(Some).collect();
    let plan = match plan {
        Ok(plan) => plan,
        Err(e) => {
            *pool = old.into_iter().flatten().collect();
            return Err(e);
        }
    };
    Ok(plan
        .into_iter()
        .filter_map(|f| match f {
            From::Pool(i) => old[i].take(),
            From::New(b) => Some(*b),
        })
        .collect())
}

/// The layers of `state`'s groups (none, drawing thresholds) in `volume` (named `name`),
/// which is to be drawn from now on, and their notes.
fn fresh_layers(
    volume: &AnyVolume,
    name: &str,
    state: &State,
) -> Result<(Vec<Built>, Vec<String>)> {
    let mut notes = Vec::new();
    if state.groups.is_empty() {
        return Ok((Vec::new(), notes));
    }
    let layers = layers_of(volume, name, state, &mut Vec::new(), &mut notes)?;
    Ok((layers, notes))
}

impl Viewer<'_> {
    /// Prints `text` (a line of the session's output, with its line end), or keeps it for
    /// the reply when serving.
    fn say(&mut self, text: String) -> Result<()> {
        match &mut self.told {
            Some(told) => {
                told.push(Told::Out(text));
                Ok(())
            }
            None => crate::print_out(&text),
        }
    }

    /// Writes the note `text` on standard error, or keeps it for the reply when serving.
    fn tell(&mut self, text: String) {
        match &mut self.told {
            Some(told) => told.push(Told::Note(text)),
            None => note!("{text}"),
        }
    }

    /// The volume rendered: the one loaded, or its crop.
    fn volume(&self) -> &AnyVolume {
        self.cropped.as_ref().unwrap_or(&self.full)
    }

    /// Cuts the volume as loaded to `crop` (or none), its octree built again when next
    /// drawn; the camera stays where it is.
    fn set_crop(&mut self, crop: Option<firsthit_io::Crop>) -> Result<(), String> {
        let cut = self
            .cut(crop.as_ref())
            .map_err(|e| format!("{} {e}", crop.map(|c| c.text()).unwrap_or_default()))?;
        self.commit(crop, cut);
        Ok(())
    }

    /// The volume as loaded cut to `crop`, and what was kept (`None` for none); an error
    /// says why the crop does not fit.
    fn cut(&self, crop: Option<&firsthit_io::Crop>) -> Result<Option<(AnyVolume, String)>, String> {
        crop.map(|c| c.cut(&self.full)).transpose()
    }

    /// Renders `cut` (of `crop`) from now on, said in a note; its octree is built when next
    /// drawn.
    fn commit(&mut self, crop: Option<firsthit_io::Crop>, cut: Option<(AnyVolume, String)>) {
        self.cropped = match cut {
            Some((volume, kept)) => {
                self.tell(format!("note: {}: {kept}", self.name));
                Some(volume)
            }
            None => None,
        };
        self.range = None;
        self.crop = crop;
        self.octree = None;
        self.generation += 1;
    }

    /// Reads the volume again with `options` (another frame or series; the command typed as
    /// `text`), its warnings told, cut to the crop in force, the camera where it is: refused
    /// (and nothing changed) if it cannot be read or cut, or the eye cannot see it.
    fn reload(&mut self, state: &State, options: firsthit_io::Options, text: &str) -> Result<()> {
        let refused = |e: String| usage(format!("{}: {e}", shown(text)));
        let mut warnings = Vec::new();
        let loaded = self.source.load_window(&options, &mut |w| warnings.push(w));
        for w in warnings {
            self.tell(w);
        }
        let (full, _, window) = loaded.map_err(|e| refused(format!("{e:#}")))?;
        let cut = self
            .crop
            .map(|c| {
                c.cut(&full)
                    .map_err(|e| format!("the crop {} {e}", c.text()))
            })
            .transpose()
            .map_err(refused)?;
        let volume = cut.as_ref().map_or(&full, |c| &c.0);
        eye_sees(state, volume, &self.name, text)?;
        // The label groups found in what will be drawn before it is taken.
        let layers = fresh_layers(volume, &format!("{} ({})", self.name, shown(text)), state)
            .map_err(|e| refused(format!("{e:#}")))?;
        self.full = full;
        self.window = window;
        self.options = options;
        self.commit_with(self.crop, cut, layers);
        Ok(())
    }

    /// The surface point under pixel `(x, y)` of the last picture (world mm), its distance
    /// from the eye and its surface (threshold or label group); `None` where the pixel sees
    /// no surface.
    fn surface_at(&self, (x, y): (u32, u32)) -> Result<Option<(DVec3, f32, &str)>, String> {
        let Some(drawn) = &self.drawn else {
            return Err("no picture yet".into());
        };
        let (w, h) = (drawn.hits.width(), drawn.hits.height());
        if x >= w || y >= h {
            return Err(format!(
                "pixel {x} {y} is outside the {w}x{h} picture (0 0 to {} {})",
                w - 1,
                h - 1
            ));
        }
        Ok(drawn.hits.get(x, y).map(|hit| {
            let point = drawn.camera.eye() + drawn.camera.pixel_dir(x, y) * f64::from(hit.t);
            let surface = drawn.surfaces.get(usize::from(hit.iso));
            (point, hit.t, surface.map_or("?", String::as_str))
        }))
    }

    /// Eye, look-at and up of `front` for `state`: the view from the front framing the whole
    /// volume at its field of view and size, as `render` frames it, or the view given.
    fn front(&self, state: &State) -> (DVec3, DVec3, DVec3) {
        if !self.framed {
            return self.start;
        }
        let (eye, centre) = self.framing(state);
        (eye, centre, self.start.2)
    }

    /// The eye and look-at point from the front framing the volume (or, drawing label
    /// groups, their voxels, as render frames them) at `state`'s field of view and size.
    fn framing(&self, state: &State) -> (DVec3, DVec3) {
        let corners = if state.groups.is_empty() || self.built.is_empty() {
            firsthit_pipeline::experiments::corners(self.volume())
        } else {
            crate::labels::framed(self.volume(), self.built.iter().map(|b| &b.bounds))
        };
        firsthit_pipeline::experiments::front_eye_of(
            &corners,
            state.fov,
            state.size.0,
            state.size.1,
        )
    }

    /// Builds the layers of `state`'s label groups in the volume rendered (those it has
    /// kept), telling the notes; refused, nothing changed, where a group is not there or
    /// smoothing wipes it out. The layers are let go when no group is drawn.
    fn label(&mut self, state: &State) -> Result<()> {
        let matching = self.built.len() == state.groups.len()
            && self
                .built
                .iter()
                .zip(&state.groups)
                .all(|(b, g)| b.group == *g && b.smooth == state.smooth);
        if matching {
            return Ok(());
        }
        if state.groups.is_empty() {
            self.built.clear();
            return Ok(());
        }
        let mut notes = Vec::new();
        let volume = self.cropped.as_ref().unwrap_or(&self.full);
        let layers = layers_of(volume, &self.name, state, &mut self.built, &mut notes);
        for n in notes {
            self.tell(n);
        }
        self.built = layers?;
        Ok(())
    }

    /// Renders `cut` (of `crop`) with the label groups' `layers` built for it.
    fn commit_with(
        &mut self,
        crop: Option<firsthit_io::Crop>,
        cut: Option<(AnyVolume, String)>,
        (layers, notes): (Vec<Built>, Vec<String>),
    ) {
        self.commit(crop, cut);
        self.built = layers;
        for n in notes {
            self.tell(n);
        }
    }

    /// Renders `state` (into `-o`, if given), and tells so.
    fn draw(&mut self, state: &State) -> Result<()> {
        let camera = state.camera().map_err(usage)?;
        check_eyes(
            self.volume(),
            &self.name,
            std::slice::from_ref(&camera),
            &|_, e| format!("the eye {e:?} mm"),
        )?;
        let iso = IsoSet::new(&state.iso).map_err(usage)?;
        let choice = Choice {
            renderer: state.renderer,
            intersection: state.intersection,
            ..Choice::default()
        };
        self.label(state)?;
        let labelled = !state.groups.is_empty();
        if choice.renderer == RendererKind::Cell && self.octree.is_none() && !labelled {
            self.octree = prepare(choice, self.volume())?;
        }
        let octree = self
            .octree
            .as_ref()
            .filter(|_| choice.renderer == RendererKind::Cell);
        // The last picture let go before the next is rendered (its hits are as large as the
        // new frame's); a frame that fails ends the session.
        self.drawn = None;
        // A bar for a slow frame (a large size, the exact intersection); at a terminal only.
        let passes = state.groups.len().max(1) as u64;
        let bar = indicatif::ProgressBar::new(u64::from(state.size.1) * passes).with_style(
            indicatif::ProgressStyle::with_template(
                "rendering {bar:40} {pos}/{len} rows {elapsed}",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        let progress = crate::render::Bar(bar.clone());
        let frame = if labelled {
            let layers = self.built.iter().map(|b| &b.layer);
            crate::labels::render_layers(choice, layers, &camera, &progress)
        } else {
            render_prepared(choice, self.volume(), octree, &iso, &camera, &progress)
                .map_err(anyhow::Error::from)
        };
        bar.finish_and_clear();
        let frame = frame?;
        let palette = state.palette(self.demo, self.table.as_ref())?;
        let image = shade(&frame.hits, &camera, &palette);
        let mut bytes: Vec<u8> = image.pixels().iter().flatten().copied().collect();
        let (w, h) = state.size;
        if state.orientation {
            let (right, up) = (camera.right().to_array(), camera.up().to_array());
            bytes = crate::plot::orientation_labels(bytes, w, h, right, up);
        }
        if let Some(output) = &self.args.output {
            write_png(output, &bytes, w, h)?;
        }
        let values: Vec<String> = iso.values().iter().map(|v| v.to_string()).collect();
        let written = match &self.args.output {
            Some(output) => format!(" -> {}", output.display()),
            None => String::new(),
        };
        let texts: Vec<&str> = state.groups.iter().map(|g| g.text.as_str()).collect();
        let what = if labelled {
            format!("label {}", texts.join(" "))
        } else {
            format!("iso {}", values.join(" "))
        };
        self.tell(format!(
            "{what}: {w}x{h} in {:.3} s ({}), {} pixels hit{written}",
            frame.stats.seconds, state.renderer, frame.stats.pixels_hit,
        ));
        // Said when the eye comes into a group (its rays start inside: a wall).
        let inside: Vec<String> = self
            .built
            .iter()
            .filter(|b| b.layer.holds(camera.eye()))
            .map(|b| b.group.text.clone())
            .collect();
        if !inside.is_empty() && inside != self.inside {
            self.tell(format!(
                "note: the eye is inside label {}: its rays start within it, and what is drawn of it is its inside",
                inside.join(", ")
            ));
        }
        self.inside = inside;
        let surfaces = if labelled {
            state.groups.iter().map(|g| self.group_name(g)).collect()
        } else {
            values
        };
        self.drawn = Some(Drawn {
            rgb: bytes,
            hits: frame.hits,
            camera,
            surfaces,
            seconds: frame.stats.seconds,
            pixels_hit: frame.stats.pixels_hit,
        });
        self.frames += 1;
        Ok(())
    }

    /// The slice in `plane` through `state`'s look-at point, marked there, with the
    /// thresholds' lines (a label map's groups: its nearest voxels, each group outlined), as
    /// `firsthit slice` draws it.
    fn slice(&self, state: &State, plane: crate::args::Plane) -> Result<crate::slice::Picture> {
        let labelled = !state.groups.is_empty();
        let iso = if labelled {
            Vec::new()
        } else {
            IsoSet::new(&state.iso).map_err(usage)?.values().to_vec()
        };
        let colors = self.slice_colors(state)?;
        let colors: Vec<[f32; 3]> = colors
            .iter()
            .map(|c| crate::args::parse_color(c).map_err(usage))
            .collect::<Result<_>>()?;
        // Each group in its colour in the picture (the colours after no threshold's).
        let groups: Vec<(Group, [f32; 3])> = state
            .groups
            .iter()
            .cloned()
            .zip(colors.iter().copied())
            .collect();
        let colors = if labelled { &[][..] } else { &colors[..] };
        crate::slice::picture(
            self.volume(),
            &self.name,
            &crate::slice::Request {
                plane,
                at: Some(state.look_at),
                index: None,
                extent: None,
                pixel: None,
                window: None,
                file_window: self.window,
                iso: &iso,
                colors,
                nearest: labelled,
                orientation: false,
                mark: Some(state.look_at),
                point: "the look-at point",
                groups: &groups,
                labels: None,
            },
        )
    }

    /// The line colours of a slice, as hex RRGGBB: the thresholds' (or the label groups')
    /// surfaces' in the picture (found by a review: the slice's own red and blue read as
    /// other thresholds beside the picture's ivory and red).
    fn slice_colors(&self, state: &State) -> Result<Vec<String>> {
        let palette = state.palette(self.demo, self.table.as_ref())?;
        Ok((0..state.surfaces())
            .map(|i| crate::args::hex(palette.surface(i as u8)))
            .collect())
    }

    /// `group` as pick names it: `label 17 (Left-Hippocampus)`, with at most three of the
    /// names the table gives its labels.
    fn group_name(&self, group: &Group) -> String {
        // A name given is not said twice.
        let names: Vec<&str> = self
            .table
            .as_ref()
            .map(|t| crate::labels::names(t, group))
            .unwrap_or_default()
            .into_iter()
            .filter(|n| !n.eq_ignore_ascii_case(&group.text))
            .collect();
        let more = if names.len() > 3 { ", ..." } else { "" };
        match names.len() {
            0 => format!("label {}", group.text),
            _ => format!(
                "label {} ({}{more})",
                group.text,
                names[..names.len().min(3)].join(", ")
            ),
        }
    }

    /// Draws `state` if it has changed since the last picture (`dirty`), so that what a
    /// command asks about or writes is the state's.
    fn catch_up(&mut self, state: &State, dirty: &mut bool) -> Result<()> {
        if std::mem::take(dirty) {
            self.draw(state)?;
        }
        Ok(())
    }
}

/// What a line asks for after its commands are applied.
enum Next {
    Go,
    Quit,
}

pub fn run(args: &ViewArgs) -> Result<()> {
    // `--serve 127.0.0.1:0`, with a space, gives the address as the volume.
    if let (Some(_), Some(input)) = (&args.serve, &args.input)
        && !input.exists()
        && input
            .to_str()
            .is_some_and(|t| t.contains(':') && serve::address(t).is_ok())
    {
        return Err(usage(format!(
            "{}: no such volume; an address for --serve follows an '=': --serve={}",
            input.display(),
            input.display()
        )));
    }
    let (source, options) = Source::of(&args.input, args.demo, &args.raw, "view")?;
    let demo = source.demo();
    if let Some(output) = &args.output {
        check_output("-o", output, Written::Png)?;
    }
    let (groups, table) =
        crate::labels::checked(&args.labels, args.smooth, args.label_names.as_deref(), true)?;
    // The address read before the volume is (a mistake in it costs no loading).
    let serving = args.serve.as_deref().map(serve::address).transpose()?;
    let layout = firsthit_phantom::chest_layout();
    let (iso, iso_given) = match (args.iso.is_empty(), demo) {
        // Each group's mask is drawn at its own threshold; these wait for an `iso`.
        _ if !groups.is_empty() => (vec![0.5], false),
        (false, _) => (args.iso.clone(), true),
        (true, Some(Demo::Chest)) => (vec![200.0], false),
        (true, Some(Demo::Angioscopy)) => (layout.angioscopy_iso.to_vec(), false),
        (true, None) => {
            return Err(usage(
                "--iso is needed to view a volume file (e.g. --iso 300 for bone in CT; --label 17 for a label map's label 17)",
            ));
        }
    };
    let inside = demo == Some(Demo::Angioscopy) && args.eye.is_none();
    let fov = args
        .fov
        .unwrap_or(if inside { FOV_ANGIOSCOPY } else { FOV_OUTSIDE });
    let mut state = State {
        iso,
        iso_given,
        colors: args.colors.clone(),
        eye: DVec3::ZERO,
        look_at: DVec3::ZERO,
        up: args.up.unwrap_or(DVec3::Z),
        fov,
        size: args.size,
        renderer: args.renderer,
        intersection: args.intersection,
        orientation: args.orientation,
        groups,
        smooth: args.smooth,
    };
    // The thresholds and colours checked as a command would be, before the volume is read.
    if state.colors.len() > state.surfaces() {
        let of = if state.groups.is_empty() {
            format!("{} threshold(s) {:?}", state.iso.len(), state.iso)
        } else {
            format!("{} --label group(s)", state.groups.len())
        };
        return Err(usage(format!(
            "--color given {} times for {of}: the extra colours would never be used",
            state.colors.len(),
        )));
    }
    IsoSet::new(&state.iso).map_err(|e| usage(format!("--iso: {e}")))?;
    let explicit = match (args.eye, args.look_at) {
        (Some(eye), Some(look_at)) => Some((eye, look_at)),
        (Some(_), None) => return Err(usage("--eye needs --look-at")),
        (None, Some(_)) => return Err(usage("--look-at needs --eye")),
        (None, None) => None,
    };
    let given = |field: &str| match field {
        "up" => args.up.is_some(),
        "fov" => args.fov.is_some(),
        _ => true,
    };
    if let Some((eye, look_at)) = explicit {
        (state.eye, state.look_at) = (eye, look_at);
        state
            .camera()
            .map_err(|e| crate::args::camera_usage(e, &given))?;
    }

    // Loaded whole, cut here, so that `crop` can cut it otherwise later.
    let crop = options.crop;
    let whole = firsthit_io::Options {
        crop: None,
        ..options
    };
    let (full, name, window) = source.load_window(&whole, &mut |text| note!("{text}"))?;
    let mut viewer = Viewer {
        args,
        source,
        options: whole,
        full,
        crop: None,
        cropped: None,
        name,
        demo,
        octree: None,
        drawn: None,
        start: (DVec3::ZERO, DVec3::ZERO, DVec3::ZERO),
        framed: explicit.is_none() && !inside,
        told: None,
        frames: 0,
        range: None,
        table,
        built: Vec::new(),
        inside: Vec::new(),
        window,
        generation: 0,
    };
    viewer
        .set_crop(crop)
        .map_err(|e| anyhow::anyhow!("{}: --crop {e}", viewer.name))?;
    // The label groups found (the default view frames them) before the camera is placed.
    viewer.label(&state)?;
    let name = viewer.name.clone();
    if explicit.is_none() {
        if inside {
            (state.eye, state.look_at) = (layout.angioscopy_eye, layout.angioscopy_look_at);
            state.up = args.up.unwrap_or(layout.angioscopy_up);
        } else {
            (state.eye, state.look_at) = viewer.framing(&state);
        }
        state.camera().map_err(|e| {
            usage(format!(
                "{name}: no view of it from the front at --fov {fov:?} and {}x{} pixels (widen --fov or give --eye and --look-at): {e}",
                args.size.0,
                args.size.1
            ))
        })?;
    }
    // The first eye named as render names it, --eye or the default view's.
    let label = |_: usize, e: [f64; 3]| match explicit {
        Some(_) => format!("--eye {e:?} mm"),
        None => format!(
            "the default view's eye {e:?} mm (a very narrow --size or --fov puts it far away; give --eye and --look-at)"
        ),
    };
    let first = state.camera().map_err(usage)?;
    check_eyes(viewer.volume(), &name, std::slice::from_ref(&first), &label)?;
    viewer.start = (state.eye, state.look_at, state.up);
    viewer.draw(&state)?;
    if let Some(address) = serving {
        return serve::run(address, &mut state, &mut viewer);
    }

    let stdin = std::io::stdin();
    let interactive = stdin.is_terminal();
    let keep_going = interactive || args.keep_going;
    if interactive {
        note!("commands: iso, label, orbit, tilt, turn, zoom, forward, show, save, help, quit ...");
    }
    let mut input = stdin.lock();
    let mut line = String::new();
    for number in 1u64.. {
        if interactive {
            let _ = write!(std::io::stderr(), "> ");
            let _ = std::io::stderr().flush();
        }
        let read = read_line(&mut input, &mut line, keep_going);
        let outcome = match read {
            Ok(false) => break,
            Ok(true) => run_line(&line, &mut state, &mut viewer),
            Err(LineError::Bad(e)) => Err(usage(e)),
            Err(LineError::Io(e)) => return Err(anyhow::anyhow!(e)),
        };
        match outcome {
            Ok(Next::Go) => {}
            Ok(Next::Quit) => break,
            // A mistake in a command is told at a terminal (or with --keep-going) and the
            // session goes on; from a script it ends the session, as a failure while working
            // does anywhere. The whole message escaped: a name or a value typed may hold
            // control characters.
            Err(e) => {
                let message = format!("line {number}: {}", shown(&format!("{e:#}")));
                match e.downcast_ref::<crate::args::Usage>() {
                    Some(_) if keep_going => note!("error: {message}"),
                    Some(_) => return Err(usage(message)),
                    None => return Err(anyhow::anyhow!(message)),
                }
            }
        }
    }
    Ok(())
}

/// Runs one line's commands in turn, drawing after those that change the picture (once, at
/// the end or before a `save`, `show`, `pick` or `center` that needs it). A refused command ends the line; what the
/// commands before it changed is drawn before the refusal is reported, so the picture is
/// always the state's.
fn run_line(line: &str, state: &mut State, viewer: &mut Viewer) -> Result<Next> {
    // A byte-order mark (which some editors put at the start of a file) is no command.
    let line = line.trim_start_matches('\u{feff}').trim();
    if line.starts_with('#') {
        return Ok(Next::Go);
    }
    let mut dirty = false;
    let mut outcome = Ok(Next::Go);
    for text in line.split(';').map(str::trim).filter(|t| !t.is_empty()) {
        match run_command(text, state, viewer, &mut dirty) {
            Ok(Next::Go) => {}
            done => {
                outcome = done;
                break;
            }
        }
    }
    if dirty {
        viewer.draw(state)?;
    }
    outcome
}

/// Runs one command, `dirty` saying whether the state has changed since the last frame.
fn run_command(
    text: &str,
    state: &mut State,
    viewer: &mut Viewer,
    dirty: &mut bool,
) -> Result<Next> {
    let refused = |e: String| usage(format!("{}: {e}", shown(text)));
    let cmd = parse_command(text).map_err(refused)?;
    match &cmd {
        Command::Save(_) if viewer.told.is_some() => {
            // Served, the browser keeps the picture; no page may write the server's files.
            return Err(refused(
                "not taken from the browser: save the picture from the page".into(),
            ));
        }
        Command::Slice(..) if viewer.told.is_some() => {
            return Err(refused(
                "not taken from the browser: the page shows the slice (its Slice menu)".into(),
            ));
        }
        Command::Slice(plane, path) => {
            viewer.catch_up(state, dirty)?;
            check_output("slice", path, Written::Png)?;
            let picture = viewer
                .slice(state, *plane)
                .map_err(|e| refused(format!("{e:#}")))?;
            write_png(path, &picture.rgb, picture.w, picture.h)
                .map_err(|e| usage(format!("slice: {e:#}")))?;
            // The `firsthit slice` command that draws the same picture.
            let v = |p: DVec3| firsthit_core::xyz(p);
            let mut words = vec!["firsthit".to_string(), "slice".to_string()];
            words.extend(
                input_words(viewer.args, &viewer.options, viewer.crop.as_ref()).map_err(refused)?,
            );
            words.push(format!("--plane={}", plane.name()));
            words.push(format!("--at={}", v(state.look_at)));
            words.push(format!("--mark={}", v(state.look_at)));
            if state.groups.is_empty() {
                let iso = IsoSet::new(&state.iso).map_err(usage)?;
                words.extend(iso.values().iter().map(|t| format!("--iso={t}")));
            } else {
                words.push("--nearest".into());
                words.extend(
                    state
                        .groups
                        .iter()
                        .map(|g| shell_word(&format!("--label={}", g.text))),
                );
                if let Some(table) = &viewer.args.label_names {
                    words.push("--label-names".into());
                    words.push(path_word(table).map_err(refused)?);
                }
            }
            let colors = viewer
                .slice_colors(state)
                .map_err(|e| refused(format!("{e:#}")))?;
            words.extend(colors.iter().map(|c| format!("--color={c}")));
            words.push("-o".into());
            words.push(path_word(path).map_err(refused)?);
            viewer.tell(format!(
                "{} -> {}",
                picture.summary,
                shown(&path.display().to_string())
            ));
            if !picture.marked {
                viewer.tell(format!(
                    "note: {}: the look-at point {} lies beside the slice's picture: not marked",
                    shown(text),
                    firsthit_core::xyz(state.look_at)
                ));
            }
            viewer.say(words.join(" ") + "\n")?;
        }
        Command::Save(path) => {
            viewer.catch_up(state, dirty)?;
            check_output("save", path, Written::Png)?;
            let Some(drawn) = &viewer.drawn else {
                return Err(refused("no picture yet".into()));
            };
            let (w, h) = (drawn.hits.width(), drawn.hits.height());
            // A name that cannot be written is the user's to change: refused, not fatal.
            write_png(path, &drawn.rgb, w, h).map_err(|e| usage(format!("save: {e:#}")))?;
            viewer.tell(format!("saved {}", shown(&path.display().to_string())));
        }
        Command::Show => {
            // The command names the picture drawn: what the line changed so far first.
            viewer.catch_up(state, dirty)?;
            let mut words = vec!["firsthit".to_string(), "render".to_string()];
            words.extend(
                input_words(viewer.args, &viewer.options, viewer.crop.as_ref()).map_err(refused)?,
            );
            words.extend(state.render_flags().iter().map(|f| shell_word(f)));
            if let (Some(table), false) = (&viewer.args.label_names, state.groups.is_empty()) {
                words.push("--label-names".into());
                words.push(path_word(table).map_err(refused)?);
            }
            words.push("-o".into());
            let output = viewer.args.output.as_deref();
            words.push(path_word(output.unwrap_or(Path::new("view.png"))).map_err(refused)?);
            viewer.say(words.join(" ") + "\n")?;
        }
        Command::Help => viewer.say(format!("{HELP}\n"))?,
        Command::Measure(a, b) => {
            // The picture asked about is the one drawn: what the line changed so far first.
            viewer.catch_up(state, dirty)?;
            let at = |px: (u32, u32)| match viewer.surface_at(px) {
                Ok(Some(found)) => Ok(found),
                Ok(None) => Err(refused(format!("no surface under pixel {} {}", px.0, px.1))),
                Err(e) => Err(refused(e)),
            };
            let ((p, _, iso_p), (q, _, iso_q)) = (at(*a)?, at(*b)?);
            let line = format!(
                "measure {} {} {} {}: {:.3} mm from {:.3},{:.3},{:.3} (surface of {iso_p}) to {:.3},{:.3},{:.3} mm (surface of {iso_q})\n",
                a.0,
                a.1,
                b.0,
                b.1,
                p.distance(q),
                p.x,
                p.y,
                p.z,
                q.x,
                q.y,
                q.z
            );
            viewer.say(line)?;
        }
        Command::Pick(px) | Command::Center(px) => {
            // The picture asked about is the one drawn: what the line changed so far first.
            viewer.catch_up(state, dirty)?;
            let found = viewer.surface_at(*px).map_err(refused)?;
            match (&cmd, found) {
                (Command::Pick(_), Some((p, t, surface))) => {
                    let line = format!(
                        "pick {} {}: surface of {surface} at {:.3},{:.3},{:.3} mm, {t:.3} mm from the eye\n",
                        px.0, px.1, p.x, p.y, p.z
                    );
                    viewer.say(line)?
                }
                (Command::Pick(_), None) => {
                    viewer.say(format!("pick {} {}: no surface\n", px.0, px.1))?
                }
                (_, Some((p, _, _))) => change(&Command::LookAt(p), text, state, viewer, dirty)?,
                (_, None) => return Err(refused("no surface at that pixel to look at".into())),
            }
        }
        Command::Crop(crop) => {
            // The volume, not the view, changes: the camera stays where it is. The same crop
            // again changes nothing.
            if *crop != viewer.crop {
                let cut = viewer.cut(crop.as_ref()).map_err(refused)?;
                // The eye checked against what will be drawn before the crop is taken (found
                // by a review: a crop refused at drawing stayed in force, and `show` named
                // it).
                let volume = cut.as_ref().map_or(&viewer.full, |c| &c.0);
                eye_sees(state, volume, &viewer.name, text)?;
                let cut_name = match crop {
                    Some(c) => format!("{} cropped to {}", viewer.name, c.text()),
                    None => viewer.name.clone(),
                };
                let layers = fresh_layers(volume, &cut_name, state)
                    .map_err(|e| refused(format!("{e:#}")))?;
                viewer.commit_with(*crop, cut, layers);
                *dirty = true;
            }
        }
        // The volume, not the view, changes: read again from the file. The same frame or
        // series again changes nothing; another series is read from its first frame.
        Command::Frame(frame) if *frame != viewer.options.frame => {
            if viewer.demo.is_some() {
                return Err(refused("the demo volume has a single frame".into()));
            }
            let options = firsthit_io::Options {
                frame: *frame,
                ..viewer.options.clone()
            };
            viewer.reload(state, options, text)?;
            *dirty = true;
        }
        Command::Series(uid) if viewer.options.series.as_ref() != Some(uid) => {
            if viewer.demo.is_some() {
                return Err(refused("the demo volume is no DICOM series".into()));
            }
            let options = firsthit_io::Options {
                series: Some(uid.clone()),
                frame: 0,
                ..viewer.options.clone()
            };
            viewer.reload(state, options, text)?;
            *dirty = true;
        }
        Command::Frame(_) | Command::Series(_) => {}
        Command::Label(groups) => {
            let names = viewer.args.label_names.as_deref();
            let resolved = groups
                .iter()
                .map(|g| g.resolved(viewer.table.as_ref().zip(names)))
                .collect::<Result<_, String>>()
                .map_err(|e| {
                    refused(match names {
                        None => e.replace(
                            "give --label-names FILE",
                            "begin view with --label-names FILE",
                        ),
                        Some(_) => e,
                    })
                })?;
            change(&Command::Label(resolved), text, state, viewer, dirty)?;
        }
        Command::Quit => return Ok(Next::Quit),
        _ => change(&cmd, text, state, viewer, dirty)?,
    }
    Ok(Next::Go)
}

/// Whether the current camera's eye is within reach of `volume` (named `name`), the volume a
/// command typed as `text` would have drawn from now on.
fn eye_sees(state: &State, volume: &AnyVolume, name: &str, text: &str) -> Result<()> {
    let camera = state.camera().map_err(usage)?;
    check_eyes(volume, name, std::slice::from_ref(&camera), &|_, e| {
        format!("{}: the eye {e:?} mm", shown(text))
    })
}

/// Applies `cmd` (typed as `text`), a change of the picture, to `state` once its camera is
/// accepted and its eye is within the volume's reach; `dirty` if the state changed.
fn change(
    cmd: &Command,
    text: &str,
    state: &mut State,
    viewer: &mut Viewer,
    dirty: &mut bool,
) -> Result<()> {
    let changed = state
        .apply(cmd, &|s| viewer.front(s))
        .map_err(|e| usage(format!("{}: {e}", shown(text))))?;
    let camera = changed.camera().map_err(usage)?;
    check_eyes(
        viewer.volume(),
        &viewer.name,
        std::slice::from_ref(&camera),
        &|_, e| format!("{}: the eye {e:?} mm", shown(text)),
    )?;
    // Told once, when a change brings the up within a degree of the view (as render tells).
    let steep = |s: &State| crate::render::steep_up_degrees(s.up, s.look_at - s.eye);
    if let (Some(degrees), None) = (steep(&changed), steep(state)) {
        viewer.tell(format!(
            "note: {}: the up {} lies {degrees:.2} degrees from the view direction: the \
             picture's roll hangs on that (give an 'up' across the view)",
            shown(text),
            firsthit_core::xyz(changed.up)
        ));
    }
    // The label groups found (and a group that is not there refused) before the state
    // takes them.
    viewer
        .label(&changed)
        .map_err(|e| usage(format!("{}: {e:#}", shown(text))))?;
    *dirty |= changed != *state;
    *state = changed;
    Ok(())
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    fn state() -> State {
        State {
            iso: vec![200.0],
            iso_given: false,
            colors: Vec::new(),
            eye: DVec3::new(0.0, -100.0, 0.0),
            look_at: DVec3::ZERO,
            up: DVec3::Z,
            fov: 30.0,
            size: (64, 48),
            renderer: RendererKind::Cell,
            intersection: IntersectionKind::default(),
            orientation: false,
            groups: Vec::new(),
            smooth: 0,
        }
    }

    /// `front` for `apply`: always the view of `s`.
    fn front_of(s: &State) -> impl Fn(&State) -> (DVec3, DVec3, DVec3) + use<> {
        let start = (s.eye, s.look_at, s.up);
        move |_| start
    }

    fn close(a: DVec3, b: DVec3) -> bool {
        (a - b).length() < 1e-9 * (1.0 + b.length())
    }

    #[test]
    fn commands_parse_and_bad_ones_say_why() {
        assert_eq!(
            parse_command("iso 450 -500"),
            Ok(Command::Iso(vec![450.0, -500.0]))
        );
        assert_eq!(parse_command("  orbit   -30 "), Ok(Command::Orbit(-30.0)));
        assert_eq!(
            parse_command("eye 1,-2,3.5"),
            Ok(Command::Eye(DVec3::new(1.0, -2.0, 3.5)))
        );
        assert_eq!(parse_command("size 32x16"), Ok(Command::Size((32, 16))));
        assert_eq!(parse_command("pick 3 4"), Ok(Command::Pick((3, 4))));
        assert_eq!(parse_command("centre 0 7"), Ok(Command::Center((0, 7))));
        assert_eq!(
            parse_command("color #ff8000 00ff00"),
            Ok(Command::Color(vec!["FF8000".into(), "00FF00".into()]))
        );
        assert_eq!(parse_command("color"), Ok(Command::Color(vec![])));
        assert_eq!(
            parse_command("intersection exact"),
            Ok(Command::Intersection(IntersectionKind::Exact))
        );
        assert_eq!(
            parse_command("orientation ON"),
            Ok(Command::Orientation(true))
        );
        assert_eq!(
            parse_command("orientation off"),
            Ok(Command::Orientation(false))
        );
        // A name may hold spaces: the rest of the command is the name.
        assert_eq!(
            parse_command(" save  my scan 2.png "),
            Ok(Command::Save("my scan 2.png".into()))
        );
        // Quoted as `show` quotes names.
        assert_eq!(
            parse_command("save 'my scan.png'"),
            Ok(Command::Save("my scan.png".into()))
        );
        assert_eq!(
            parse_command("save \"a.png\""),
            Ok(Command::Save("a.png".into()))
        );
        assert_eq!(
            parse_command("save 'it's.png'"),
            Ok(Command::Save("'it's.png'".into()))
        );
        assert_eq!(
            parse_command("orbit 1 2").unwrap_err(),
            "takes one value (degrees); \"2\" is one too many"
        );
        for (text, needle) in [
            ("iso", "needs a threshold"),
            ("iso 1e40", "beyond the thresholds' range"),
            ("iso nan", "not a finite number"),
            ("orbit", "needs degrees"),
            ("orbit x", "\"x\" is not a number"),
            ("orbit inf", "not finite"),
            ("orbit 360.5", "not within -360..=360 degrees"),
            ("tilt -1e300", "-1e300 is not within -360..=360 degrees"),
            ("zoom -1e300", "-1e300 is not a positive factor"),
            ("save", "needs a file name"),
            ("pick -1 2", "\"-1\" is not a pixel column or row"),
            ("pick 1.5 2", "\"1.5\" is not a pixel column"),
            ("center 1 2 3", "takes X Y; \"3\" is one too many"),
            ("center", "needs a pixel's column and row"),
            ("orientation", "needs on or off"),
            ("orientation yes", "\"yes\" is not on or off"),
            ("zoom 0", "not a positive factor"),
            ("zoom -2", "not a positive factor"),
            ("fov 180", "not in (0, 170]"),
            ("size 0x10", "each side"),
            ("eye 1,2", "is not X,Y,Z"),
            ("color 12345", "is not RRGGBB"),
            ("renderer gpu", "gpu"),
            ("front now", "takes no value"),
            ("spin 30", "\"spin\" is not a command"),
        ] {
            let e = parse_command(text).unwrap_err();
            assert!(e.contains(needle), "{text:?}: {e:?} lacks {needle:?}");
        }
    }

    #[test]
    fn orbit_tilt_and_roll_turn_about_the_look_at_point_and_back() {
        let s = state();
        let front = front_of(&s);
        let distance = s.eye.distance(s.look_at);
        // A quarter orbit to the right puts the eye on the camera's right (+x here).
        let right = s.camera().unwrap().right();
        let o = s.apply(&Command::Orbit(90.0), &front).unwrap();
        assert!(close(o.eye, s.look_at + right * distance), "{:?}", o.eye);
        assert_eq!(o.up, s.up);
        // Tilting 90 degrees puts the eye over the top, looking down; up turns with it.
        let t = s.apply(&Command::Tilt(90.0), &front).unwrap();
        assert!(close(t.eye, DVec3::new(0.0, 0.0, 100.0)), "{:?}", t.eye);
        assert!(close(t.up, DVec3::Y), "{:?}", t.up);
        let r = s.apply(&Command::Roll(90.0), &front).unwrap();
        assert!(close(r.up, right), "{:?}", r.up);
        // Turning and pitching keep the eye and move what it looks at.
        let t = s.apply(&Command::Turn(90.0), &front).unwrap();
        assert_eq!(t.eye, s.eye);
        assert!(
            close(t.look_at, s.eye + right * distance),
            "{:?}",
            t.look_at
        );
        let p = s.apply(&Command::Pitch(90.0), &front).unwrap();
        assert!(
            close(p.look_at, s.eye + DVec3::Z * distance),
            "{:?}",
            p.look_at
        );
        assert!(close(p.up, -DVec3::Y), "{:?}", p.up);
        // Each undone by its opposite, and the distance kept throughout.
        for (cmd, back) in [
            (Command::Orbit(37.0), Command::Orbit(-37.0)),
            (Command::Tilt(-61.0), Command::Tilt(61.0)),
            (Command::Roll(15.0), Command::Roll(-15.0)),
            (Command::Turn(-50.0), Command::Turn(50.0)),
            (Command::Pitch(33.0), Command::Pitch(-33.0)),
            (Command::Zoom(2.5), Command::Zoom(0.4)),
            (Command::Forward(40.0), Command::Forward(-40.0)),
        ] {
            let there = s.apply(&cmd, &front).unwrap();
            assert!(
                (there.eye.distance(there.look_at) - distance).abs() < 1e-9
                    || matches!(cmd, Command::Zoom(_)),
                "{cmd:?}"
            );
            let again = there.apply(&back, &front).unwrap();
            assert!(close(again.eye, s.eye), "{cmd:?}: {:?}", again.eye);
            assert!(close(again.look_at, s.look_at), "{cmd:?}");
            let (a, b) = (again.camera().unwrap(), s.camera().unwrap());
            assert!(close(a.up(), b.up()), "{cmd:?}: {:?}", a.up());
        }
        let z = s.apply(&Command::Zoom(4.0), &front).unwrap();
        assert!(close(z.eye, DVec3::new(0.0, -25.0, 0.0)), "{:?}", z.eye);
        let f = s.apply(&Command::Forward(30.0), &front).unwrap();
        assert!(close(f.eye, DVec3::new(0.0, -70.0, 0.0)));
        assert!(close(f.look_at, DVec3::new(0.0, 30.0, 0.0)));
        // `front` goes back to where the view began, thresholds kept.
        let moved = f.apply(&Command::Iso(vec![5.0]), &front).unwrap();
        let back = moved.apply(&Command::Front, &front).unwrap();
        assert_eq!((back.eye, back.look_at, back.up), (s.eye, s.look_at, s.up));
        assert_eq!(back.iso, vec![5.0]);
        assert!(back.iso_given);
    }

    #[test]
    fn an_orbit_keeps_the_elevation_where_up_is_not_at_right_angles_to_the_view() {
        // Looking down at 45 degrees, up given as +z: the eye circles the look-at point at
        // its height (the property tests below check every turn is rigid and undone).
        let mut s = state();
        s.eye = DVec3::new(0.0, -100.0, 100.0);
        let o = s.apply(&Command::Orbit(90.0), &front_of(&s)).unwrap();
        assert!(close(o.eye, DVec3::new(100.0, 0.0, 100.0)), "{:?}", o.eye);
        assert_eq!(o.up, DVec3::Z);
    }

    #[test]
    fn a_refused_command_names_the_camera_field_and_changes_nothing() {
        let s = state();
        let e = s.apply(&Command::Up(DVec3::Y), &front_of(&s)).unwrap_err();
        assert!(e.contains("camera up") && e.contains("parallel"), "{e}");
        let e = s.apply(&Command::LookAt(s.eye), &front_of(&s)).unwrap_err();
        assert!(e.contains("is the eye position"), "{e}");
        let e = s.apply(&Command::Zoom(1e-320), &front_of(&s)).unwrap_err();
        assert!(e.contains("camera eye"), "{e}");
        let mut two = s.clone();
        two.colors = vec!["FF0000".into()];
        let e = two
            .apply(
                &Command::Color(vec!["FF0000".into(), "00FF00".into()]),
                &front_of(&s),
            )
            .unwrap_err();
        assert!(e.contains("2 colours for 1 threshold"), "{e}");
        let e = s
            .apply(&Command::Iso(vec![1.0, 1.0]), &front_of(&s))
            .unwrap_err();
        assert!(e.contains('1'), "{e}");
    }

    #[test]
    fn label_groups_parse_apply_and_are_shown_as_render_takes_them() {
        let g = |t: &str| crate::labels::parse_group(t).unwrap();
        assert_eq!(
            parse_command("label 17  38,72 1-34"),
            Ok(Command::Label(vec![g("17"), g("38,72"), g("1-34")]))
        );
        // A name with spaces in quotes, as `show` quotes it.
        assert_eq!(
            parse_command("label \"Left Hippocampus\" 'a b' 3"),
            Ok(Command::Label(vec![
                g("Left Hippocampus"),
                g("a b"),
                g("3")
            ]))
        );
        assert_eq!(parse_command("smooth 8"), Ok(Command::Smooth(8)));
        for (text, needle) in [
            ("label", "needs a group of labels"),
            ("label \"open", "the quote is not closed"),
            (
                "label 37 '38'x",
                "\"'38'x\": a space is needed after the closing quote",
            ),
            ("label 'é'é", "a space is needed"),
            ("smooth 9", "\"9\" is not a number of passes, 0..=8"),
            ("smooth -1", "is not a number of passes"),
            ("smooth", "needs passes"),
        ] {
            let e = parse_command(text).unwrap_err();
            assert!(e.contains(needle), "{text:?}: {e:?} lacks {needle:?}");
        }
        let s = state();
        let front = front_of(&s);
        let e = s.apply(&Command::Smooth(1), &front).unwrap_err();
        assert!(e.contains("draw some first"), "{e}");
        let labelled = s
            .apply(&Command::Label(vec![g("17"), g("3,5")]), &front)
            .unwrap();
        let smoothed = labelled.apply(&Command::Smooth(2), &front).unwrap();
        let flags = smoothed.render_flags();
        assert_eq!(flags[..3], ["--label=17", "--label=3,5", "--smooth=2"]);
        assert!(!flags.iter().any(|f| f.starts_with("--iso")));
        // A colour per group, and no more.
        let colored = smoothed
            .apply(
                &Command::Color(vec!["FF0000".into(), "00FF00".into()]),
                &front,
            )
            .unwrap();
        let e = colored
            .apply(&Command::Label(vec![g("17")]), &front)
            .unwrap_err();
        assert!(e.contains("2 colours for 1 label group(s)"), "{e}");
        let many: Vec<_> = (0..17).map(|i| g(&i.to_string())).collect();
        let e = s.apply(&Command::Label(many), &front).unwrap_err();
        assert!(e.contains("17 groups: at most 16"), "{e}");
        // Thresholds again: the groups are let go with their colours and smoothing (found by
        // a review: the page's colours for two groups refused one threshold).
        let iso = colored.apply(&Command::Iso(vec![300.0]), &front).unwrap();
        assert!(iso.groups.is_empty() && iso.colors.is_empty() && iso.smooth == 0);
        assert!(iso.render_flags().contains(&"--iso=300".into()));
        // And back: the thresholds' colours are not the groups'.
        let c = iso
            .apply(&Command::Color(vec!["FF0000".into()]), &front)
            .unwrap();
        let back = c.apply(&Command::Label(vec![g("17")]), &front).unwrap();
        assert!(back.colors.is_empty() && back.groups.len() == 1);
    }

    #[test]
    fn render_flags_name_every_value_exactly() {
        let mut s = state();
        s.eye = DVec3::new(0.1 + 0.2, -1e-7, 123456.789);
        s.iso = vec![-500.5];
        s.iso_given = true;
        s.renderer = RendererKind::Reference;
        s.colors = vec!["FF8000".into()];
        let flags = s.render_flags();
        assert!(flags.contains(&"--eye=0.30000000000000004,-0.0000001,123456.789".to_string()));
        assert!(flags.contains(&"--iso=-500.5".to_string()));
        assert!(flags.contains(&"--renderer=reference".to_string()));
        assert!(flags.contains(&"--color=FF8000".to_string()));
        assert!(!flags.iter().any(|f| f.starts_with("--intersection")));
        // Each number reads back as the same f64.
        let eye = flags.iter().find_map(|f| f.strip_prefix("--eye=")).unwrap();
        assert_eq!(parse_vec3(eye).unwrap(), s.eye);
        s.iso_given = false;
        assert!(!s.render_flags().iter().any(|f| f.starts_with("--iso")));
    }

    #[test]
    fn shell_words_quote_what_a_shell_would_split() {
        assert_eq!(shell_word("a/b-c.nrrd"), "a/b-c.nrrd");
        assert_eq!(shell_word("my scan.nrrd"), "'my scan.nrrd'");
        assert_eq!(shell_word("it's"), r"'it'\''s'");
        assert_eq!(shell_word(""), "''");
    }

    #[test]
    fn lines_are_read_up_to_a_bound() {
        let mut line = String::new();
        let mut input = std::io::Cursor::new(b"iso 450\r\norbit 30\nlast".to_vec());
        for expected in ["iso 450", "orbit 30", "last"] {
            assert_eq!(read_line(&mut input, &mut line, false), Ok(true));
            assert_eq!(line, expected);
        }
        assert_eq!(read_line(&mut input, &mut line, false), Ok(false));
        let too_long = Err(LineError::Bad(format!(
            "the line is longer than {MAX_LINE} bytes"
        )));
        // Exactly MAX_LINE bytes is a line, with either line end; one more byte is not.
        for end in [&b"\n"[..], b"\r\n", b""] {
            let mut ok = vec![b'#'; MAX_LINE];
            ok.extend(end);
            let mut input = std::io::Cursor::new(ok);
            assert_eq!(read_line(&mut input, &mut line, false), Ok(true), "{end:?}");
            assert_eq!(line.len(), MAX_LINE);
            let mut long = vec![b'#'; MAX_LINE + 1];
            long.extend(end);
            let mut input = std::io::Cursor::new(long);
            assert_eq!(read_line(&mut input, &mut line, false), too_long, "{end:?}");
        }
        // Going on, a longer line is read past: the next line is the one after it.
        let mut long = b"iso ".to_vec();
        long.extend(std::iter::repeat_n(b'1', 3 * MAX_LINE));
        long.extend(b"\norbit 5\n");
        let mut input = std::io::BufReader::with_capacity(64, std::io::Cursor::new(long));
        assert_eq!(read_line(&mut input, &mut line, true), too_long);
        assert_eq!(read_line(&mut input, &mut line, true), Ok(true));
        assert_eq!(line, "orbit 5");
        // Not going on, it is refused as soon as it is too long: an endless line (from
        // /dev/zero) is not read to its end.
        let mut endless = std::io::BufReader::new(std::io::repeat(0));
        assert_eq!(read_line(&mut endless, &mut line, false), too_long);
        let mut input = std::io::Cursor::new(b"iso \xff\nfront\n".to_vec());
        assert_eq!(
            read_line(&mut input, &mut line, true),
            Err(LineError::Bad("the line is not UTF-8 text".into()))
        );
        assert_eq!(read_line(&mut input, &mut line, true), Ok(true));
        assert_eq!(line, "front");
    }

    #[test]
    fn control_characters_are_shown_escaped() {
        assert_eq!(shown("o\u{1b}[2Jrbit 5"), "o\\u{1b}[2Jrbit 5");
        assert_eq!(shown("orbit 1\0"), "orbit 1\\u{0}");
        assert_eq!(shown("iso 450 é"), "iso 450 é");
    }

    #[test]
    fn names_that_read_as_flags_or_are_not_text_are_made_paths_or_refused() {
        assert_eq!(path_word(Path::new("-s.nrrd")), Ok("./-s.nrrd".into()));
        assert_eq!(path_word(Path::new("a b.png")), Ok("'a b.png'".into()));
        #[cfg(unix)]
        {
            use std::os::unix::ffi::OsStrExt;
            let name = std::ffi::OsStr::from_bytes(b"b\xff.nrrd");
            assert!(
                path_word(Path::new(name))
                    .unwrap_err()
                    .contains("not UTF-8")
            );
        }
    }

    mod properties {
        use super::*;
        use proptest::prelude::*;

        fn point(r: f64) -> impl Strategy<Value = DVec3> {
            (-r..r, -r..r, -r..r).prop_map(|(x, y, z)| DVec3::new(x, y, z))
        }

        /// A command as a user might type it: a name and words of numbers, lists and junk.
        fn typed() -> impl Strategy<Value = String> {
            let name = prop_oneof![
                Just("iso"),
                Just("color"),
                Just("orbit"),
                Just("tilt"),
                Just("roll"),
                Just("turn"),
                Just("pitch"),
                Just("zoom"),
                Just("forward"),
                Just("eye"),
                Just("look-at"),
                Just("up"),
                Just("fov"),
                Just("size"),
                Just("front"),
                Just("renderer"),
                Just("intersection"),
                Just("label"),
                Just("smooth"),
                Just("spin"),
            ];
            let word = prop_oneof![
                "-?[0-9]{1,4}(\\.[0-9]{1,3})?(e-?[0-9]{1,3})?",
                "-?[0-9.e]{1,6},-?[0-9.e]{1,6},-?[0-9.e]{1,6}",
                "[0-9]{1,5}x[0-9]{1,5}",
                "#?[0-9A-Fa-f]{6}",
                "(fast(:[0-9]{1,3})?|exact|trivial|cell|reference|nan|inf|-inf)",
                "\\PC{0,8}",
            ];
            (name, prop::collection::vec(word, 0..4))
                .prop_map(|(n, words)| format!("{n} {}", words.join(" ")))
        }

        proptest! {
            // The project's fixed seed (FIRSTHIT_PROPTEST_SEED and _CASES override it), no
            // failure files: a counterexample is pinned as a named test.
            #![proptest_config(firsthit_verify::config(3000))]

            /// Whatever is typed is a command or refused, never a panic, and a command
            /// accepted leaves a view `render` takes: a camera, thresholds, colours for them
            /// (or for its label groups, at most 16).
            #[test]
            fn typed_commands_are_refused_or_keep_a_valid_view(
                lines in prop::collection::vec(prop_oneof![typed(), "\\PC{0,30}"], 1..8),
            ) {
                let mut s = state();
                let front = front_of(&s);
                for text in &lines {
                    let Ok(cmd) = parse_command(text) else { continue };
                    if matches!(cmd, Command::Save(_) | Command::Show | Command::Help | Command::Quit) {
                        continue;
                    }
                    if let Ok(next) = s.apply(&cmd, &front) {
                        prop_assert!(next.camera().is_ok(), "{text:?}: {next:?}");
                        prop_assert!(IsoSet::new(&next.iso).is_ok(), "{text:?}");
                        prop_assert!(next.colors.len() <= next.surfaces(), "{text:?}");
                        prop_assert!(next.groups.len() <= crate::labels::MAX_GROUPS, "{text:?}");
                        prop_assert!(next.smooth <= 8, "{text:?}");
                        s = next;
                    }
                }
            }

            /// Each turn moves the camera as a rigid body, its three axes rotated about the
            /// turn's axis, whatever the up given; the opposite turn brings it back.
            #[test]
            fn turns_are_rigid_and_undone_by_their_opposite(
                eye in point(500.0),
                look_at in point(500.0),
                up in point(1.0),
                scale in -250i32..250,
                deg in -360.0f64..360.0,
                which in 0usize..5,
            ) {
                // Up of any length, 1e-250 to 1e250 (its direction is what counts).
                let up = up * 10f64.powi(scale);
                let unit = (up / up.abs().max_element()).normalize();
                let mut s = state();
                (s.eye, s.look_at, s.up) = (eye, look_at, up);
                let Ok(c) = s.camera() else { return Ok(()) };
                // Not within a degree of the view direction, where the camera's up is
                // ill-conditioned.
                prop_assume!(c.forward().cross(unit).length() > 0.02);
                let (cmd, back, axis) = match which {
                    0 => (Command::Orbit(deg), Command::Orbit(-deg), unit),
                    1 => (Command::Turn(deg), Command::Turn(-deg), -unit),
                    2 => (Command::Tilt(deg), Command::Tilt(-deg), -c.right()),
                    3 => (Command::Pitch(deg), Command::Pitch(-deg), c.right()),
                    _ => (Command::Roll(deg), Command::Roll(-deg), c.forward()),
                };
                let front = front_of(&s);
                let t = s.apply(&cmd, &front).unwrap();
                let tc = t.camera().unwrap();
                for (turned, before) in [
                    (tc.forward(), c.forward()),
                    (tc.right(), c.right()),
                    (tc.up(), c.up()),
                ] {
                    let expected = rotate(before, axis, deg);
                    prop_assert!(
                        (turned - expected).length() < 1e-9,
                        "{cmd:?}: {turned:?} against {expected:?}"
                    );
                }
                // The pivot stays put: the look-at point, or the eye.
                let scale = 1.0 + eye.length() + look_at.length();
                let pivot_kept = match which {
                    0 | 2 => t.look_at.distance(s.look_at),
                    _ => t.eye.distance(s.eye),
                };
                prop_assert!(pivot_kept < 1e-12 * scale, "{cmd:?}: pivot moved {pivot_kept}");
                let again = t.apply(&back, &front).unwrap();
                prop_assert!(again.eye.distance(s.eye) < 1e-9 * scale, "{cmd:?}: {:?}", again.eye);
                prop_assert!(again.look_at.distance(s.look_at) < 1e-9 * scale, "{cmd:?}");
                let up_off = (again.up - s.up) / s.up.abs().max_element();
                prop_assert!(up_off.length() < 1e-9, "{cmd:?}: {:?}", again.up);
            }
        }
    }
}
