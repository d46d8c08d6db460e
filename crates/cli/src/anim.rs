//! Animations: the frames of a fly-through, a turntable or a threshold sweep in one file
//! (`render -o OUT.gif` or `-o OUT.apng`), written a frame at a time as they are rendered,
//! so that a long fly-through holds one frame in memory, not all of them.
//!
//! * GIF plays everywhere (slides, chat, a report's web page) but holds 256 colours a frame:
//!   each frame gets its own palette (NeuQuant, the `gif` crate's), which bands smooth
//!   shading a little. Its frame delay is in hundredths of a second.
//! * APNG (an animated PNG) is lossless, every frame the PNG `render` would write, and plays
//!   in web browsers; a viewer without APNG shows its first frame.
//!
//! The file is written where it is named, as a PNG is (through a link, its permissions
//! kept), a frame at a time, from when the first frame is rendered: a file there before is
//! replaced from then on. A run that fails after that leaves no file (it is removed; through
//! a link, the file it names is left as far as it was written); one that is interrupted
//! (Ctrl-C) the frames written so far, which viewers play (a GIF without its trailer) or
//! show the first of (an APNG short of frames).

use anyhow::{Context, Result, bail};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

/// The frames per second of an animation when `--fps` is not given.
pub const DEFAULT_FPS: u32 = 10;

/// The most frames per second `--fps` takes: web browsers play a GIF frame of under 2
/// hundredths of a second as 10.
pub const MAX_FPS: u32 = 50;

/// How the frames of an animation are written.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    Gif,
    Apng,
}

impl Format {
    /// The animation an output's name asks for: `.gif` or `.apng`, in any case; `None` for
    /// anything else (a `.png`).
    pub fn of(path: &Path) -> Option<Format> {
        let name = path.file_name()?.to_string_lossy().to_lowercase();
        if name.ends_with(".gif") {
            Some(Format::Gif)
        } else if name.ends_with(".apng") {
            Some(Format::Apng)
        } else {
            None
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Format::Gif => "GIF",
            Format::Apng => "APNG",
        }
    }

    /// The time one frame is shown at `fps`, in seconds, as the format holds it: a GIF's
    /// in whole hundredths (10 fps exactly, 30 fps as 0.03 s), an APNG's as 1/fps.
    pub fn frame_seconds(self, fps: u32) -> f64 {
        match self {
            Format::Gif => f64::from(gif_delay(fps)) / 100.0,
            Format::Apng => 1.0 / f64::from(fps),
        }
    }
}

/// A GIF's frame delay for `fps`, in hundredths of a second (at least 2: see [`MAX_FPS`]).
fn gif_delay(fps: u32) -> u16 {
    let fps = fps.clamp(1, MAX_FPS);
    ((100.0 / f64::from(fps)).round() as u16).max(2)
}

enum Encoder {
    Gif(gif::Encoder<BufWriter<File>>),
    Apng(png::Writer<BufWriter<File>>),
}

/// An animation being written: [`Writer::push`] each frame, then [`Writer::finish`].
/// Dropped unfinished, it removes the file (a regular file; a link is left).
pub struct Writer {
    out: PathBuf,
    encoder: Option<Encoder>,
    frames: usize,
    pushed: usize,
    size: (u32, u32),
    delay: u16,
    /// Finished: nothing to remove.
    done: bool,
}

impl std::fmt::Debug for Writer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Writer")
            .field("out", &self.out)
            .field("frames", &self.frames)
            .field("pushed", &self.pushed)
            .finish_non_exhaustive()
    }
}

impl Writer {
    /// Starts an animation of `frames` frames of `w` x `h` RGB pixels at `fps` frames per
    /// second, played in a loop, at `out`.
    pub fn create(
        out: &Path,
        format: Format,
        frames: usize,
        (w, h): (u32, u32),
        fps: u32,
    ) -> Result<Writer> {
        let shown = || out.display().to_string();
        if frames == 0 {
            bail!("{}: an animation needs a frame", shown());
        }
        if !(1..=MAX_FPS).contains(&fps) {
            bail!(
                "{}: {fps} frames per second is not within 1..={MAX_FPS}",
                shown()
            );
        }
        // A GIF's sides in its u16 fields, refused before the file is touched.
        let gif_sides = match (format, u16::try_from(w), u16::try_from(h)) {
            (Format::Gif, Ok(gw), Ok(gh)) => Some((gw, gh)),
            (Format::Gif, ..) => bail!(
                "{}: {w}x{h}: a GIF holds at most 65535 pixels a side",
                shown()
            ),
            (Format::Apng, ..) => None,
        };
        let file = File::create(out).with_context(|| format!("creating {}", shown()))?;
        let file = BufWriter::new(file);
        let mut writer = Writer {
            out: out.to_path_buf(),
            encoder: None,
            frames,
            pushed: 0,
            size: (w, h),
            delay: gif_delay(fps),
            done: false,
        };
        let encoder = match gif_sides {
            Some((gw, gh)) => {
                let mut e = gif::Encoder::new(file, gw, gh, &[])
                    .with_context(|| format!("writing {}", shown()))?;
                e.set_repeat(gif::Repeat::Infinite)
                    .with_context(|| format!("writing {}", shown()))?;
                Encoder::Gif(e)
            }
            None => {
                let mut e = png::Encoder::new(file, w, h);
                e.set_color(png::ColorType::Rgb);
                e.set_depth(png::BitDepth::Eight);
                e.set_compression(png::Compression::Fast);
                let n = u32::try_from(frames).context("an APNG holds at most 2^32 - 1 frames")?;
                // 0 plays: for ever.
                e.set_animated(n, 0)
                    .and_then(|()| e.set_frame_delay(1, fps as u16))
                    .with_context(|| format!("writing {}", shown()))?;
                let w = e
                    .write_header()
                    .with_context(|| format!("writing {}", shown()))?;
                Encoder::Apng(w)
            }
        };
        writer.encoder = Some(encoder);
        Ok(writer)
    }

    /// Adds the next frame, `w * h * 3` bytes of RGB, rows top to bottom.
    pub fn push(&mut self, rgb: &[u8]) -> Result<()> {
        let (w, h) = self.size;
        anyhow::ensure!(
            self.pushed < self.frames,
            "{}: all its {} frames are written already",
            self.out.display(),
            self.frames
        );
        anyhow::ensure!(
            rgb.len() == w as usize * h as usize * 3,
            "{}: frame {} of {} with {} bytes for {w}x{h} pixels",
            self.out.display(),
            self.pushed,
            self.frames,
            rgb.len()
        );
        let shown = self.out.display().to_string();
        match self.encoder.as_mut() {
            Some(Encoder::Gif(e)) => {
                // Sizes checked at creation to fit in u16.
                let mut frame = gif::Frame::from_rgb_speed(w as u16, h as u16, rgb, GIF_SPEED);
                frame.delay = self.delay;
                e.write_frame(&frame)
                    .with_context(|| format!("writing {shown}"))?;
            }
            Some(Encoder::Apng(e)) => e
                .write_image_data(rgb)
                .with_context(|| format!("writing {shown}"))?,
            None => bail!("{shown}: written after it was finished"),
        }
        self.pushed += 1;
        Ok(())
    }

    /// Ends the file, which must have all its frames.
    pub fn finish(mut self) -> Result<()> {
        let shown = self.out.display().to_string();
        anyhow::ensure!(
            self.pushed == self.frames,
            "{shown}: {} of its {} frames written",
            self.pushed,
            self.frames
        );
        match self.encoder.take() {
            Some(Encoder::Gif(e)) => {
                let mut file = e.into_inner().with_context(|| format!("writing {shown}"))?;
                std::io::Write::flush(&mut file).with_context(|| format!("writing {shown}"))?;
            }
            Some(Encoder::Apng(e)) => e.finish().with_context(|| format!("writing {shown}"))?,
            None => bail!("{shown}: finished twice"),
        }
        self.done = true;
        Ok(())
    }
}

impl Drop for Writer {
    fn drop(&mut self) {
        // Closed first: an open file cannot be removed everywhere.
        drop(self.encoder.take());
        let regular = std::fs::symlink_metadata(&self.out).is_ok_and(|m| m.is_file());
        if !self.done && regular {
            let _ = std::fs::remove_file(&self.out);
        }
    }
}

/// NeuQuant's sampling factor: 1 looks at every pixel (slow), 30 at one in 30; 10 is the
/// `gif` crate's suggestion, about 40 ms a 512 x 512 frame here.
const GIF_SPEED: i32 = 10;

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn the_name_says_which_animation() {
        for (name, format) in [
            ("fly.gif", Some(Format::Gif)),
            ("dir/Fly.GIF", Some(Format::Gif)),
            ("spin.apng", Some(Format::Apng)),
            ("spin.APNG", Some(Format::Apng)),
            ("spin.png", None),
            ("gif", None),
            ("a.gif.png", None),
        ] {
            assert_eq!(Format::of(Path::new(name)), format, "{name}");
        }
    }

    #[test]
    fn a_frames_time_is_what_the_format_can_hold() {
        // GIF: whole hundredths of a second, at least 2.
        for (fps, delay) in [(1, 100), (10, 10), (25, 4), (30, 3), (50, 2), (33, 3)] {
            assert_eq!(gif_delay(fps), delay, "{fps} fps");
        }
        assert_eq!(Format::Gif.frame_seconds(30), 0.03);
        assert_eq!(Format::Apng.frame_seconds(30), 1.0 / 30.0);
    }

    /// `n` frames of `w` x `h`, each a few colours (a GIF palette holds them exactly) in a
    /// pattern that differs from frame to frame.
    fn frames(n: usize, w: u32, h: u32) -> Vec<Vec<u8>> {
        (0..n)
            .map(|f| {
                (0..w * h)
                    .flat_map(|p| {
                        let k = (p as usize * 7 + f * 3) % 5;
                        [(k * 60) as u8, (255 - k * 50) as u8, (f * 40 + k) as u8]
                    })
                    .collect()
            })
            .collect()
    }

    fn write(path: &Path, format: Format, frames: &[Vec<u8>], size: (u32, u32), fps: u32) {
        let mut a = Writer::create(path, format, frames.len(), size, fps).unwrap();
        for f in frames {
            a.push(f).unwrap();
        }
        a.finish().unwrap();
    }

    #[test]
    fn an_apng_holds_every_frame_exactly_with_its_delay() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("a.apng");
        let (w, h) = (7, 5);
        let want = frames(4, w, h);
        write(&path, Format::Apng, &want, (w, h), 25);
        let decoder = png::Decoder::new(std::io::BufReader::new(File::open(&path).unwrap()));
        let mut reader = decoder.read_info().unwrap();
        let info = reader.info();
        let control = info.animation_control.unwrap();
        assert_eq!((control.num_frames, control.num_plays), (4, 0));
        assert_eq!((info.width, info.height), (w, h));
        let mut buf = vec![0; reader.output_buffer_size().unwrap()];
        for (i, want) in want.iter().enumerate() {
            let out = reader.next_frame(&mut buf).unwrap();
            let fc = reader.info().frame_control.unwrap();
            assert_eq!((fc.delay_num, fc.delay_den), (1, 25), "frame {i}");
            assert_eq!(
                (fc.width, fc.height, fc.x_offset, fc.y_offset),
                (w, h, 0, 0)
            );
            assert_eq!(&buf[..out.buffer_size()], &want[..], "frame {i}");
        }
        assert!(reader.next_frame(&mut buf).is_err(), "a fifth frame");
        // Only the animation is left in the folder.
        let names: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
        assert_eq!(names.len(), 1, "{names:?}");
    }

    #[test]
    fn a_gif_holds_every_frame_of_few_colours_exactly_with_its_delay() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("a.gif");
        let (w, h) = (6, 9);
        let want = frames(3, w, h);
        write(&path, Format::Gif, &want, (w, h), 30);
        let mut options = gif::DecodeOptions::new();
        options.set_color_output(gif::ColorOutput::RGBA);
        let mut decoder = options.read_info(File::open(&path).unwrap()).unwrap();
        assert_eq!(decoder.repeat(), gif::Repeat::Infinite);
        let mut got = Vec::new();
        while let Some(frame) = decoder.read_next_frame().unwrap() {
            assert_eq!((frame.width, frame.height), (w as u16, h as u16));
            assert_eq!(frame.delay, 3);
            let rgb: Vec<u8> = frame
                .buffer
                .chunks_exact(4)
                .flat_map(|p| [p[0], p[1], p[2]])
                .collect();
            got.push(rgb);
        }
        assert_eq!(got, want);
    }

    #[test]
    fn a_failed_animation_leaves_nothing_and_a_finished_one_replaces_the_old() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("a.gif");
        std::fs::write(&path, b"old").unwrap();
        let f = frames(2, 3, 3);
        {
            let mut a = Writer::create(&path, Format::Gif, 2, (3, 3), 10).unwrap();
            a.push(&f[0]).unwrap();
            // A frame of the wrong size is refused, naming the file.
            let e = a.push(&[0; 5]).unwrap_err().to_string();
            assert!(e.contains("a.gif") && e.contains("5 bytes"), "{e}");
            // One frame short.
            let e = a.finish().unwrap_err().to_string();
            assert!(e.contains("1 of its 2 frames"), "{e}");
        }
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
        std::fs::write(&path, b"old").unwrap();
        write(&path, Format::Gif, &f, (3, 3), 10);
        assert_eq!(&std::fs::read(&path).unwrap()[..6], b"GIF89a");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
        // Too many frames.
        let mut a = Writer::create(&path, Format::Apng, 1, (3, 3), 10).unwrap();
        a.push(&f[0]).unwrap();
        let e = a.push(&f[1]).unwrap_err().to_string();
        assert!(e.contains("all its 1 frames are written already"), "{e}");
    }

    /// Found by a review: written under a temporary name and renamed, an animation replaced
    /// a link named as the output by a file, and an existing file's permissions by the
    /// default ones; a PNG output writes through the link, into the file.
    #[cfg(unix)]
    #[test]
    fn an_animation_is_written_through_a_link_into_the_file_its_permissions_kept() {
        use std::os::unix::fs::PermissionsExt;
        let dir = tempfile::tempdir().unwrap();
        let (target, link) = (dir.path().join("a.apng"), dir.path().join("link.apng"));
        std::fs::write(&target, b"old").unwrap();
        std::fs::set_permissions(&target, std::fs::Permissions::from_mode(0o600)).unwrap();
        std::os::unix::fs::symlink(&target, &link).unwrap();
        let f = frames(2, 4, 4);
        write(&link, Format::Apng, &f, (4, 4), 10);
        assert!(
            std::fs::symlink_metadata(&link)
                .unwrap()
                .file_type()
                .is_symlink()
        );
        let written = std::fs::read(&target).unwrap();
        assert_eq!(&written[1..4], b"PNG");
        let mode = std::fs::metadata(&target).unwrap().permissions().mode();
        assert_eq!(mode & 0o777, 0o600);
        // Failed through the link: the link is left, and the file it names as far as it was
        // written (the old animation replaced from the first frame on).
        {
            let mut a = Writer::create(&link, Format::Gif, 2, (4, 4), 10).unwrap();
            a.push(&f[0]).unwrap();
        }
        assert!(
            std::fs::symlink_metadata(&link)
                .unwrap()
                .file_type()
                .is_symlink()
        );
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 2);
    }

    #[test]
    fn a_gif_wider_than_it_can_hold_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("wide.gif");
        let e = Writer::create(&path, Format::Gif, 2, (70_000, 1), 10)
            .unwrap_err()
            .to_string();
        assert!(e.contains("65535"), "{e}");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
    }
}
