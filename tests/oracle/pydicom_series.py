#!/usr/bin/env python3
"""Independent oracle for the DICOM tests: a series assembled with pydicom.

Usage: pydicom_series.py DIR OUT_PREFIX
Reads every file in DIR (recursively) that holds pixel data, keeps the largest series, orders
its slices by the projection of ImagePositionPatient on the slice normal, and writes
OUT_PREFIX.json ({"dims": [columns, rows, slices], "affine_lps": 3 rows of 4,
"depths": [...]}) and OUT_PREFIX.f64 (RescaleSlope * pixel_array + RescaleIntercept as
little-endian float64, x fastest, slices in order; no resampling).
"""
import collections
import json
import sys
from pathlib import Path

import numpy as np
import pydicom

folder, out = Path(sys.argv[1]), sys.argv[2]
series = collections.defaultdict(list)
for f in sorted(p for p in folder.rglob("*") if p.is_file()):
    try:
        ds = pydicom.dcmread(f)
    except Exception:
        continue
    if "PixelData" in ds:
        series[ds.SeriesInstanceUID].append(ds)
slices = max(series.values(), key=len)
iop = np.array(slices[0].ImageOrientationPatient, dtype=float)
row, col = iop[:3], iop[3:]
normal = np.cross(row, col)
slices.sort(key=lambda ds: float(np.dot(np.array(ds.ImagePositionPatient, dtype=float), normal)))
first = np.array(slices[0].ImagePositionPatient, dtype=float)
last = np.array(slices[-1].ImagePositionPatient, dtype=float)
step = (last - first) / max(len(slices) - 1, 1)
dr, dc = (float(v) for v in slices[0].PixelSpacing)
affine = np.column_stack([row * dc, col * dr, step, first])
volume = np.stack(
    [ds.pixel_array.astype(np.float64) * float(getattr(ds, "RescaleSlope", 1)) + float(getattr(ds, "RescaleIntercept", 0)) for ds in slices]
)  # (slices, rows, columns): C order is x fastest
depths = [float(np.dot(np.array(ds.ImagePositionPatient, dtype=float), normal)) for ds in slices]
with open(out + ".json", "w") as f:
    json.dump({"dims": [int(slices[0].Columns), int(slices[0].Rows), len(slices)], "affine_lps": affine.tolist(), "depths": depths}, f)
with open(out + ".f64", "wb") as f:
    f.write(volume.astype("<f8").tobytes(order="C"))
