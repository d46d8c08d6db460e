"""What `firsthit slice` must draw, from nibabel's reading of a NIfTI file, independent of
firsthit's.

`slice.py reorient SRC OUT CODES` writes SRC's voxels in another order (nibabel's
`as_reoriented`, e.g. CODES `PSL`: the first axis towards posterior, the second superior,
the third left), the same patient in the world.

`slice.py expect SRC PLANE X,Y,Z EXTENT PIXEL C W [ISO|- [LABELS GROUP...]]` prints, as JSON, the picture's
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
iso = float(sys.argv[9]) if len(sys.argv) > 9 and sys.argv[9] != "-" else None
# LABELS GROUP...: a label map and groups (17, 17,53, 1-34) whose outlines are marked "g0",
# "g1", ...: a pixel whose nearest label voxel the group holds, next to one it does not (or
# the picture's edge); over the threshold's line.
labels = nib.load(sys.argv[10]) if len(sys.argv) > 10 else None
label_data = np.asarray(labels.dataobj) if labels is not None else None
label_inverse = np.linalg.inv(labels.affine) if labels is not None else None
groups = []
for text in sys.argv[11:]:
    ranges = []
    for item in text.split(","):
        lo_, _, hi_ = item.partition("-")
        ranges.append((int(lo_), int(hi_) if hi_ else int(lo_)))
    groups.append(ranges)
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
member = []
for row in range(n):
    for col in range(n):
        lps = at + right * (-extent / 2 + col * pixel) + up * (extent / 2 - row * pixel)
        ras = np.array([-lps[0], -lps[1], lps[2], 1.0])
        voxel = (ras_to_voxel @ ras)[:3]
        index = np.rint(voxel)
        if np.any(index < 0) or np.any(index > np.array(data.shape) - 1):
            values.append(None)
            member.append(None)
            continue
        assert np.all(np.abs(voxel - index) < 1e-6), (row, col, voxel)
        values.append(float(data[tuple(index.astype(int))]))
        m = None
        if labels is not None:
            lv = np.rint((label_inverse @ ras)[:3])
            if np.all(lv >= 0) and np.all(lv <= np.array(labels.shape[:3]) - 1):
                value = round(float(label_data[tuple(lv.astype(int))]))
                m = next((k for k, r in enumerate(groups) if any(a <= value <= b for a, b in r)), None)
        member.append(m)
grey = []
for p, v in enumerate(values):
    if v is None:
        grey.append(None)
        continue
    row, col = divmod(p, n)
    near = [(row, col - 1), (row, col + 1), (row - 1, col), (row + 1, col)]
    m = member[p]
    if m is not None and any(
        not (0 <= r < n and 0 <= q < n) or member[r * n + q] != m for r, q in near
    ):
        grey.append("g%d" % m)
        continue
    below = [values[r * n + q] for r, q in near if 0 <= r < n and 0 <= q < n]
    if iso is not None and v >= iso and any(u is not None and u < iso for u in below):
        grey.append("iso")
        continue
    g = min(max((v - lo) / (hi - lo), 0.0), 1.0)
    grey.append(math.floor(g * 255 + 0.5))
print(json.dumps({"w": n, "h": n, "grey": grey}))
