#!/usr/bin/env python3
"""Writes Analyze 7.5 header and image pairs into DIR with nibabel's writer (AnalyzeImage;
its SPM variants need scipy to write), then sets by hand the fields SPM writes and nibabel's
default reader (Spm2AnalyzeImage) reads: the origin (originator), the scale and intercept
(funused1, funused2), and the cal/gl ranges it scales by when there is no scale. Every
sample type Analyze holds, both byte orders, 4-D, a gzipped pair.

Usage: analyze_cases.py DIR
Prints one line per header: NAME FRAMES.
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
written = []


def samples(dtype, shape):
    if np.issubdtype(dtype, np.integer):
        info = np.iinfo(dtype)
        return rng.integers(max(info.min, -30000), min(info.max, 30000), size=shape, endpoint=True).astype(dtype)
    return (rng.standard_normal(shape) * 1000).astype(dtype)


def save(data, name, zooms=(0.9, 1.1, 2.5), endian="<", patch=None, gz=False):
    img = nib.AnalyzeImage(data, None)
    hdr = img.header
    if endian == ">":
        hdr = hdr.as_byteswapped(">")
        img = nib.AnalyzeImage(data, None, hdr)
    img.header.set_zooms(zooms + (1.0,) * (data.ndim - 3))
    # Gzipped, nibabel writes both files so (NAME.hdr.gz, NAME.img.gz).
    ext = ".gz" if gz else ""
    nib.save(img, str(out / f"{name}.img{ext}"))
    header = out / f"{name}.hdr{ext}"
    head = bytearray(gzip.decompress(header.read_bytes()) if gz else header.read_bytes())
    for at, fmt, value in patch or []:
        head[at:at + struct.calcsize(fmt)] = struct.pack(endian + fmt, *value)
    header.write_bytes(gzip.compress(bytes(head)) if gz else bytes(head))
    frames = data.shape[3] if data.ndim == 4 else 1
    written.append(f"{header.name} {frames}")


ORIGIN, SCALE, CAL, GL = 253, 112, 124, 140
for dt in [np.uint8, np.int16, np.int32, np.float32, np.float64]:
    save(samples(dt, (5, 4, 3)), f"type-{np.dtype(dt).name}")
save(samples(np.int16, (5, 4, 3)), "big-endian", endian=">")
save(samples(np.int16, (7, 6, 5)), "origin", patch=[(ORIGIN, "3h", (4, 2, 5))])
save(samples(np.int16, (7, 6, 5)), "origin-big-endian", endian=">", patch=[(ORIGIN, "3h", (4, 2, 5))])
save(samples(np.int16, (7, 6, 5)), "origin-outside", patch=[(ORIGIN, "3h", (30, 2, 5))])
save(samples(np.int16, (7, 6, 5)), "origin-negative", patch=[(ORIGIN, "3h", (-3, -2, 1))])
save(samples(np.int16, (5, 4, 3)), "scaled", patch=[(SCALE, "2f", (0.25, -100.0))])
save(samples(np.int16, (5, 4, 3)), "scaled-no-intercept", patch=[(SCALE, "2f", (2.0, float("nan")))])
save(samples(np.int16, (5, 4, 3)), "cal-gl", patch=[(CAL, "2f", (1000.0, -1000.0)), (GL, "2i", (4000, -4000))])
save(samples(np.int16, (5, 4, 3)), "cal-without-gl", patch=[(CAL, "2f", (1000.0, -1000.0))])
# nibabel reads a negative voxel size as its length and 0 as 1 mm.
save(samples(np.int16, (5, 4, 3)), "pixdim-odd", patch=[(80, "2f", (-0.9, 0.0))])
save(samples(np.int16, (5, 4, 3, 3)), "four-d")
save(samples(np.float32, (5, 4, 3)), "gzipped", gz=True, patch=[(ORIGIN, "3h", (2, 2, 2))])

print("\n".join(written))
