#!/usr/bin/env python3
"""Independent oracle for the NIfTI tests: what nibabel reads from a file.

Usage: nibabel_dump.py FILE FRAME OUT_PREFIX
Writes OUT_PREFIX.json ({"dims": [x, y, z], "affine_lps": 3 rows of 4}) and OUT_PREFIX.f64
(frame FRAME's scaled values as little-endian float64, x fastest).
"""
import json
import sys

import nibabel as nib
import numpy as np

path, frame, out = sys.argv[1], int(sys.argv[2]), sys.argv[3]
img = nib.load(path)
data = img.get_fdata(dtype=np.float64)
if data.ndim > 3:
    data = data.reshape(data.shape[:3] + (-1,), order="F")[..., frame]
while data.ndim < 3:
    data = data[..., np.newaxis]
# nibabel's world is RAS; firsthit's is LPS.
affine = np.diag([-1.0, -1.0, 1.0, 1.0]) @ img.affine
with open(out + ".json", "w") as f:
    json.dump({"dims": list(data.shape), "affine_lps": affine[:3].tolist()}, f)
with open(out + ".f64", "wb") as f:
    f.write(data.astype("<f8").tobytes(order="F"))
