#!/usr/bin/env python3
"""Writes FreeSurfer MGH files for the tests into DIR with nibabel's writer: every sample type
MGH holds, plain (.mgh) and gzipped (.mgz; nibabel does not take .mgh.gz), oblique and anisotropic, 4-D; copies of
real volumes given as SOURCES (NIfTI files nibabel reads); and headers written here for what
nibabel's writer never writes (goodRASFlag 0 or -1 over stale geometry, Mdc directions that
are not unit vectors, no footer).

Usage: mgh_cases.py DIR [SOURCE ...]
Prints one line per file: NAME FRAMES, and "freesurfer" where nibabel places it otherwise.
"""
import gzip
import struct
import sys
from pathlib import Path

import nibabel as nib
import numpy as np

out = Path(sys.argv[1])
out.mkdir(parents=True, exist_ok=True)
rng = np.random.default_rng(20261221)
# A rotation about two axes (not symmetric, so that a transposed Mdc shows), then zooms.
c, s = np.cos(0.4), np.sin(0.4)
rotation = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]) @ np.array(
    [[1, 0, 0], [0, np.cos(0.3), -np.sin(0.3)], [0, np.sin(0.3), np.cos(0.3)]])
affine = np.eye(4)
affine[:3, :3] = rotation @ np.diag([0.7, 0.8, 2.5])
affine[:3, 3] = [-10.5, 20.25, -30.0]
written = []


def samples(dtype, shape):
    if np.issubdtype(dtype, np.integer):
        info = np.iinfo(dtype)
        return rng.integers(info.min, info.max, size=shape, endpoint=True, dtype=dtype)
    return (rng.standard_normal(shape) * 1000).astype(dtype)


def save(data, name, a=affine):
    img = nib.MGHImage(data, a)
    nib.save(img, str(out / name))
    frames = data.shape[3] if data.ndim == 4 else 1
    written.append(f"{name} {frames}")


for dt in [np.uint8, np.int16, np.uint16, np.int32, np.float32]:
    for ext in ["mgh", "mgz"]:
        save(samples(dt, (5, 4, 3)), f"type-{np.dtype(dt).name}.{ext}")
save(samples(np.int16, (6, 5, 4, 3)), "four-d.mgz")
save(samples(np.float32, (4, 3, 2, 2)), "four-d-f32.mgh")
# Odd dims: the centre at half the dims, not half of one less.
save(samples(np.int16, (7, 1, 9)), "odd-dims.mgh")

for i, source in enumerate(sys.argv[2:]):
    img = nib.load(source)
    data = np.asanyarray(img.dataobj)
    if data.dtype.byteorder == ">":
        data = data.astype(data.dtype.newbyteorder("="))
    name = f"real-{i}." + ["mgz", "mgh"][i % 2]
    save(data, name, img.affine)


def by_hand(name, dims, code, flag, geometry, body, gz=False, footer=True, note=""):
    head = struct.pack(">7ih", 1, *dims, code, 0, flag) + struct.pack(">15f", *geometry)
    head += b"\0" * (284 - len(head))
    data = head + body + (struct.pack(">5f", 2.0, 0.5, 3.0, 0.0, 0.0) if footer else b"")
    (out / name).write_bytes(gzip.compress(data) if gz else data)
    written.append(f"{name} {dims[3]}{note}")


body = rng.integers(-3000, 3000, size=(3, 4, 5)).astype(">i2").tobytes(order="F")
stale = [0.5, 2.0, 3.0, 0.0, 1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 40.0, -8.0, 2.0]
# Without goodRASFlag above 0 FreeSurfer's mghRead ignores the geometry and takes the grid as
# coronal (LIA); nibabel reads a flag of -1 as set, and its default for 0 is the transpose of
# FreeSurfer's (LSP): for these the test takes the values from nibabel and the affine from
# FreeSurfer's rule ("freesurfer" after the frames).
by_hand("flag-zero.mgh", (3, 4, 5, 1), 4, 0, stale, body, note=" freesurfer")
by_hand("flag-negative.mgz", (3, 4, 5, 1), 4, -1, stale, body, gz=True, note=" freesurfer")
by_hand("not-unit.mgz", (3, 4, 5, 1), 4, 1,
        [1.0, 1.0, 1.0, 1.0, 2.0, 3.0, 2.0, -3.0, 1.0, 0.5, 0.0, 2.0, 1.0, 2.0, 3.0], body, gz=True)
by_hand("no-footer.mgh", (3, 4, 5, 1), 4, 1,
        [1.0, 2.0, 3.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0, -5.0, 6.0, 7.0], body,
        footer=False)

print("\n".join(written))
