#!/usr/bin/env python3
"""Independent oracle for the MetaImage tests: what ITK's own reader (SimpleITK) reads.

Usage: sitk_dump.py FILE FRAME OUT_PREFIX
FRAME is the frame along a 4-D image's fourth axis, or the channel of an image of several
(0 for a 3-D scalar image). Writes OUT_PREFIX.json ({"dims": [x, y, z], "affine_lps": 3 rows
of 4}: ITK's direction times its spacing, and its origin; ITK's world is LPS) and
OUT_PREFIX.f64 (the frame's values as little-endian float64, x fastest).
"""
import json
import sys

import numpy as np
import SimpleITK as sitk

path, frame, out = sys.argv[1], int(sys.argv[2]), sys.argv[3]
image = sitk.ReadImage(path)
n = image.GetDimension()
data = sitk.GetArrayFromImage(image)  # (t,) z, y, x (, channel)
if image.GetNumberOfComponentsPerPixel() > 1:
    data = data[..., frame]
elif n == 4:
    data = data[frame]
direction = np.asarray(image.GetDirection(), dtype=float).reshape(n, n)[:3, :3]
affine = np.zeros((3, 4))
affine[:, :3] = direction @ np.diag(image.GetSpacing()[:3])
affine[:, 3] = image.GetOrigin()[:3]
with open(out + ".json", "w") as f:
    json.dump({"dims": list(data.shape[::-1]), "affine_lps": affine.tolist()}, f)
with open(out + ".f64", "wb") as f:
    f.write(np.ascontiguousarray(data).astype("<f8").tobytes())
