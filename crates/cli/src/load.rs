//! Loading a volume with a progress bar on stderr for loads that take more than a moment.

use firsthit_io::{Error, Loaded, Options, Progress};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::Path;
use std::sync::Mutex;

/// Stages with fewer steps than this finish too fast for a bar to help.
const MIN_STEPS_FOR_A_BAR: u64 = 16;

/// One bar per load stage (headers, then decoding); indicatif hides it when stderr is not a
/// terminal.
#[derive(Default)]
struct LoadBar(Mutex<Option<ProgressBar>>);

impl Progress for LoadBar {
    fn begin(&self, stage: &str, total: u64) {
        let mut bar = self.0.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(old) = bar.take() {
            old.finish_and_clear();
        }
        if total >= MIN_STEPS_FOR_A_BAR {
            let style = ProgressStyle::with_template("{msg} {bar:40} {pos}/{len} {elapsed}")
                .unwrap_or_else(|_| ProgressStyle::default_bar());
            *bar = Some(
                ProgressBar::new(total)
                    .with_style(style)
                    .with_message(stage.to_string()),
            );
        }
    }

    fn step(&self) {
        if let Some(bar) = &*self.0.lock().unwrap_or_else(|e| e.into_inner()) {
            bar.inc(1);
        }
    }
}

impl Drop for LoadBar {
    fn drop(&mut self) {
        if let Some(bar) = self.0.get_mut().unwrap_or_else(|e| e.into_inner()).take() {
            bar.finish_and_clear();
        }
    }
}

/// Loads `path` as `firsthit_io::load` does, drawing its progress.
pub fn load(path: &Path, options: &Options) -> Result<Loaded, Error> {
    firsthit_io::load_with(path, options, &LoadBar::default())
}

/// The bytes of a small file the CLI reads whole (a depth map, a CSV): only a regular file,
/// of at most `max` bytes. A device or a pipe (`/dev/zero`) would be read without end, a huge
/// file whole into memory.
pub fn read_small_file(path: &Path, max: u64, what: &str) -> anyhow::Result<Vec<u8>> {
    use anyhow::{Context, bail};
    let meta = std::fs::metadata(path).with_context(|| format!("{}", path.display()))?;
    if !meta.is_file() {
        bail!(
            "{}: is not a regular file (a device or a pipe would be read without end)",
            path.display()
        );
    }
    if meta.len() > max {
        bail!(
            "{}: holds {} bytes; {what} takes at most {max}",
            path.display(),
            meta.len()
        );
    }
    std::fs::read(path).with_context(|| format!("{}", path.display()))
}
