"""Writes a label map's mask with nibabel, independent of firsthit's: `label_mask.py IN OUT
GROUP [PASSES]`, GROUP as render --label takes it (37, 37,38, 71-74). OUT is a NIfTI-1 u8
volume on IN's grid (its header's sform and qform kept): 1 where the value, rounded, is one
of the labels, else 0; with PASSES, 255 and 0 smoothed that many times by a 1-2-1 filter
along x, y and z in turn (edges repeated; in float32, halves rounded up), as render
--smooth does. Prints the number of voxels of the mask."""
import sys

import nibabel as nib
import numpy as np

src, out, group = sys.argv[1], sys.argv[2], sys.argv[3]
img = nib.load(src)
values = np.rint(np.asarray(img.dataobj, dtype=np.float64))
mask = np.zeros(values.shape, dtype=bool)
for item in group.split(","):
    lo, _, hi = item.strip().partition("-")
    lo = int(lo)
    hi = int(hi) if hi else lo
    mask |= (values >= lo) & (values <= hi)
count = int(mask.sum())
passes = int(sys.argv[4]) if len(sys.argv) > 4 else 0
field = mask.astype(np.float32)
if passes:
    field = field * np.float32(255)
    for _ in range(passes):
        for axis in range(3):
            padded = np.concatenate([np.take(field, [0], axis=axis), field,
                                     np.take(field, [-1], axis=axis)], axis=axis)
            n = field.shape[axis]
            before = np.take(padded, range(0, n), axis=axis)
            after = np.take(padded, range(2, n + 2), axis=axis)
            field = np.float32(0.25) * before + np.float32(0.5) * field + np.float32(0.25) * after
    field = np.clip(np.floor(field + np.float32(0.5)), 0, 255)
header = img.header.copy()
header.set_data_dtype(np.uint8)
header["scl_slope"], header["scl_inter"] = 1, 0
nib.save(nib.Nifti1Image(field.astype(np.uint8), img.affine, header), out)
print(count)
