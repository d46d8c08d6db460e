//! Writing NIfTI-1, MetaImage and MGH: what `firsthit convert` produces, readable by any
//! NIfTI reader, by ITK (and so 3D Slicer, elastix) and by FreeSurfer.

use crate::{Error, Space};
use firsthit_core::{
    AnyVolume, Sample, SampleType, Volume,
    glam::{DAffine3, DMat3, DQuat, DVec3},
    with_volume,
};
use std::io::Write;
use std::path::Path;

/// The qform of the linear part `m` of a `dims` grid: a rotation (as NIfTI's quaternion b,
/// c, d), zooms and qfac. A shear (gantry tilt) has no qform; the rotation Gram-Schmidt
/// makes of the axes (in `resample::axis_order`: the axis a tilt moved turned, an axis of
/// one voxel, whose direction is free, before any other) is used, and the sform, which
/// readers prefer, keeps the exact affine.
fn qform(m: DMat3, dims: [usize; 3]) -> ([f64; 3], DVec3, f64) {
    let zooms = DVec3::new(m.x_axis.length(), m.y_axis.length(), m.z_axis.length());
    let mut r = crate::resample::orthonormal(m, crate::resample::axis_order(m, dims));
    let qfac = if r.determinant() < 0.0 { -1.0 } else { 1.0 };
    r.z_axis *= qfac;
    let mut q = DQuat::from_mat3(&r).normalize();
    if q.w < 0.0 {
        q = -q;
    }
    ([q.x, q.y, q.z], zooms, qfac)
}

fn datatype(t: SampleType) -> (i16, i16) {
    match t {
        SampleType::U8 => (2, 8),
        SampleType::I16 => (4, 16),
        SampleType::U16 => (512, 16),
        SampleType::F32 => (16, 32),
    }
}

/// How far (mm) the qform `(quat, zooms, qfac)` puts a corner voxel of a `dims` grid from
/// where the linear part `m` puts it.
fn qform_error(m: DMat3, dims: [usize; 3], (quat, zooms, qfac): ([f64; 3], DVec3, f64)) -> f64 {
    let [b, c, d] = quat;
    let a = (1.0 - (b * b + c * c + d * d)).max(0.0).sqrt();
    let q = DMat3::from_quat(DQuat::from_xyzw(b, c, d, a))
        * DMat3::from_diagonal(DVec3::new(zooms.x, zooms.y, zooms.z * qfac));
    let far = |n: usize| (n as f64 - 1.0).max(0.0);
    (0..8)
        .map(|i| {
            let p = DVec3::new(
                if i & 1 == 1 { far(dims[0]) } else { 0.0 },
                if i & 2 == 2 { far(dims[1]) } else { 0.0 },
                if i & 4 == 4 { far(dims[2]) } else { 0.0 },
            );
            ((m - q) * p).length()
        })
        .fold(0.0, f64::max)
}

/// The qform is only written (code 1) when it places every voxel within this share of the
/// smallest voxel edge of where the sform does: rounding and the hundredths of a degree by
/// which positions drift pass (a reader of the qform is off by less than half a voxel), a
/// gantry tilt does not.
const QFORM_TOLERANCE_VOXELS: f64 = 0.5;

/// Why a qform cannot stand for the RAS linear part `m` of a `dims` grid, if it cannot: a
/// shear (gantry tilt, or an uneven series resampled), which a reader preferring the qform
/// would drop without a word.
fn qform_unset(dims: [usize; 3], m: DMat3, q: ([f64; 3], DVec3, f64)) -> Option<String> {
    let e = qform_error(m, dims, q);
    (e > QFORM_TOLERANCE_VOXELS * q.1.min_element()).then(|| {
        format!(
            "qform left unset (qform_code 0): the affine has a shear no qform can hold (a \
             qform would place voxels up to {e:.3} mm off); the sform holds it exactly, and \
             readers that need an orthonormal grid (ITK, 3D Slicer) refuse the file rather \
             than misplace it"
        )
    })
}

/// Whether the LPS affine `lps` of a `dims` grid holds a shear no qform can hold (one that
/// [`write_nifti1`] writes with the qform unset, and `firsthit convert --deshear` resamples).
pub fn needs_deshear(dims: [usize; 3], lps: DAffine3) -> bool {
    let m = DMat3::from_diagonal(DVec3::new(-1.0, -1.0, 1.0)) * lps.matrix3;
    qform_unset(dims, m, qform(m, dims)).is_some()
}

/// The 352 bytes (header and an empty extension flag) of a little-endian NIfTI-1 file
/// holding `dims` samples of `t` placed by the LPS affine `lps` into `space`: the sform
/// always, the qform only where it places the voxels as the sform does, both with the
/// space's code (1, scanner, for every format but a NIfTI file in a template's space).
pub fn nifti1_header(dims: [usize; 3], t: SampleType, lps: DAffine3, space: Space) -> Vec<u8> {
    header(dims, t, lps, space).0
}

/// [`nifti1_header`], and why the qform was left unset if it was.
fn header(
    dims: [usize; 3],
    t: SampleType,
    lps: DAffine3,
    space: Space,
) -> (Vec<u8>, Option<String>) {
    let ras = crate::ras_lps(lps);
    let mut h = vec![0u8; 352];
    let put =
        |h: &mut [u8], at: usize, bytes: &[u8]| h[at..at + bytes.len()].copy_from_slice(bytes);
    put(&mut h, 0, &348i32.to_le_bytes());
    let dim: [i16; 8] = [
        3,
        dims[0] as i16,
        dims[1] as i16,
        dims[2] as i16,
        1,
        1,
        1,
        1,
    ];
    for (i, d) in dim.iter().enumerate() {
        put(&mut h, 40 + 2 * i, &d.to_le_bytes());
    }
    let (code, bits) = datatype(t);
    put(&mut h, 70, &code.to_le_bytes());
    put(&mut h, 72, &bits.to_le_bytes());
    let (quat, zooms, qfac) = qform(ras.matrix3, dims);
    let unset = qform_unset(dims, ras.matrix3, (quat, zooms, qfac));
    for (i, p) in [qfac, zooms.x, zooms.y, zooms.z, 0.0, 0.0, 0.0, 0.0]
        .iter()
        .enumerate()
    {
        put(&mut h, 76 + 4 * i, &(*p as f32).to_le_bytes());
    }
    put(&mut h, 108, &352f32.to_le_bytes()); // vox_offset
    put(&mut h, 112, &1f32.to_le_bytes()); // scl_slope: values are stored as they are
    put(&mut h, 123, &[2u8]); // xyzt_units: mm
    put(&mut h, 148, b"firsthit convert");
    // Both forms in the space the affine is in (scanner, or the input's template space).
    let qform_code: i16 = if unset.is_some() {
        0
    } else {
        space.nifti_code()
    };
    put(&mut h, 252, &qform_code.to_le_bytes()); // qform_code: the space, or unset
    put(&mut h, 254, &space.nifti_code().to_le_bytes()); // sform_code: the space
    for (i, v) in quat
        .iter()
        .chain(ras.translation.to_array().iter())
        .enumerate()
    {
        put(&mut h, 256 + 4 * i, &(*v as f32).to_le_bytes());
    }
    let m = ras.matrix3;
    for r in 0..3 {
        let row = [m.x_axis[r], m.y_axis[r], m.z_axis[r], ras.translation[r]];
        for (c, v) in row.iter().enumerate() {
            put(&mut h, 280 + 16 * r + 4 * c, &(*v as f32).to_le_bytes());
        }
    }
    put(&mut h, 344, b"n+1\0");
    (h, unset)
}

/// Writes the samples little-endian. On a little-endian machine that is their memory: written
/// as it is (bytemuck's checked cast, no copy); elsewhere converted a block at a time.
fn write_body<T: Sample + ToLe + bytemuck::NoUninit>(
    v: &Volume<T>,
    w: &mut dyn Write,
) -> std::io::Result<()> {
    if cfg!(target_endian = "little") {
        return w.write_all(bytemuck::cast_slice(v.samples()));
    }
    write_blocks(v, w, ToLe::put_le)
}

/// Writes the samples big-endian (MGH's order).
fn write_body_be<T: Sample + ToLe>(v: &Volume<T>, w: &mut dyn Write) -> std::io::Result<()> {
    write_blocks(v, w, ToLe::put_be)
}

/// Writes the samples a block at a time, each as `put` gives its bytes.
fn write_blocks<T: Sample + ToLe>(
    v: &Volume<T>,
    w: &mut dyn Write,
    put: fn(&T, &mut Vec<u8>),
) -> std::io::Result<()> {
    let mut buf = Vec::with_capacity(1 << 20);
    for block in v.samples().chunks((1 << 20) / size_of::<T>()) {
        buf.clear();
        for s in block {
            put(s, &mut buf);
        }
        w.write_all(&buf)?;
    }
    Ok(())
}

/// Little-endian (and big-endian) bytes of a sample.
trait ToLe {
    fn put_le(&self, out: &mut Vec<u8>);
    fn put_be(&self, out: &mut Vec<u8>);
}
macro_rules! to_bytes {
    ($($t:ty),*) => {$(
        impl ToLe for $t {
            fn put_le(&self, out: &mut Vec<u8>) {
                out.extend_from_slice(&self.to_le_bytes());
            }
            fn put_be(&self, out: &mut Vec<u8>) {
                out.extend_from_slice(&self.to_be_bytes());
            }
        }
    )*};
}
to_bytes!(u8, i16, u16, f32);

/// The file name of `path`, as text.
fn name_of(path: &Path) -> String {
    path.file_name()
        .map(|n| n.to_string_lossy().to_string())
        .unwrap_or_default()
}

/// Where `out` is written before [`place`] puts it there: a hidden name of this process's
/// beside it.
fn temporary(out: &Path) -> std::path::PathBuf {
    // Found by a review: a name near the file system's 255 bytes, with the dot, the process
    // id and `.tmp` added, was too long to create. The temporary one keeps 200 bytes of it.
    let name = name_of(out);
    let mut cut = name.len().min(200);
    while !name.is_char_boundary(cut) {
        cut -= 1;
    }
    out.with_file_name(format!(".{}.{}.tmp", &name[..cut], std::process::id()))
}

/// Refuses to replace `out` unless `force`.
fn refuse_existing(out: &Path, force: bool) -> Result<(), Error> {
    if out.exists() && !force {
        return Err(Error::invalid(
            out,
            "output",
            "exists (give --force to replace it)",
        ));
    }
    Ok(())
}

/// Puts the finished file `tmp` at `out`. With `force` a rename, which replaces any file
/// there; without, a hard link, which fails if `out` exists, so that a file that appeared
/// there since the caller looked is not replaced either (on a file system without hard
/// links, a rename after one more look). `tmp` is gone afterwards unless this fails.
fn place(tmp: &Path, out: &Path, force: bool) -> std::io::Result<()> {
    if force {
        return std::fs::rename(tmp, out);
    }
    match std::fs::hard_link(tmp, out) {
        Ok(()) => std::fs::remove_file(tmp),
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists || out.exists() => {
            Err(std::io::Error::new(
                std::io::ErrorKind::AlreadyExists,
                "exists: it appeared while this was written (give --force to replace it)",
            ))
        }
        Err(_) => std::fs::rename(tmp, out),
    }
}

/// Writes `body` to `out`, gzipped or not, atomically: into a temporary file beside it, put
/// in place by [`place`] (which refuses an existing file unless `force`), removed if anything
/// fails. The NIfTI and MGH writers' one way of writing a file.
fn write_placed(
    out: &Path,
    force: bool,
    gz: bool,
    body: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> Result<(), Error> {
    let tmp = temporary(out);
    let result = (|| -> std::io::Result<()> {
        let mut file = std::io::BufWriter::new(std::fs::File::create(&tmp)?);
        if gz {
            let mut z = flate2::write::GzEncoder::new(file, flate2::Compression::new(6));
            body(&mut z)?;
            z.finish()?.flush()?;
        } else {
            body(&mut file)?;
            file.flush()?;
        }
        place(&tmp, out, force)
    })();
    result.map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        Error::io(out, e)
    })
}

/// Writes `volume` as NIfTI-1 to `out` (gzipped when the name ends in `.gz`), atomically: a
/// temporary file beside it is put in place (hard-linked, or with `force` renamed). Refuses
/// to replace an existing file unless `force`, also one that appears while it is written.
/// The forms carry `space`'s code ([`crate::Info::space`] of the file it was read from).
/// Returns a note when the qform was left unset.
pub fn write_nifti1(
    volume: &AnyVolume,
    space: Space,
    out: &Path,
    force: bool,
) -> Result<Option<String>, Error> {
    refuse_existing(out, force)?;
    if volume.dims().iter().any(|&d| d > i16::MAX as usize) {
        return Err(Error::unsupported(
            out,
            "dims",
            format!("{:?} (NIfTI-1 holds at most 32767 per axis)", volume.dims()),
        ));
    }
    // NIfTI-1 keeps the affine in f32: one beyond its range would be written as infinities,
    // a file no reader takes.
    let a = volume.voxel_to_world();
    let values = a
        .matrix3
        .to_cols_array()
        .into_iter()
        .chain(a.translation.to_array());
    if let Some(v) = values.into_iter().find(|v| !(*v as f32).is_finite()) {
        return Err(Error::unsupported(
            out,
            "affine",
            format!("holds {v:e}, beyond the f32 a NIfTI-1 header stores it in"),
        ));
    }
    let (header, note) = header(
        volume.dims(),
        volume.sample_type(),
        volume.voxel_to_world(),
        space,
    );
    // What is written is what firsthit reads back (found by a review: a spacing of 1e-50,
    // 0 in f32, gave a file no reader takes).
    if let Err(e) = crate::parse_nifti_header(out, &header) {
        return Err(Error::unsupported(
            out,
            "affine",
            format!(
                "{}: as NIfTI-1's f32 header holds it, {}",
                firsthit_core::affine_rows(&a),
                e.problem()
            ),
        ));
    }
    let gz = name_of(out).to_lowercase().ends_with(".gz");
    write_placed(out, force, gz, |w| {
        w.write_all(&header)?;
        with_volume!(volume, v => write_body(v, w))
    })?;
    Ok(note)
}

/// MetaIO's name of a sample type.
fn met_type(t: SampleType) -> &'static str {
    match t {
        SampleType::U8 => "MET_UCHAR",
        SampleType::I16 => "MET_SHORT",
        SampleType::U16 => "MET_USHORT",
        SampleType::F32 => "MET_FLOAT",
    }
}

/// The MetaImage header ITK writes for a `dims` grid of `t` samples placed by `lps`: its
/// axes' directions (unit vectors, axis by axis) and spacings, its origin; the data
/// attached (`compressed`: its zlib stream's length) or in the file `data_file`. Numbers
/// are written as the shortest text that reads back to the same f64.
pub fn metaimage_header(
    dims: [usize; 3],
    t: SampleType,
    lps: DAffine3,
    compressed: Option<usize>,
    data_file: &str,
) -> String {
    let m = lps.matrix3;
    let cols = [m.x_axis, m.y_axis, m.z_axis];
    let spacing = cols.map(|c| c.length());
    let list =
        |v: &mut dyn Iterator<Item = f64>| v.map(|x| x.to_string()).collect::<Vec<_>>().join(" ");
    let mut h = String::from(
        "ObjectType = Image\nNDims = 3\nBinaryData = True\nBinaryDataByteOrderMSB = False\n",
    );
    match compressed {
        Some(n) => h.push_str(&format!(
            "CompressedData = True\nCompressedDataSize = {n}\n"
        )),
        None => h.push_str("CompressedData = False\n"),
    }
    let directions = &mut cols
        .iter()
        .zip(spacing)
        .flat_map(|(c, s)| (*c / s).to_array());
    h.push_str(&format!("TransformMatrix = {}\n", list(directions)));
    h.push_str(&format!(
        "Offset = {}\n",
        list(&mut lps.translation.to_array().into_iter())
    ));
    h.push_str("CenterOfRotation = 0 0 0\n");
    h.push_str(&format!(
        "ElementSpacing = {}\n",
        list(&mut spacing.into_iter())
    ));
    h.push_str(&format!("DimSize = {} {} {}\n", dims[0], dims[1], dims[2]));
    h.push_str(&format!("ElementType = {}\n", met_type(t)));
    h.push_str(&format!("ElementDataFile = {data_file}\n"));
    h
}

/// The data file of the MetaImage `out`: `None` for `.mha` (its data attached), `NAME.raw`
/// beside a `NAME.mhd`; refused for a name ITK would not read as one file (with a `%`, as a
/// pattern; starting with `LIST`, as a list) or that is neither.
pub fn metaimage_data_file(out: &Path) -> Result<Option<std::path::PathBuf>, Error> {
    let name = name_of(out);
    let lower = name.to_lowercase();
    if lower.ends_with(".mha") {
        return Ok(None);
    }
    if !lower.ends_with(".mhd") {
        return Err(Error::invalid(out, "output", "is not named .mha or .mhd"));
    }
    let raw = format!("{}.raw", &name[..name.len() - 4]);
    let misread = if raw.trim() != raw || raw.chars().any(char::is_control) {
        Some("another name, for the blanks at its ends or its control characters")
    } else if raw.contains('%') {
        Some("a pattern of file names, for its %")
    } else if raw.starts_with("LIST") {
        Some("a list of file names, for its LIST")
    } else {
        None
    };
    match misread {
        Some(why) => Err(Error::unsupported(
            out,
            "output",
            format!(
                "{name}: ITK would read its data file's name, {raw}, as {why}: name it \
                 otherwise, or .mha (the data attached)"
            ),
        )),
        None => Ok(Some(out.with_file_name(raw))),
    }
}

/// Writes `volume` as MetaImage to `out`: `.mha` with the data attached and zlib-compressed,
/// `.mhd` with it raw in `NAME.raw` beside it (named in the header). Each file is written to
/// a temporary name and put in place as [`write_nifti1`]'s is; neither is replaced unless
/// `force`. MetaImage has no field for what space the coordinates are in (ITK takes them
/// as the scanner's, LPS): what they are is returned as a note if not the scanner's, as is
/// a shear, written as it is (ITK reads it; tools that assume orthogonal axes do not).
pub fn write_metaimage(
    volume: &AnyVolume,
    space: Space,
    out: &Path,
    force: bool,
) -> Result<Vec<String>, Error> {
    // A `.mhd`'s data file, and the temporary name it is written to first.
    let raw = metaimage_data_file(out)?.map(|r| {
        let tmp = temporary(&r);
        (r, tmp)
    });
    refuse_existing(out, force)?;
    if let Some((r, _)) = &raw {
        refuse_existing(r, force)?;
    }
    let (dims, t, lps) = (volume.dims(), volume.sample_type(), volume.voxel_to_world());
    let tmp_out = temporary(out);
    let result = (|| -> std::io::Result<()> {
        let mut w = std::io::BufWriter::new(std::fs::File::create(&tmp_out)?);
        if let Some((raw, tmp_raw)) = &raw {
            let mut r = std::io::BufWriter::new(std::fs::File::create(tmp_raw)?);
            with_volume!(volume, v => write_body(v, &mut r))?;
            r.flush()?;
            w.write_all(metaimage_header(dims, t, lps, None, &name_of(raw)).as_bytes())?;
            w.flush()?;
            place(tmp_raw, raw, force)?;
        } else {
            // ITK needs the stream's length in the header to read attached compressed data.
            let mut z = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::new(6));
            with_volume!(volume, v => write_body(v, &mut z))?;
            let data = z.finish()?;
            w.write_all(metaimage_header(dims, t, lps, Some(data.len()), "LOCAL").as_bytes())?;
            w.write_all(&data)?;
            w.flush()?;
        }
        place(&tmp_out, out, force).inspect_err(|_| {
            if let Some((raw, _)) = &raw {
                let _ = std::fs::remove_file(raw);
            }
        })
    })();
    result.map_err(|e| {
        let _ = std::fs::remove_file(&tmp_out);
        if let Some((_, tmp_raw)) = &raw {
            let _ = std::fs::remove_file(tmp_raw);
        }
        Error::io(out, e)
    })?;
    let mut notes = Vec::new();
    if space != Space::Scanner {
        notes.push(format!(
            "MetaImage has no field for the space the coordinates are in (ITK takes them as \
             the scanner's): they are the input's, in its {} space",
            space.name()
        ));
    }
    if needs_deshear(dims, lps) {
        notes.push(
            "the axes are not orthogonal (a shear, as a gantry tilt gives): written as they \
             are, which ITK reads; tools that assume orthogonal axes misplace such a file"
                .into(),
        );
    }
    Ok(notes)
}

/// FreeSurfer's code of a sample type.
fn mgh_type(t: SampleType) -> i32 {
    match t {
        SampleType::U8 => 0,
        SampleType::I16 => 4,
        SampleType::U16 => 10,
        SampleType::F32 => 3,
    }
}

/// The 284-byte MGH header FreeSurfer writes for a `dims` grid of `t` samples placed by
/// `lps`: delta the axes' lengths, Mdc their directions (RAS, unit vectors, x's first), and
/// Pxyz_c the RAS point at voxel dims / 2, all in f32; goodRASFlag 1. An error names the
/// field and the value that f32 cannot hold.
pub fn mgh_header(dims: [usize; 3], t: SampleType, lps: DAffine3) -> Result<Vec<u8>, String> {
    let ras = crate::ras_lps(lps);
    let m = ras.matrix3;
    let axes = [m.x_axis, m.y_axis, m.z_axis];
    let delta = axes.map(|a| a.length());
    let half = DVec3::new(dims[0] as f64, dims[1] as f64, dims[2] as f64) / 2.0;
    let centre = ras.transform_point3(half);
    let directions = axes
        .iter()
        .zip(delta)
        .flat_map(|(a, d)| (*a / d).to_array());
    let mut floats = Vec::new();
    for (name, values) in [
        ("delta (the voxel's size)", delta.to_vec()),
        ("Mdc (the axes' directions)", directions.collect()),
        ("Pxyz_c (the centre, RAS)", centre.to_array().to_vec()),
    ] {
        // Found by a review: a spacing of 1e-50 was written as 0, a file no reader takes.
        if let Some(v) = values
            .iter()
            .find(|v| !(**v as f32).is_finite() || (**v != 0.0 && **v as f32 == 0.0))
        {
            return Err(format!(
                "{name} holds {v:e}, which the f32 MGH keeps it in cannot hold"
            ));
        }
        floats.extend(values);
    }
    let mut b = Vec::with_capacity(super::mgh::HEADER);
    b.extend(1i32.to_be_bytes());
    for d in dims {
        b.extend((d as i32).to_be_bytes());
    }
    b.extend(1i32.to_be_bytes()); // nframes
    b.extend(mgh_type(t).to_be_bytes());
    b.extend(0i32.to_be_bytes()); // dof
    b.extend(1i16.to_be_bytes()); // goodRASFlag
    for v in floats {
        b.extend((v as f32).to_be_bytes());
    }
    b.resize(super::mgh::HEADER, 0);
    Ok(b)
}

/// How far (mm) the grid `lps` of `dims` moves at its farthest corner when read back as
/// `back`.
fn moved(dims: [usize; 3], lps: DAffine3, back: DAffine3) -> f64 {
    let mut far: f64 = 0.0;
    for corner in 0..8 {
        let p = DVec3::new(
            if corner & 1 == 0 {
                0.0
            } else {
                dims[0] as f64 - 1.0
            },
            if corner & 2 == 0 {
                0.0
            } else {
                dims[1] as f64 - 1.0
            },
            if corner & 4 == 0 {
                0.0
            } else {
                dims[2] as f64 - 1.0
            },
        );
        far = far.max(lps.transform_point3(p).distance(back.transform_point3(p)));
    }
    far
}

/// Writes `volume` as FreeSurfer MGH to `out`, gzipped when it is named `.mgz` or `.gz`,
/// atomically as [`write_nifti1`] writes. The footer's scan parameters (TR, flip angle, TE,
/// TI, FoV) are written as 0, unknown. MGH has no field for what space the coordinates are
/// in (FreeSurfer takes them as the scanner's): what they are is returned as a note if not
/// the scanner's, as is a shear, written as it is (nibabel and FreeSurfer's vox2ras read
/// it; tools that assume orthogonal axes do not).
pub fn write_mgh(
    volume: &AnyVolume,
    space: Space,
    out: &Path,
    force: bool,
) -> Result<Vec<String>, Error> {
    refuse_existing(out, force)?;
    let (dims, t, lps) = (volume.dims(), volume.sample_type(), volume.voxel_to_world());
    if dims.iter().any(|&d| d > i32::MAX as usize) {
        return Err(Error::unsupported(
            out,
            "dims",
            format!("{dims:?} (MGH holds at most 2147483647 per axis)"),
        ));
    }
    let header = mgh_header(dims, t, lps).map_err(|e| Error::unsupported(out, "affine", e))?;
    // What is written is what firsthit reads back: a grid that f32 flattens is refused, and
    // one it moves is said.
    let back = super::mgh::parse_mgh_header(out, &header).map_err(|e| {
        Error::unsupported(
            out,
            "affine",
            format!(
                "{}: as MGH's f32 header holds it, {}",
                firsthit_core::affine_rows(&lps),
                e.problem()
            ),
        )
    })?;
    let drift = moved(dims, lps, back.voxel_to_world);
    let name = name_of(out).to_lowercase();
    let gz = name.ends_with(".mgz") || name.ends_with(".gz");
    write_placed(out, force, gz, |w| {
        w.write_all(&header)?;
        with_volume!(volume, v => write_body_be(v, w))?;
        w.write_all(&[0u8; 20])
    })?;
    let mut notes = Vec::new();
    if space != Space::Scanner {
        notes.push(format!(
            "MGH has no field for the space the coordinates are in (FreeSurfer takes them as \
             the scanner's): they are the input's, in its {} space",
            space.name()
        ));
    }
    let voxel = back.voxel_to_world.matrix3;
    let smallest = [voxel.x_axis, voxel.y_axis, voxel.z_axis]
        .iter()
        .map(|a| a.length())
        .fold(f64::INFINITY, f64::min);
    if drift > 0.01 * smallest {
        notes.push(format!(
            "MGH keeps the geometry in f32: the grid, so far from the origin, is written up \
             to {drift:.3} mm from where it was"
        ));
    }
    if needs_deshear(dims, lps) {
        notes.push(
            "the axes are not orthogonal (a shear, as a gantry tilt gives): written as they \
             are, which nibabel and FreeSurfer's vox2ras read; tools that assume orthogonal \
             axes misplace such a file"
                .into(),
        );
    }
    Ok(notes)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Found by a review against SimpleITK (a bug in the code): a sheared affine (a gantry
    /// tilt) was written with a shear-free qform and code 1 beside the exact sform, two
    /// "scanner" transforms 15.5 mm apart at the corners on a 15 degree tilt, and a reader
    /// preferring the qform placed the volume wrong. Such a qform is now left unset; a
    /// rotated, anisotropic, mirrored grid keeps its qform.
    #[test]
    fn a_qform_is_written_only_where_it_holds_the_affine() {
        let code = |h: &[u8]| i16::from_le_bytes([h[252], h[253]]);
        let dims = [64, 64, 40];
        let r = DMat3::from_axis_angle(DVec3::new(0.3, -0.5, 0.8).normalize(), 0.7);
        let rotated = DAffine3::from_mat3_translation(
            r * DMat3::from_diagonal(DVec3::new(0.7, 0.7, -2.5)),
            DVec3::new(-100.0, 50.0, 20.0),
        );
        assert_eq!(
            header(dims, SampleType::I16, rotated, Space::Scanner).1,
            None
        );
        assert_eq!(
            code(&nifti1_header(
                dims,
                SampleType::I16,
                rotated,
                Space::Scanner
            )),
            1
        );
        // A fiftieth of a degree of tilt (the drift of an MR series' positions) keeps it too.
        let mut m = DMat3::from_diagonal(DVec3::new(0.5, 0.5, 2.0));
        m.z_axis.y = 2.0 * 0.02f64.to_radians().tan();
        let drift = DAffine3::from_mat3_translation(m, DVec3::ZERO);
        assert_eq!(header(dims, SampleType::I16, drift, Space::Scanner).1, None);
        let tilt = 15f64.to_radians();
        let mut m = DMat3::from_diagonal(DVec3::new(0.5, 0.5, 2.0));
        m.z_axis.y = 2.0 * tilt.tan();
        let sheared = DAffine3::from_mat3_translation(m, DVec3::ZERO);
        let note = header(dims, SampleType::I16, sheared, Space::Scanner)
            .1
            .expect("a sheared affine kept its qform");
        assert!(
            note.contains("qform_code 0") && note.contains("shear"),
            "{note}"
        );
        assert_eq!(
            code(&nifti1_header(
                dims,
                SampleType::I16,
                sheared,
                Space::Scanner
            )),
            0
        );
        // The sform is the affine, code 1, either way.
        let h = nifti1_header(dims, SampleType::I16, sheared, Space::Scanner);
        assert_eq!(i16::from_le_bytes([h[254], h[255]]), 1);
        let srow_y_z = f32::from_le_bytes([
            h[280 + 16 + 8],
            h[281 + 16 + 8],
            h[282 + 16 + 8],
            h[283 + 16 + 8],
        ]);
        // RAS: y is negated.
        assert!(
            (f64::from(srow_y_z) + 2.0 * tilt.tan()).abs() < 1e-6,
            "{srow_y_z}"
        );
    }

    #[test]
    fn placing_without_force_keeps_a_file_that_is_there() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().to_path_buf();
        let (tmp, out) = (dir.join("tmp"), dir.join("out.nii"));
        std::fs::write(&tmp, b"new").unwrap();
        std::fs::write(&out, b"old").unwrap();
        let e = place(&tmp, &out, false).expect_err("replaced a file without force");
        assert_eq!(e.kind(), std::io::ErrorKind::AlreadyExists);
        assert!(e.to_string().contains("--force"), "{e}");
        assert_eq!(std::fs::read(&out).unwrap(), b"old");
        // Without a file there it is put in place, and the temporary is gone.
        std::fs::remove_file(&out).unwrap();
        place(&tmp, &out, false).unwrap();
        assert_eq!(std::fs::read(&out).unwrap(), b"new");
        assert!(!tmp.exists());
        // With force, what is there is replaced.
        std::fs::write(&tmp, b"newer").unwrap();
        place(&tmp, &out, true).unwrap();
        assert_eq!(std::fs::read(&out).unwrap(), b"newer");
        assert!(!tmp.exists());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// A volume of `dims` zeros placed by `lps`.
    fn zeros(dims: [usize; 3], lps: DAffine3) -> AnyVolume {
        let n = dims.iter().product();
        AnyVolume::from(Volume::new(dims, vec![0i16; n], lps).unwrap())
    }

    /// Found by a review: what f32 flattens (a spacing of 1e-50) was written, by the MGH and
    /// the NIfTI writer, as a file firsthit itself refuses; a centre beyond f32 was blamed
    /// on the affine's values, which all fit. Each is refused naming what does not fit, and
    /// a grid that f32 moves is written, aloud.
    #[test]
    fn what_an_f32_header_cannot_hold_is_refused_or_said() {
        let tmp = tempfile::tempdir().unwrap();
        let tiny = DAffine3::from_mat3(DMat3::from_diagonal(DVec3::new(1e-50, 1.0, 1.0)));
        for name in ["tiny.mgz", "tiny.nii"] {
            let out = tmp.path().join(name);
            let e = match name.ends_with(".mgz") {
                true => write_mgh(&zeros([2, 2, 2], tiny), Space::Scanner, &out, false).err(),
                false => write_nifti1(&zeros([2, 2, 2], tiny), Space::Scanner, &out, false).err(),
            };
            let e = e.unwrap_or_else(|| panic!("{name} written")).to_string();
            assert!(e.contains(name) && e.contains("1e-50"), "{e}");
            assert!(!out.exists(), "{name}");
        }
        let wide = DAffine3::from_mat3(DMat3::from_diagonal(DVec3::new(1e38, 1.0, 1.0)));
        let e = mgh_header([8, 1, 1], SampleType::I16, wide).unwrap_err();
        assert!(e.starts_with("Pxyz_c (the centre, RAS) holds -4e38"), "{e}");
        let far = DAffine3::from_mat3_translation(
            DMat3::from_diagonal(DVec3::splat(0.5)),
            DVec3::new(1.2e7, -2.3e7, 3.4e7),
        );
        let out = tmp.path().join("far.mgh");
        let notes = write_mgh(&zeros([2, 2, 2], far), Space::Scanner, &out, false).unwrap();
        assert!(
            notes
                .iter()
                .any(|n| n.starts_with("MGH keeps the geometry in f32")),
            "{notes:?}"
        );
        let near = DAffine3::from_mat3_translation(
            DMat3::from_diagonal(DVec3::splat(0.5)),
            DVec3::new(-120.0, 80.0, -600.0),
        );
        let out = tmp.path().join("near.mgh");
        let notes = write_mgh(&zeros([64, 64, 64], near), Space::Scanner, &out, false).unwrap();
        assert!(notes.is_empty(), "{notes:?}");
    }

    /// Found by a review: a name near the file system's 255 bytes could not be written, its
    /// temporary name (the name with a dot, the process id and `.tmp`) too long.
    #[test]
    fn a_long_name_has_a_temporary_name_that_fits() {
        let tmp = tempfile::tempdir().unwrap();
        // A two-byte character across the 200th byte, where the temporary name is cut.
        let name = format!("{}é{}.mgz", "a".repeat(199), "a".repeat(49));
        assert_eq!(name.len(), 254);
        let out = tmp.path().join(&name);
        let dims = [2, 2, 2];
        write_mgh(
            &zeros(dims, DAffine3::IDENTITY),
            Space::Scanner,
            &out,
            false,
        )
        .unwrap();
        assert!(out.exists());
        assert!(name_of(&temporary(&out)).len() <= 255);
    }
}
