//! Volume loaders: files in, [`firsthit_core::AnyVolume`] with a voxel-to-world affine in
//! patient LPS millimetres out.
//!
//! Every loader treats its input as hostile: sizes computed from a header are checked with
//! checked arithmetic against the bytes actually present before anything is allocated, and
//! every failure is an [`Error`] that names the file, the field and the value. Nothing here
//! panics on a file's content.
//!
//! Formats so far: NRRD (`.nrrd`, detached `.nhdr`; raw, gzip and ascii encodings), MetaImage
//! (`.mha`, `.mhd`: its header put in NRRD's terms, the data decoded as NRRD's), FreeSurfer's
//! MGH (`.mgh`, `.mgz`), NIfTI-1
//! and NIfTI-2 (`.nii`, `.nii.gz`, `.hdr`/`.img` pairs; a `.hdr` without NIfTI's magic as
//! Analyze 7.5) and raw blocks of voxels
//! ([`RawSpec`]), and DICOM files and folders of series (JPEG-LS decoded by [`jpegls`]). Out: NIfTI-1 ([`write_nifti1`]),
//! MetaImage ([`write_metaimage`]), MGH ([`write_mgh`]),
//! a sheared grid resampled first onto an orthogonal one if asked ([`deshear`]).

#![deny(missing_docs)]

mod dicom;
mod error;
mod gz;
pub mod jpeg12;
pub mod jpegls;
mod metaimage;
mod mgh;
mod nifti;
mod nrrd;
mod raw;
mod resample;
pub mod rle;
mod samples;
mod write;

pub use dicom::{load_dicom, quiet_decoder_panics};
pub use error::Error;
pub use metaimage::{load_metaimage, load_metaimage_bytes};
pub use mgh::{MghHeader, load_mgh, load_mgh_bytes, parse_mgh_header};
pub use nifti::{
    NiftiHeader, load_nifti, load_nifti_bytes, parse_analyze_header, parse_nifti_header,
};
pub use nrrd::{load_nrrd, load_nrrd_bytes, parse_nrrd_header};
pub use raw::{Endian, RawSpec, load_raw};
pub use resample::{Desheared, Grid, MAX_GROWTH, deshear, orthogonal_grid};
pub use samples::ScalarType;
pub use write::{
    metaimage_data_file, metaimage_header, mgh_header, needs_deshear, nifti1_header,
    write_metaimage, write_mgh, write_nifti1,
};

use firsthit_core::{AnyVolume, glam::DAffine3};
use std::path::Path;

/// A loaded volume and what was learnt about it on the way.
#[derive(Debug, Clone)]
pub struct Loaded {
    /// The volume, in its stored sample type (or the nearest one firsthit keeps).
    pub volume: AnyVolume,
    /// What the file said, for `firsthit info`.
    pub info: Info,
}

/// Facts about a loaded file.
#[derive(Debug, Clone, PartialEq)]
pub struct Info {
    /// The format, e.g. `NRRD (gzip)` or `raw`.
    pub format: String,
    /// The sample type in the file (it may have been widened on loading).
    pub file_type: ScalarType,
    /// Where the voxel-to-world affine came from, e.g. `space directions + space origin`.
    pub affine_source: String,
    /// The voxel-to-world affine (LPS mm), as loaded.
    pub voxel_to_world: DAffine3,
    /// Things worth telling a user (conversions, assumptions).
    pub warnings: Vec<String>,
    /// The space the affine maps to: the scanner's (every format but NIfTI, and NIfTI's
    /// code 1 or unknown codes) or a NIfTI file's aligned or template space.
    pub space: Space,
    /// How many frames the file holds (4-D NIfTI and NRRD; 1 for a volume), of which one
    /// was read.
    pub frames: usize,
    /// The display window the file suggests, centre and width in the volume's units
    /// (DICOM's WindowCenter and WindowWidth, of the middle slice), if any.
    pub window: Option<(f64, f64)>,
}

/// What a NIfTI affine's world coordinates are (its sform or qform code, 1 to 5): `convert`
/// writes it back (found by a review: an MNI template came out as scanner coordinates).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum Space {
    /// Scanner coordinates (code 1), as DICOM and NRRD give them.
    #[default]
    Scanner,
    /// Aligned to another file's (code 2).
    Aligned,
    /// Talairach-Tournoux atlas space (code 3).
    Talairach,
    /// MNI-152 template space (code 4).
    Mni152,
    /// Another template's space (code 5).
    Template,
    /// Not said: a NIfTI file with both form codes 0 (placed by pixdim), a NRRD file without
    /// a space. Written back as scanner coordinates (code 1), aloud: NIfTI's code 0 would
    /// have readers place the grid anew, centred, which a crop or resampling would move.
    Unknown,
}

impl Space {
    /// The space of NIfTI code `code`: unknown for 0, scanner for 1 and for codes NIfTI
    /// does not define.
    pub fn from_nifti_code(code: i32) -> Space {
        match code {
            0 => Space::Unknown,
            2 => Space::Aligned,
            3 => Space::Talairach,
            4 => Space::Mni152,
            5 => Space::Template,
            _ => Space::Scanner,
        }
    }

    /// The NIfTI code it is written with (1 to 5; an unknown space as the scanner's, 1).
    pub fn nifti_code(self) -> i16 {
        match self {
            Space::Scanner | Space::Unknown => 1,
            Space::Aligned => 2,
            Space::Talairach => 3,
            Space::Mni152 => 4,
            Space::Template => 5,
        }
    }

    /// What `info` calls it (`... space`).
    pub fn name(self) -> &'static str {
        match self {
            Space::Scanner => "scanner",
            Space::Aligned => "aligned",
            Space::Talairach => "Talairach",
            Space::Mni152 => "MNI-152",
            Space::Template => "template",
            Space::Unknown => "unknown",
        }
    }
}

/// The voxels to keep along each index axis (`--crop`, for a cut-away view): from the first
/// number up to the second, excluded (`None`: to the last voxel).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Crop(pub [(usize, Option<usize>); 3]);

impl Crop {
    /// The half-open voxel ranges `(lo, hi)` it keeps of a volume of `dims`.
    pub fn bounds(&self, dims: [usize; 3]) -> ([usize; 3], [usize; 3]) {
        let lo = self.0.map(|r| r.0);
        let hi = std::array::from_fn(|a| self.0[a].1.unwrap_or(dims[a]));
        (lo, hi)
    }

    /// The crop's text as `--crop` takes it, `i0:i1,j0:j1,k0:k1` (an end left out: to the
    /// last voxel).
    pub fn text(&self) -> String {
        self.0
            .map(|(lo, hi)| match hi {
                Some(hi) => format!("{lo}:{hi}"),
                None => format!("{lo}:"),
            })
            .join(",")
    }

    /// `volume` cut to the crop, which must keep at least two voxels along every axis within
    /// the volume, placed where its voxels lay; and what was kept, for the warnings. An error
    /// says why the crop does not fit (its text, [`Crop::text`], is the caller's to add).
    pub fn cut(&self, volume: &AnyVolume) -> Result<(AnyVolume, String), String> {
        let dims = volume.dims();
        let (lo, hi) = self.bounds(dims);
        // Found by a review: a start of usize::MAX overflowed `lo + 2`.
        if let Some(a) = (0..3).find(|&a| !(hi[a] <= dims[a] && lo[a].saturating_add(2) <= hi[a])) {
            let axis = ["i", "j", "k"][a];
            return Err(if lo[a] >= dims[a] {
                format!(
                    "starts at voxel {} along {axis}, beyond its {} (0..{})",
                    lo[a], dims[a], dims[a]
                )
            } else {
                format!(
                    "keeps voxels {}..{} along {axis}, of its {} (0..{}): a crop keeps at \
                     least two voxels along every axis, within the volume",
                    lo[a], hi[a], dims[a], dims[a]
                )
            });
        }
        let cut = volume.crop(lo, hi).map_err(|e| e.to_string())?;
        let note = format!(
            "cropped to voxels i {}..{}, j {}..{}, k {}..{} of {}x{}x{} (--crop {})",
            lo[0],
            hi[0],
            lo[1],
            hi[1],
            lo[2],
            hi[2],
            dims[0],
            dims[1],
            dims[2],
            self.text()
        );
        Ok((cut, note))
    }

    /// `loaded` (read from `path`) [`cut`](Crop::cut) to the crop, its affine moved with it,
    /// the crop said in the warnings.
    pub fn apply(&self, path: &Path, loaded: Loaded) -> Result<Loaded, Error> {
        let (volume, note) = self
            .cut(&loaded.volume)
            .map_err(|e| Error::invalid(path, "--crop", format!("{} {e}", self.text())))?;
        let mut info = loaded.info;
        info.voxel_to_world = volume.voxel_to_world();
        info.warnings.push(note);
        Ok(Loaded { volume, info })
    }
}

/// How to read a file whose format cannot be told from its name.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Options {
    /// Read the file as raw voxels with this layout.
    pub raw: Option<RawSpec>,
    /// Which frame of a 4-D file to read (0 first).
    pub frame: usize,
    /// Which DICOM series to read (SeriesInstanceUID) when a folder holds several.
    pub series: Option<String>,
    /// The voxels to keep (a cut-away view), if not all.
    pub crop: Option<Crop>,
}

/// The bytes of the regular file at `path` (after links), read whole.
/// The bytes of the file at `path` that a loader needs: all of a gzip stream; of a plain file
/// its first `head` bytes, then, where `need` says from them how many the file must hold
/// (its header's size and data), no more than that: a file far longer than its header says
/// is not read whole (found by a review: a 2 GB image beside a header of 60 voxels took
/// 2.1 GB and 4.5 s).
pub(crate) fn read_needed(
    path: &Path,
    head: u64,
    need: &dyn Fn(&[u8]) -> Option<u64>,
) -> Result<Vec<u8>, Error> {
    use std::io::Read;
    regular_file(path)?;
    let io = |e| Error::io(path, e);
    let mut f = std::fs::File::open(path).map_err(io)?;
    let mut b = Vec::new();
    (&mut f).take(head).read_to_end(&mut b).map_err(io)?;
    let limit = if gz::gzipped(&b) { None } else { need(&b) };
    match limit {
        None => f.read_to_end(&mut b),
        Some(n) => (&mut f)
            .take(n.saturating_sub(b.len() as u64))
            .read_to_end(&mut b),
    }
    .map_err(io)?;
    Ok(b)
}

/// `a` with its world's x and y negated: RAS (NIfTI's, FreeSurfer's) to LPS (firsthit's),
/// and back.
pub(crate) fn ras_lps(a: DAffine3) -> DAffine3 {
    let flip =
        firsthit_core::glam::DMat3::from_diagonal(firsthit_core::glam::DVec3::new(-1.0, -1.0, 1.0));
    DAffine3::from_mat3_translation(flip * a.matrix3, flip * a.translation)
}

pub(crate) fn read_regular_file(path: &Path) -> Result<Vec<u8>, Error> {
    regular_file(path)?;
    std::fs::read(path).map_err(|e| Error::io(path, e))
}

/// Refuses a path that is not a regular file (after links): a device or a pipe (`/dev/zero`)
/// would be read without end.
pub(crate) fn regular_file(path: &Path) -> Result<(), Error> {
    let meta = std::fs::metadata(path).map_err(|e| Error::io(path, e))?;
    if meta.is_file() {
        Ok(())
    } else {
        Err(Error::invalid(
            path,
            "file",
            "is not a regular file (a device or a pipe would be read without end)",
        ))
    }
}

/// Whether `path` looks like a DICOM file: a `.dcm` name or the `DICM` marker at byte 128.
fn is_dicom(path: &Path, name: &str) -> bool {
    if name.ends_with(".dcm") || name.ends_with(".dicom") {
        return true;
    }
    let mut head = [0u8; 132];
    std::fs::File::open(path)
        .and_then(|mut f| std::io::Read::read_exact(&mut f, &mut head))
        .is_ok()
        && &head[128..] == b"DICM"
}

/// Told how far a long load has got (the CLI draws it as a progress bar). Only DICOM loads
/// report: reading every file's header, then decoding every slice, both in parallel.
pub trait Progress: Sync {
    /// A stage of `total` steps begins (`stage`: "reading DICOM headers", "decoding DICOM").
    fn begin(&self, stage: &str, total: u64);
    /// One more step of the current stage is done.
    fn step(&self);
}

/// A [`Progress`] that ignores everything.
#[derive(Debug, Clone, Copy, Default)]
pub struct Silent;

impl Progress for Silent {
    fn begin(&self, _stage: &str, _total: u64) {}
    fn step(&self) {}
}

/// Loads the volume at `path`, choosing the loader by `options` or by the file name.
pub fn load(path: &Path, options: &Options) -> Result<Loaded, Error> {
    load_with(path, options, &Silent)
}

/// [`load`], telling `progress` how far it has got.
pub fn load_with(path: &Path, options: &Options, progress: &dyn Progress) -> Result<Loaded, Error> {
    let loaded = load_whole(path, options, progress)?;
    match &options.crop {
        None => Ok(loaded),
        Some(crop) => crop.apply(path, loaded),
    }
}

/// [`load_with`] but for the crop.
fn load_whole(path: &Path, options: &Options, progress: &dyn Progress) -> Result<Loaded, Error> {
    // Options that only one format reads are refused elsewhere rather than ignored.
    let only = |option: &str, value: String, formats: &str| {
        Err(Error::invalid(
            path,
            option,
            format!("{value}: only {formats} files hold more than one"),
        ))
    };
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().to_lowercase())
        .unwrap_or_default();
    let nifti = [".nii", ".nii.gz", ".hdr", ".hdr.gz"]
        .iter()
        .any(|e| name.ends_with(e));
    // A missing file is reported as such, not as a format it does not have; a pipe or a
    // device is refused before it is opened (opening a pipe waits for a writer).
    let meta = std::fs::metadata(path).map_err(|e| Error::io(path, e))?;
    if !meta.is_file() && !meta.is_dir() {
        return Err(Error::invalid(
            path,
            "file",
            "is not a regular file or a folder (a pipe, socket or device): give a file",
        ));
    }
    let nrrd = name.ends_with(".nrrd") || name.ends_with(".nhdr");
    let meta_image = name.ends_with(".mha") || name.ends_with(".mhd");
    let mgh = [".mgh", ".mgz", ".mgh.gz"]
        .iter()
        .any(|e| name.ends_with(e));
    let dicom = meta.is_dir() || is_dicom(path, &name);
    if options.frame > 0
        && (options.raw.is_some() || !(nifti || nrrd || meta_image || mgh || dicom))
    {
        return only(
            "--frame",
            options.frame.to_string(),
            "4-D NIfTI, NRRD, MetaImage and MGH files (and MetaImages of several channels) \
             and DICOM series of several volumes",
        );
    }
    if let Some(series) = &options.series {
        if options.raw.is_some() || !(path.is_dir() || is_dicom(path, &name)) {
            return only("--series", series.clone(), "DICOM");
        }
    }
    if let Some(spec) = &options.raw {
        if meta.is_dir() {
            return Err(Error::invalid(
                path,
                "file",
                "is a folder: --raw-dims and --raw-type describe one file of voxels",
            ));
        }
        return load_raw(path, spec);
    }
    if path.is_dir() {
        return dicom::load_dicom_with(path, options.series.as_deref(), options.frame, progress);
    }
    if nrrd {
        return load_nrrd(path, options.frame);
    }
    if meta_image {
        return load_metaimage(path, options.frame);
    }
    if mgh {
        return load_mgh(path, options.frame);
    }
    if nifti {
        return load_nifti(path, options.frame);
    }
    if is_dicom(path, &name) {
        return dicom::load_dicom_with(path, options.series.as_deref(), options.frame, progress);
    }
    if name.ends_with(".img") || name.ends_with(".img.gz") {
        let original = path.file_name().unwrap_or_default().to_string_lossy();
        let (cut, header) = if name.ends_with(".gz") {
            (7, "hdr.gz")
        } else {
            (4, "hdr")
        };
        let stem = original
            .get(..original.len().saturating_sub(cut))
            .unwrap_or(&original);
        return Err(Error::unsupported(
            path,
            "format",
            format!(
                "{original:?}: a NIfTI-1 or Analyze 7.5 pair is read from its header: give {stem}.{header} (the image beside it is found by its name)"
            ),
        ));
    }
    let original = path.file_name().unwrap_or_default().to_string_lossy();
    Err(Error::unsupported(
        path,
        "format",
        format!(
            "{original:?} (readable: a DICOM file (.dcm, or DICM at byte 128) or folder, .nrrd, .nhdr, .mha, .mhd, .mgh, .mgz, .nii, .nii.gz, .hdr (NIfTI-1 or Analyze 7.5), or raw voxels with --raw-dims and --raw-type)"
        ),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A plain file is read as far as its header says it needs, not to its end (a sparse
    /// GiB here); a gzip stream is read whole, whatever the header says; without a word from
    /// the header, the whole file.
    #[test]
    fn a_plain_file_is_read_only_as_far_as_its_header_needs() {
        let dir = tempfile::tempdir().unwrap();
        let long = dir.path().join("long.img");
        std::fs::File::create(&long)
            .unwrap()
            .set_len(1 << 30)
            .unwrap();
        let b = read_needed(&long, 16, &|head| {
            assert_eq!(head.len(), 16);
            Some(100)
        })
        .unwrap();
        assert_eq!(b.len(), 100);
        let short = dir.path().join("short.img");
        std::fs::write(&short, [7u8; 40]).unwrap();
        assert_eq!(read_needed(&short, 16, &|_| Some(100)).unwrap().len(), 40);
        assert_eq!(read_needed(&short, 16, &|_| None).unwrap().len(), 40);
        let zipped = dir.path().join("zipped.img.gz");
        let mut stream = vec![0x1f, 0x8b];
        stream.extend([1u8; 300]);
        std::fs::write(&zipped, &stream).unwrap();
        assert_eq!(read_needed(&zipped, 16, &|_| Some(20)).unwrap().len(), 302);
    }
}
