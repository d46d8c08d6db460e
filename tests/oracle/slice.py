"""What `firsthit slice` must draw, from nibabel's reading of a NIfTI file, independent of
firsthit's.

`slice.py reorient SRC OUT CODES` writes SRC's voxels in another order (nibabel's
`as_reoriented`, e.g. CODES `PSL`: the first axis towards posterior, the second superior,
the third left), the same patient in the world.

`slice.py expect SRC PLANE X,Y,Z EXTENT PIXEL C W [ISO]` prints, as JSON, the picture's
width, height and each pixel's grey (null outside the volume; "iso" on ISO's line: at or
above it, next to a pixel below it, left, right, above or below) for the PLANE (axial,
coronal or sagittal) through the LPS point X,Y,Z, a square EXTENT mm wide of PIXEL mm
pixels, window C,W. The point and the pixel must put every pixel on a voxel centre (as an axis-aligned
volume's, its spacing the pixel), where the value is the voxel's own.

The planes as radiology shows them (LPS world, x left, y posterior, z superior): axial
from the feet, the picture's right the patient's left (+x), its up anterior (-y); coronal
from the front, right +x, up +z; sagittal from the patient's left, right posterior (+y),
up +z. nibabel's affines are RAS: a point's LPS x and y are its RAS x and y negated."""
import json
import math
import sys

import nibabel as nib
import numpy as np

if sys.argv[1] == "reorient":
    src, out, codes = sys.argv[2:5]
    img = nib.load(src)
    now = nib.orientations.io_orientation(img.affine)
    want = nib.orientations.axcodes2ornt(tuple(codes))
    nib.save(img.as_reoriented(nib.orientations.ornt_transform(now, want)), out)
    sys.exit(0)

src, plane, at, extent, pixel, c, w = sys.argv[2:9]
iso = float(sys.argv[9]) if len(sys.argv) > 9 else None
img = nib.load(src)
data = np.asarray(img.dataobj, dtype=np.float64)
ras_to_voxel = np.linalg.inv(img.affine)
at = np.array([float(v) for v in at.split(",")])
extent, pixel, c, w = float(extent), float(pixel), float(c), float(w)
right, up = {
    "axial": ([1, 0, 0], [0, -1, 0]),
    "coronal": ([1, 0, 0], [0, 0, 1]),
    "sagittal": ([0, 1, 0], [0, 0, 1]),
}[plane]
right, up = np.array(right, float), np.array(up, float)
n = math.floor(extent / pixel + 1e-6) + 1
lo, hi = c - w / 2, c + w / 2
values = []
for row in range(n):
    for col in range(n):
        lps = at + right * (-extent / 2 + col * pixel) + up * (extent / 2 - row * pixel)
        ras = np.array([-lps[0], -lps[1], lps[2], 1.0])
        voxel = (ras_to_voxel @ ras)[:3]
        index = np.rint(voxel)
        if np.any(index < 0) or np.any(index > np.array(data.shape) - 1):
            values.append(None)
            continue
        assert np.all(np.abs(voxel - index) < 1e-6), (row, col, voxel)
        values.append(float(data[tuple(index.astype(int))]))
grey = []
for p, v in enumerate(values):
    if v is None:
        grey.append(None)
        continue
    row, col = divmod(p, n)
    near = [(row, col - 1), (row, col + 1), (row - 1, col), (row + 1, col)]
    below = [values[r * n + q] for r, q in near if 0 <= r < n and 0 <= q < n]
    if iso is not None and v >= iso and any(u is not None and u < iso for u in below):
        grey.append("iso")
        continue
    g = min(max((v - lo) / (hi - lo), 0.0), 1.0)
    grey.append(math.floor(g * 255 + 0.5))
print(json.dumps({"w": n, "h": n, "grey": grey}))
