#!/usr/bin/env python3
"""Writes NIfTI files covering what the real datasets do not, with nibabel, into OUT_DIR:
qform-only and pixdim-only affines, big-endian data, header/image pairs (plain and gzipped),
every scalar type with and without scaling, and NIfTI-2 uncompressed.

Usage: nifti_cases.py OUT_DIR    (prints the file names written, one a line)
"""
import sys
from pathlib import Path

import nibabel as nib
import numpy as np

out = Path(sys.argv[1])
out.mkdir(parents=True, exist_ok=True)
rng = np.random.default_rng(7)
shape = (7, 5, 4)
angle = 0.4
rot = np.array([[np.cos(angle), -np.sin(angle), 0.0], [np.sin(angle), np.cos(angle), 0.0], [0.0, 0.0, 1.0]])
affine = np.eye(4)
affine[:3, :3] = rot @ np.diag([0.8, 1.1, 2.5])
affine[:3, 3] = [12.5, -30.0, 7.25]
written = []


def save(img, name):
    nib.save(img, str(out / name))
    written.append(name)


def image(dtype, cls=nib.Nifti1Image, scale=None):
    info = np.iinfo(dtype) if np.issubdtype(dtype, np.integer) else None
    lo, hi = (max(info.min, -3000), min(info.max, 3000)) if info else (-5.0, 5.0)
    data = rng.uniform(lo, hi, size=shape).astype(dtype)
    img = cls(data, affine)
    img.header.set_data_dtype(dtype)
    if scale:
        img.header.set_slope_inter(*scale)
    return img


for dt in [np.uint8, np.int8, np.int16, np.uint16, np.int32, np.uint32, np.float32, np.float64]:
    save(image(dt), f"type-{np.dtype(dt).name}.nii")
save(image(np.int16, scale=(0.5, -1024.0)), "scaled-i16.nii")
save(image(np.uint8, scale=(2.0, 10.0)), "scaled-u8-integral.nii")

q = image(np.int16)
q.set_sform(None, code=0)
q.set_qform(affine, code=1)
save(q, "qform-only.nii")

flipped = affine.copy()
flipped[:3, 2] *= -1  # a left-handed grid: qfac -1
qf = nib.Nifti1Image(rng.integers(0, 100, size=shape).astype(np.int16), flipped)
qf.set_sform(None, code=0)
qf.set_qform(flipped, code=1)
save(qf, "qform-qfac-negative.nii")

# Without an affine nibabel writes neither sform nor qform: the reader must fall back to pixdim.
p = nib.Nifti1Image(rng.integers(-100, 100, size=shape).astype(np.int16), None)
p.header.set_zooms((0.9, 1.2, 3.0))
save(p, "pixdim-only.nii")

be = image(np.int16)
be_hdr = be.header.as_byteswapped(">")
save(nib.Nifti1Image(np.asanyarray(be.dataobj), affine, be_hdr), "big-endian.nii")

save(image(np.int16, cls=nib.Nifti1Pair), "pair.img")
save(image(np.float32, cls=nib.Nifti1Pair), "pair-gz.img.gz")
save(image(np.int16, cls=nib.Nifti2Image, scale=(1.5, 3.0)), "nifti2.nii")
save(image(np.float32, cls=nib.Nifti2Image), "nifti2-f32.nii.gz")

four = nib.Nifti1Image(rng.integers(-500, 500, size=shape + (3,)).astype(np.int16), affine)
save(four, "four-d.nii")

for name in written:
    # A pair is opened through its header.
    print(name.replace(".img", ".hdr"))
