#!/usr/bin/env python3
"""Independent oracle for the NRRD tests: what pynrrd reads from a file.

Usage: nrrd_dump.py FILE FRAME AXIS OUT_PREFIX
AXIS is the axis not in space of a 4-D file (-1 for a 3-D one), FRAME the frame along it.
Writes OUT_PREFIX.json ({"dims": [x, y, z], "affine_lps": 3 rows of 4}, the affine from the
header's space, space directions and space origin, or its spacings) and OUT_PREFIX.f64 (the
frame's values as little-endian float64, x fastest).
"""
import json
import sys

import nrrd
import numpy as np

path, frame, axis, out = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), sys.argv[4]
data, header = nrrd.read(path, index_order="F")
if axis >= 0:
    data = np.take(data, frame, axis=axis)
flip = {"left-posterior-superior": [1, 1, 1], "right-anterior-superior": [-1, -1, 1]}.get(header.get("space"), [1, 1, 1])
affine = np.zeros((3, 4))
if "space directions" in header:
    rows = [r for r in np.asarray(header["space directions"], dtype=float) if not np.isnan(r).any()]
    for i, r in enumerate(rows):
        affine[:, i] = np.asarray(r) * flip
    affine[:, 3] = np.asarray(header.get("space origin", [0.0, 0.0, 0.0])) * flip
else:
    spacings = [s for s in header["spacings"] if not np.isnan(s)]
    affine[:, :3] = np.diag(spacings)
with open(out + ".json", "w") as f:
    json.dump({"dims": list(data.shape), "affine_lps": affine.tolist()}, f)
with open(out + ".f64", "wb") as f:
    f.write(data.astype("<f8").tobytes(order="F"))
