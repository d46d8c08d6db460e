//! A small line plot as a PNG (the paper's figure 9): frame time against threshold, two
//! curves, a log time axis, labelled with a built-in 5x7 pixel font.

use anyhow::{Context, Result};
use std::path::Path;

type Rgb = [u8; 3];

/// A canvas of RGB pixels.
struct Canvas {
    w: u32,
    h: u32,
    px: Vec<u8>,
}

impl Canvas {
    fn new(w: u32, h: u32) -> Self {
        Canvas {
            w,
            h,
            px: vec![255; (w * h * 3) as usize],
        }
    }

    fn set(&mut self, x: i64, y: i64, c: Rgb) {
        if x >= 0 && y >= 0 && (x as u32) < self.w && (y as u32) < self.h {
            let i = ((y as u32 * self.w + x as u32) * 3) as usize;
            self.px[i..i + 3].copy_from_slice(&c);
        }
    }

    fn rect(&mut self, x0: i64, y0: i64, x1: i64, y1: i64, c: Rgb) {
        for y in y0..=y1 {
            for x in x0..=x1 {
                self.set(x, y, c);
            }
        }
    }

    /// A line `thick` pixels wide.
    fn line(&mut self, a: (f64, f64), b: (f64, f64), thick: i64, c: Rgb) {
        let steps = ((b.0 - a.0).abs().max((b.1 - a.1).abs()).ceil() as i64).max(1);
        for s in 0..=steps {
            let t = s as f64 / steps as f64;
            let (x, y) = (a.0 + (b.0 - a.0) * t, a.1 + (b.1 - a.1) * t);
            let (x, y) = (x.round() as i64, y.round() as i64);
            let r = thick / 2;
            self.rect(x - r, y - r, x - r + thick - 1, y - r + thick - 1, c);
        }
    }

    /// Text at `(x, y)` (top left), `scale` pixels per font pixel.
    fn text(&mut self, x: i64, y: i64, s: &str, scale: i64, c: Rgb) {
        self.text_in(x, y, s, scale, c, glyph);
    }

    /// Text in `font`: capitals but H and U in their lower-case form, where [`glyph`].
    fn text_in(
        &mut self,
        x: i64,
        y: i64,
        s: &str,
        scale: i64,
        c: Rgb,
        font: fn(char) -> Option<[&'static str; 7]>,
    ) {
        let mut cx = x;
        for ch in s.chars() {
            if let Some(rows) = font(ch).or_else(|| font(ch.to_ascii_lowercase())) {
                for (r, row) in rows.iter().enumerate() {
                    for (k, b) in row.bytes().enumerate() {
                        if b == b'#' {
                            let (px, py) = (cx + k as i64 * scale, y + r as i64 * scale);
                            self.rect(px, py, px + scale - 1, py + scale - 1, c);
                        }
                    }
                }
            }
            cx += 6 * scale;
        }
    }

    /// `label` in the top left corner, at `(x, y)`, of a tile of `w` x `h` pixels, white on a
    /// dark box; left out where it is wider or taller than the tile, rather than drawn over
    /// the next.
    fn label(&mut self, x: i64, y: i64, (w, h): (u32, u32), label: &str) {
        let scale = if w.min(h) >= 160 { 2 } else { 1 };
        // The text's width ends in a glyph gap, the box's right margin; `scale` on the left.
        let bw = scale + Canvas::text_width(label, scale);
        if bw <= i64::from(w) && 9 * scale <= i64::from(h) {
            self.rect(x, y, x + bw - 1, y + 9 * scale - 1, [20, 20, 20]);
            self.text(x + scale, y + scale, label, scale, [255, 255, 255]);
        }
    }

    fn text_width(s: &str, scale: i64) -> i64 {
        s.chars().count() as i64 * 6 * scale
    }

    fn save(&self, path: &Path) -> Result<()> {
        image::save_buffer(
            path,
            &self.px,
            self.w,
            self.h,
            image::ExtendedColorType::Rgb8,
        )
        .with_context(|| format!("writing {}", path.display()))
    }
}

/// A contact sheet: the `tiles` (RGB images of `w` x `h`, each with a label) in a grid of
/// about as many columns as rows, a dark gap between them, each label in the tile's top left
/// corner on a dark box.
pub fn contact_sheet(path: &Path, tiles: &[(String, Vec<u8>)], w: u32, h: u32) -> Result<()> {
    let cols = sheet_columns(tiles.len());
    let (sw, sh) = sheet_size(tiles.len(), w, h);
    // The callers check this before rendering; here it keeps the u32 arithmetic below exact.
    anyhow::ensure!(
        sw * sh <= firsthit_core::MAX_PIXELS,
        "{}: a contact sheet of {sw}x{sh} pixels is over the limit of {}",
        path.display(),
        firsthit_core::MAX_PIXELS
    );
    let (sw, sh) = (sw as u32, sh as u32);
    let mut c = Canvas::new(sw, sh);
    c.rect(0, 0, i64::from(sw) - 1, i64::from(sh) - 1, [40, 40, 40]);
    for (k, (label, px)) in tiles.iter().enumerate() {
        let k = k as u32;
        let (x0, y0) = (GAP + (k % cols) * (w + GAP), GAP + (k / cols) * (h + GAP));
        for y in 0..h {
            let src = (y * w * 3) as usize;
            let dst = (((y0 + y) * sw + x0) * 3) as usize;
            let len = (w * 3) as usize;
            c.px[dst..dst + len].copy_from_slice(&px[src..src + len]);
        }
        c.label(i64::from(x0), i64::from(y0), (w, h), label);
    }
    c.save(path)
}

/// `px`, an RGB image of `w` x `h`, with `label` in its top left corner on a dark box, as a
/// contact sheet's tile has it (a frame of a threshold sweep's animation).
pub fn labelled(px: Vec<u8>, w: u32, h: u32, label: &str) -> Vec<u8> {
    let mut c = Canvas { w, h, px };
    c.label(0, 0, (w, h), label);
    c.px
}

/// The gap around and between the tiles of a contact sheet, in pixels.
const GAP: u32 = 4;

/// Columns of a contact sheet of `n` tiles: about as many as rows.
fn sheet_columns(n: usize) -> u32 {
    ((n.max(1) as f64).sqrt().ceil() as u32).max(1)
}

/// Width and height of a contact sheet of `n` tiles of `w` x `h` (in u64: a caller checks
/// them against a limit before anything is allocated).
pub fn sheet_size(n: usize, w: u32, h: u32) -> (u64, u64) {
    let cols = u64::from(sheet_columns(n));
    let rows = (n.max(1) as u64).div_ceil(cols);
    let gap = u64::from(GAP);
    (
        cols * u64::from(w) + (cols + 1) * gap,
        rows * u64::from(h) + (rows + 1) * gap,
    )
}

/// A threshold as a short label: plain below a million and down to a thousandth, else in
/// exponent form (`1e30`, `2.5e-7`).
pub fn number_label(v: f32) -> String {
    let a = v.abs();
    if a == 0.0 || (1e-3..1e6).contains(&a) {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

/// The patient directions a direction `d` (LPS: +x left, +y posterior, +z superior) points
/// to, as the letters radiology gives them (L or R, P or A, S or I), the largest component
/// first: every component of at least a quarter of its length (a direction more than about
/// 14 degrees out of the plane of the other two), at most three letters.
pub fn direction_letters(d: [f64; 3]) -> String {
    let len = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
    if !(len > 0.0 && len.is_finite()) {
        return String::new();
    }
    let mut parts: Vec<(f64, char)> = [('L', 'R'), ('P', 'A'), ('S', 'I')]
        .iter()
        .zip(d)
        .map(|(&(plus, minus), c)| (c.abs() / len, if c >= 0.0 { plus } else { minus }))
        .filter(|&(m, _)| m >= 0.25)
        .collect();
    parts.sort_by(|a, b| b.0.total_cmp(&a.0));
    parts.into_iter().map(|(_, c)| c).collect()
}

/// `px`, a picture of `w` x `h`, with each edge's middle labelled with the patient directions
/// it faces ([`direction_letters`] of the camera's `right` and `up` and their opposites), in
/// capitals on a dark box, as a radiology viewer labels a picture; a label that does not fit
/// beside the others is left out.
pub fn orientation_labels(px: Vec<u8>, w: u32, h: u32, right: [f64; 3], up: [f64; 3]) -> Vec<u8> {
    let mut c = Canvas { w, h, px };
    let scale = if w.min(h) >= 160 { 2 } else { 1 };
    let neg = |v: [f64; 3]| v.map(|x| -x);
    let (wi, hi) = (i64::from(w), i64::from(h));
    // Box size: a 1-font-pixel margin round the text (whose width ends in a glyph gap).
    let size = |s: &str| (scale + Canvas::text_width(s, scale), 9 * scale);
    let labels = [
        (direction_letters(right), 'r'),
        (direction_letters(neg(right)), 'l'),
        (direction_letters(up), 't'),
        (direction_letters(neg(up)), 'b'),
    ];
    // The widest side label and the top and bottom ones must not meet.
    let side = labels[..2]
        .iter()
        .map(|(s, _)| size(s).0)
        .max()
        .unwrap_or(0);
    for (text, edge) in &labels {
        if text.is_empty() {
            continue;
        }
        let (bw, bh) = size(text);
        let (x, y) = match edge {
            'r' => (wi - bw, (hi - bh) / 2),
            'l' => (0, (hi - bh) / 2),
            't' => ((wi - bw) / 2, 0),
            _ => ((wi - bw) / 2, hi - bh),
        };
        let fits = match edge {
            'r' | 'l' => 2 * side <= wi && 3 * bh <= hi,
            _ => bw + 2 * side <= wi && 2 * bh <= hi,
        };
        if fits {
            c.rect(x, y, x + bw - 1, y + bh - 1, [20, 20, 20]);
            c.text_in(x + scale, y + scale, text, scale, [255, 255, 255], capital);
        }
    }
    c.px
}

/// 5x7 capitals of the patient directions' letters.
fn capital(c: char) -> Option<[&'static str; 7]> {
    Some(match c {
        'L' => [
            "#....", "#....", "#....", "#....", "#....", "#....", "#####",
        ],
        'R' => [
            "####.", "#...#", "#...#", "####.", "#.#..", "#..#.", "#...#",
        ],
        'A' => [
            ".###.", "#...#", "#...#", "#####", "#...#", "#...#", "#...#",
        ],
        'P' => [
            "####.", "#...#", "#...#", "####.", "#....", "#....", "#....",
        ],
        'S' => [
            ".####", "#....", "#....", ".###.", "....#", "....#", "####.",
        ],
        'I' => [
            ".###.", "..#..", "..#..", "..#..", "..#..", "..#..", ".###.",
        ],
        _ => return None,
    })
}

/// 5x7 glyphs of the characters the plot writes.
fn glyph(c: char) -> Option<[&'static str; 7]> {
    Some(match c {
        '0' => [
            ".###.", "#...#", "#..##", "#.#.#", "##..#", "#...#", ".###.",
        ],
        '1' => [
            "..#..", ".##..", "..#..", "..#..", "..#..", "..#..", ".###.",
        ],
        '2' => [
            ".###.", "#...#", "....#", "...#.", "..#..", ".#...", "#####",
        ],
        '3' => [
            "####.", "....#", "....#", ".###.", "....#", "....#", "####.",
        ],
        '4' => [
            "...#.", "..##.", ".#.#.", "#..#.", "#####", "...#.", "...#.",
        ],
        '5' => [
            "#####", "#....", "####.", "....#", "....#", "#...#", ".###.",
        ],
        '6' => [
            "..##.", ".#...", "#....", "####.", "#...#", "#...#", ".###.",
        ],
        '7' => [
            "#####", "....#", "...#.", "..#..", ".#...", ".#...", ".#...",
        ],
        '8' => [
            ".###.", "#...#", "#...#", ".###.", "#...#", "#...#", ".###.",
        ],
        '9' => [
            ".###.", "#...#", "#...#", ".####", "....#", "...#.", ".##..",
        ],
        '.' => [
            ".....", ".....", ".....", ".....", ".....", ".##..", ".##..",
        ],
        ',' => [
            ".....", ".....", ".....", ".....", ".##..", "..#..", ".#...",
        ],
        '-' => [
            ".....", ".....", ".....", "#####", ".....", ".....", ".....",
        ],
        ':' => [
            ".....", ".##..", ".##..", ".....", ".##..", ".##..", ".....",
        ],
        '/' => [
            "....#", "....#", "...#.", "..#..", ".#...", "#....", "#....",
        ],
        '(' => [
            "...#.", "..#..", ".#...", ".#...", ".#...", "..#..", "...#.",
        ],
        ')' => [
            ".#...", "..#..", "...#.", "...#.", "...#.", "..#..", ".#...",
        ],
        'x' => [
            ".....", ".....", "#...#", ".#.#.", "..#..", ".#.#.", "#...#",
        ],
        'a' => [
            ".....", ".....", ".###.", "....#", ".####", "#...#", ".####",
        ],
        'b' => [
            "#....", "#....", "####.", "#...#", "#...#", "#...#", "####.",
        ],
        'c' => [
            ".....", ".....", ".###.", "#....", "#....", "#...#", ".###.",
        ],
        'd' => [
            "....#", "....#", ".####", "#...#", "#...#", "#...#", ".####",
        ],
        'e' => [
            ".....", ".....", ".###.", "#...#", "#####", "#....", ".###.",
        ],
        'f' => [
            "..##.", ".#..#", ".#...", "###..", ".#...", ".#...", ".#...",
        ],
        'g' => [
            ".....", ".....", ".####", "#...#", ".####", "....#", ".###.",
        ],
        'h' => [
            "#....", "#....", "#.##.", "##..#", "#...#", "#...#", "#...#",
        ],
        'i' => [
            "..#..", ".....", ".##..", "..#..", "..#..", "..#..", ".###.",
        ],
        'l' => [
            ".##..", "..#..", "..#..", "..#..", "..#..", "..#..", ".###.",
        ],
        'm' => [
            ".....", ".....", "##.#.", "#.#.#", "#.#.#", "#...#", "#...#",
        ],
        'n' => [
            ".....", ".....", "#.##.", "##..#", "#...#", "#...#", "#...#",
        ],
        'o' => [
            ".....", ".....", ".###.", "#...#", "#...#", "#...#", ".###.",
        ],
        'p' => [
            ".....", ".....", "####.", "#...#", "####.", "#....", "#....",
        ],
        'r' => [
            ".....", ".....", "#.##.", "##..#", "#....", "#....", "#....",
        ],
        's' => [
            ".....", ".....", ".####", "#....", ".###.", "....#", "####.",
        ],
        't' => [
            ".#...", ".#...", "###..", ".#...", ".#...", ".#..#", "..##.",
        ],
        'u' => [
            ".....", ".....", "#...#", "#...#", "#...#", "#..##", ".##.#",
        ],
        'v' => [
            ".....", ".....", "#...#", "#...#", "#...#", ".#.#.", "..#..",
        ],
        'y' => [
            ".....", ".....", "#...#", "#...#", ".####", "....#", ".###.",
        ],
        'H' => [
            "#...#", "#...#", "#...#", "#####", "#...#", "#...#", "#...#",
        ],
        'U' => [
            "#...#", "#...#", "#...#", "#...#", "#...#", "#...#", ".###.",
        ],
        'j' => [
            "...#.", ".....", "..##.", "...#.", "...#.", "#..#.", ".##..",
        ],
        'k' => [
            "#....", "#....", "#..#.", "#.#..", "##...", "#.#..", "#..#.",
        ],
        'q' => [
            ".....", ".....", ".####", "#...#", ".####", "....#", "....#",
        ],
        'w' => [
            ".....", ".....", "#...#", "#...#", "#.#.#", "#.#.#", ".#.#.",
        ],
        'z' => [
            ".....", ".....", "#####", "...#.", "..#..", ".#...", "#####",
        ],
        '_' => [
            ".....", ".....", ".....", ".....", ".....", ".....", "#####",
        ],
        ' ' => [
            ".....", ".....", ".....", ".....", ".....", ".....", ".....",
        ],
        _ => return None,
    })
}

/// A curve: label, colour, points (x, y > 0).
pub struct Curve<'a> {
    pub label: &'a str,
    pub color: Rgb,
    pub points: Vec<(f64, f64)>,
}

/// Writes a plot of `curves` (log y) to `path`.
/// `note` (what was measured, and how) is written small under the title, cut short where the
/// legend begins.
pub fn log_plot(
    path: &Path,
    title: &str,
    note: &str,
    x_label: &str,
    curves: &[Curve],
) -> Result<()> {
    let (w, h) = (900u32, 560u32);
    let mut c = Canvas::new(w, h);
    let (left, right, top, bottom) = (90.0, 870.0, 60.0, 490.0);
    let all = curves.iter().flat_map(|k| k.points.iter());
    let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, 0f64);
    for &(x, y) in all {
        x0 = x0.min(x);
        x1 = x1.max(x);
        if y > 0.0 {
            y0 = y0.min(y);
            y1 = y1.max(y);
        }
    }
    if x0.is_nan() || x1.is_nan() || x0 >= x1 {
        x1 = x0 + 1.0;
    }
    if !(y0 > 0.0 && y1 > 0.0) {
        y0 = 1e-3;
        y1 = 1.0;
    }
    let (d0, d1) = (
        y0.log10().floor() as i32,
        (y1.log10().ceil() as i32).max(y0.log10().floor() as i32 + 1),
    );
    let px = |x: f64| left + (x - x0) / (x1 - x0) * (right - left);
    let py = |y: f64| bottom - (y.log10() - f64::from(d0)) / f64::from(d1 - d0) * (bottom - top);
    let grid = [225, 225, 225];
    let ink = [40, 40, 40];
    // Decades and their labels.
    for d in d0..=d1 {
        let y = py(10f64.powi(d));
        c.line((left, y), (right, y), 1, grid);
        let label = if d >= 0 {
            format!("{}", 10f64.powi(d))
        } else {
            format!("{:.*}", (-d) as usize, 10f64.powi(d))
        };
        c.text(
            left as i64 - 8 - Canvas::text_width(&label, 2),
            y as i64 - 7,
            &label,
            2,
            ink,
        );
    }
    // An x tick per point of the first curve; a label where it does not run into the last.
    if let Some(first) = curves.first() {
        let mut free_from = i64::MIN;
        for &(x, _) in &first.points {
            let xp = px(x);
            c.line((xp, top), (xp, bottom), 1, grid);
            let label = format!("{x:.0}");
            let lx = xp as i64 - Canvas::text_width(&label, 2) / 2;
            if lx >= free_from {
                c.text(lx, bottom as i64 + 10, &label, 2, ink);
                free_from = lx + Canvas::text_width(&label, 2) + 8;
            }
        }
    }
    c.line((left, top), (left, bottom), 2, ink);
    c.line((left, bottom), (right, bottom), 2, ink);
    for k in curves {
        for pair in k.points.windows(2) {
            let (a, b) = (pair[0], pair[1]);
            if a.1 > 0.0 && b.1 > 0.0 {
                c.line((px(a.0), py(a.1)), (px(b.0), py(b.1)), 3, k.color);
            }
        }
        for &(x, y) in &k.points {
            if y > 0.0 {
                let (xp, yp) = (px(x) as i64, py(y) as i64);
                c.rect(xp - 4, yp - 4, xp + 4, yp + 4, k.color);
            }
        }
    }
    c.text(left as i64, 18, title, 2, ink);
    c.text(
        ((left + right) / 2.0) as i64 - Canvas::text_width(x_label, 2) / 2,
        bottom as i64 + 38,
        x_label,
        2,
        ink,
    );
    // Legend, in a row between the title and the plot (right-aligned), where no curve runs.
    let entry = |k: &Curve| 34 + Canvas::text_width(k.label, 2) + 24;
    let mut lx = right as i64 - curves.iter().map(entry).sum::<i64>() + 24;
    let ly = top as i64 - 22;
    let room = ((lx - 16 - left as i64) / 6).max(0) as usize;
    let note: String = if note.chars().count() > room {
        let mut cut: String = note.chars().take(room.saturating_sub(3)).collect();
        cut.push_str("...");
        cut
    } else {
        note.to_string()
    };
    c.text(left as i64, ly + 2, &note, 1, ink);
    for k in curves {
        c.rect(lx, ly + 2, lx + 24, ly + 10, k.color);
        c.text(lx + 34, ly, k.label, 2, ink);
        lx += entry(k);
    }
    c.save(path)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn directions_are_named_as_radiology_names_them() {
        for (d, want) in [
            ([1.0, 0.0, 0.0], "L"),
            ([-1.0, 0.0, 0.0], "R"),
            ([0.0, 1.0, 0.0], "P"),
            ([0.0, -3.0, 0.0], "A"),
            ([0.0, 0.0, 1e-30], "S"),
            ([0.0, 0.0, -1.0], "I"),
            // Oblique: the largest first; a component under a quarter left out.
            ([-0.3, -0.9, 0.0], "AR"),
            ([0.6, 0.0, -0.8], "IL"),
            ([0.2, 0.96, 0.2], "P"),
            ([1.0, 1.0, 1.0], "LPS"),
            ([0.0, 0.0, 0.0], ""),
            ([f64::NAN, 0.0, 1.0], ""),
        ] {
            assert_eq!(direction_letters(d), want, "{d:?}");
        }
    }

    /// The pixels of `px` (`w` wide) in the box from `(x0, y0)` to `(x1, y1)`, excluded.
    fn white_in(px: &[u8], w: u32, (x0, y0): (u32, u32), (x1, y1): (u32, u32)) -> usize {
        (y0..y1)
            .flat_map(|y| (x0..x1).map(move |x| ((y * w + x) * 3) as usize))
            .filter(|&i| px[i..i + 3] == [255; 3])
            .count()
    }

    #[test]
    fn each_edge_gets_its_letters_and_a_small_picture_none() {
        let (w, h) = (120, 90);
        // The front view: right is the patient's right-to-left (+x), up superior.
        let px = orientation_labels(
            vec![0; 120 * 90 * 3],
            w,
            h,
            [1.0, 0.0, 0.0],
            [0.0, 0.0, 1.0],
        );
        // Each label in its own edge's middle, and nothing white elsewhere.
        let boxes = [
            ((113, 40), (120, 49)), // right: L
            ((0, 40), (7, 49)),     // left: R
            ((56, 0), (63, 9)),     // top: S
            ((56, 81), (63, 90)),   // bottom: I
        ];
        let mut total = 0;
        for (a, b) in boxes {
            let n = white_in(&px, w, a, b);
            assert!(n >= 5, "{a:?}: {n} white pixels");
            total += n;
        }
        assert_eq!(white_in(&px, w, (0, 0), (w, h)), total);
        // The letters are the capitals: L is a column and a foot.
        let l: Vec<bool> = (41..48)
            .map(|y| px[((y * w + 114) * 3) as usize] == 255)
            .collect();
        assert!(l.iter().all(|&b| b), "{l:?}");
        // Too small for any label: unchanged.
        let tiny = orientation_labels(
            vec![7; 10 * 10 * 3],
            10,
            10,
            [1.0, 0.0, 0.0],
            [0.0, 0.0, 1.0],
        );
        assert!(tiny.iter().all(|&b| b == 7));
        // Oblique: three letters on each side (19 pixels wide); in a picture 40 wide the top
        // one (7) does not fit between them, and is left out.
        let px = orientation_labels(
            vec![0; 40 * 40 * 3],
            40,
            40,
            [1.0, 1.0, 1.0],
            [0.0, 0.0, 1.0],
        );
        assert_eq!(
            white_in(&px, 40, (0, 0), (40, 9)),
            0,
            "top label drawn over the sides'"
        );
        assert!(
            white_in(&px, 40, (0, 15), (19, 24)) > 0,
            "left label missing"
        );
    }
}
