//! Loading a volume with a progress bar on stderr for loads that take more than a moment.

use firsthit_io::{Error, Loaded, Options, Progress};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::Path;
use std::sync::Mutex;

/// Stages with fewer steps than this finish too fast for a bar to help.
const MIN_STEPS_FOR_A_BAR: u64 = 16;

/// One bar per load stage (headers, then decoding), and the spinner of a large file until a
/// stage's bar takes its place; indicatif hides both when stderr is not a terminal.
#[derive(Default)]
struct LoadBar {
    bar: Mutex<Option<ProgressBar>>,
    spinner: Mutex<Option<ProgressBar>>,
}

impl Progress for LoadBar {
    fn begin(&self, stage: &str, total: u64) {
        let mut bar = self.bar.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(old) = bar.take() {
            old.finish_and_clear();
        }
        if total >= MIN_STEPS_FOR_A_BAR {
            if let Some(s) = self
                .spinner
                .lock()
                .unwrap_or_else(|e| e.into_inner())
                .take()
            {
                s.finish_and_clear();
            }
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
        if let Some(bar) = &*self.bar.lock().unwrap_or_else(|e| e.into_inner()) {
            bar.inc(1);
        }
    }
}

impl Drop for LoadBar {
    fn drop(&mut self) {
        for m in [&mut self.bar, &mut self.spinner] {
            if let Some(bar) = m.get_mut().unwrap_or_else(|e| e.into_inner()).take() {
                bar.finish_and_clear();
            }
        }
    }
}

/// Files smaller than this load too fast for a spinner to help.
const MIN_BYTES_FOR_A_SPINNER: u64 = 64 << 20;

/// Loads `path` as `firsthit_io::load` does, drawing its progress: bars for a DICOM series'
/// stages, a spinner with the time taken for a single large file (NIfTI, NRRD, raw: read
/// and, if gzipped, inflated in one go).
pub fn load(path: &Path, options: &Options) -> Result<Loaded, Error> {
    let size = std::fs::metadata(path)
        .ok()
        .filter(|m| m.is_file())
        .map(|m| m.len());
    let spinner = size.filter(|&b| b >= MIN_BYTES_FOR_A_SPINNER).map(|bytes| {
        let name = path
            .file_name()
            .unwrap_or(path.as_os_str())
            .to_string_lossy();
        let s = ProgressBar::new_spinner()
            .with_style(
                ProgressStyle::with_template("{spinner} {msg} {elapsed}")
                    .unwrap_or_else(|_| ProgressStyle::default_spinner()),
            )
            .with_message(format!("reading {name} ({} MB)", bytes >> 20));
        s.enable_steady_tick(std::time::Duration::from_millis(100));
        s
    });
    let bars = LoadBar {
        bar: Mutex::new(None),
        spinner: Mutex::new(spinner),
    };
    firsthit_io::load_with(path, options, &bars)
}

/// `work` with a bar drawn for the stages it reports (as a load's are).
pub fn with_bar<R>(work: impl FnOnce(&dyn Progress) -> R) -> R {
    work(&LoadBar::default())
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
