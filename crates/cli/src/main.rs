//! `firsthit`: render iso-surfaces of CT and MR volumes from the command line.
//!
//! The binary parses arguments, builds or loads a volume, picks the renderer once per frame
//! through `firsthit_pipeline::render`, and writes pictures and numbers. Every failure ends
//! as one `error: ...` line on stderr and a non-zero exit code; nothing here panics on user
//! input.

/// `eprintln!` that does not panic when standard error is a pipe its reader has closed: the
/// line is lost and the run goes on to its own exit code (`eprintln!` would panic, exit 101).
macro_rules! note {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stderr(), $($arg)*);
    }};
}

mod anim;
mod args;
mod bench;
mod diff;
mod fly;
mod info;
mod labels;
mod load;
mod npy;
mod plot;
mod render;
mod slice;
mod view;

use clap::Parser;
use std::process::ExitCode;

fn main() -> ExitCode {
    // A pixel decoder's panic is contained by the loader and reported as one error line.
    firsthit_io::quiet_decoder_panics();
    let argv: Vec<std::ffi::OsString> = std::env::args_os().collect();
    if let Some(message) = args::missing_value(&argv) {
        note!("error: {message}");
        return ExitCode::from(2);
    }
    let cli = match args::Cli::try_parse_from(&argv) {
        Ok(cli) => cli,
        Err(e) => return args::report_clap_error(e),
    };
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        // A reader that stopped early (`firsthit info x | head -3`) wanted no more.
        Err(e) if broken_pipe(&e) => ExitCode::SUCCESS,
        Err(e) => {
            note!("error: {e:#}");
            // 2 for a mistake in the arguments, as clap uses; 1 for a failure while working.
            if e.downcast_ref::<args::Usage>().is_some() {
                ExitCode::from(2)
            } else {
                ExitCode::FAILURE
            }
        }
    }
}

/// Writes `text` to standard output and flushes it; an error (a closed pipe) is returned,
/// not a panic as `print!`'s.
pub(crate) fn print_out(text: &str) -> anyhow::Result<()> {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    out.write_all(text.as_bytes())
        .and_then(|()| out.flush())
        .map_err(|e| anyhow::Error::new(e).context("writing to standard output"))
}

/// Whether `e` is standard output's pipe closed by its reader.
fn broken_pipe(e: &anyhow::Error) -> bool {
    let mut chain = e.chain();
    chain.any(|c| c.to_string() == "writing to standard output")
        && chain.any(|c| {
            c.downcast_ref::<std::io::Error>()
                .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
        })
}

fn convert(args: &args::ConvertArgs) -> anyhow::Result<()> {
    // What would fail only after the whole series is read.
    render::check_output("-o", &args.output, render::Written::Volume)?;
    let name = args.output.to_string_lossy().to_lowercase();
    let meta_image = name.ends_with(".mha") || name.ends_with(".mhd");
    // A `.mhd`'s data goes into the `.raw` beside it.
    let raw = match meta_image {
        true => firsthit_io::metaimage_data_file(&args.output)
            .map_err(|e| args::usage(e.to_string()))?,
        false => None,
    };
    if args.output.exists() && !args.force {
        return Err(args::usage(format!(
            "-o {}: exists (give --force to replace it)",
            args.output.display()
        )));
    }
    if let Some(raw) = raw.filter(|r| r.exists() && !args.force) {
        return Err(args::usage(format!(
            "-o {}: its data file {} exists (give --force to replace it)",
            args.output.display(),
            raw.display()
        )));
    }
    let mut loaded = load::load(&args.input, &args.raw.options()?)?;
    for w in &loaded.info.warnings {
        note!("warning: {}: {w}", args.input.display());
    }
    let v = &loaded.volume;
    if args.deshear {
        if firsthit_io::needs_deshear(v.dims(), v.voxel_to_world()) {
            let d = load::with_bar(|bar| firsthit_io::deshear(v, &args.input, bar))?;
            note!("note: {}: {}", args.input.display(), d.note);
            loaded.volume = d.volume;
        } else {
            note!(
                "note: {}: --deshear: no shear to take out (the axes are orthogonal to within \
                 half a voxel): written as it is",
                args.input.display()
            );
        }
    }
    let hint = if args.deshear {
        ""
    } else {
        " (--deshear resamples it onto a grid they read)"
    };
    let mgh = [".mgz", ".mgh", ".mgh.gz"]
        .iter()
        .any(|e| name.ends_with(e));
    if meta_image || mgh {
        let write = if mgh {
            firsthit_io::write_mgh
        } else {
            firsthit_io::write_metaimage
        };
        let notes = write(&loaded.volume, loaded.info.space, &args.output, args.force)?;
        for n in notes {
            let hint = if n.contains("orthogonal") { hint } else { "" };
            note!("note: {}: {n}{hint}", args.output.display());
        }
    } else {
        let note =
            firsthit_io::write_nifti1(&loaded.volume, loaded.info.space, &args.output, args.force)?;
        if let Some(n) = note {
            note!("note: {}: {n}{hint}", args.output.display());
        }
        // Found by a review: an Analyze file's guessed orientation came out as sform and
        // qform code 1 without a word, and `info` on the output no longer says it is a guess.
        if loaded.info.space == firsthit_io::Space::Unknown {
            note!(
                "note: {}: the input does not say how it lies ({}): written as scanner \
                 coordinates (sform and qform code 1), which readers will take as known",
                args.output.display(),
                loaded.info.affine_source
            );
        }
    }
    let d = loaded.volume.dims();
    note!(
        "{} ({}, {}x{}x{} {}) -> {}",
        args.input.display(),
        loaded.info.format,
        d[0],
        d[1],
        d[2],
        loaded.volume.sample_type().name(),
        args.output.display()
    );
    Ok(())
}

fn run(cli: args::Cli) -> anyhow::Result<()> {
    let threads = usize::from(cli.threads.unwrap_or(0));
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build_global()
        .map_err(|e| args::usage(format!("--threads {threads}: {e}")))?;
    match cli.command {
        args::Command::Render(r) => render::run(&r),
        args::Command::Info(i) => info::run(&i),
        args::Command::Slice(s) => slice::run(&s),
        args::Command::Convert(c) => convert(&c),
        args::Command::Diff(d) => diff::run(&d),
        args::Command::Bench(b) => bench::run(&b),
        args::Command::View(v) => view::run(&v),
    }
}
