#!/usr/bin/env python3
"""Independent oracle for single DICOM files (multi-frame included): pydicom's pixel array
(colour as its BT.601 luma), rescaled per frame (an RT dose times its DoseGridScaling), frames ordered by ImagePositionPatient along the slice normal.

Usage: pydicom_file.py FILE OUT_PREFIX
Writes OUT_PREFIX.json ({"dims": [columns, rows, frames], "slope": largest rescale slope}) and OUT_PREFIX.f64 (values as
little-endian float64, x fastest, frames in position order).
"""
import json
import sys

import numpy as np
import pydicom

path, out = sys.argv[1], sys.argv[2]
ds = pydicom.dcmread(path)
frames = int(getattr(ds, "NumberOfFrames", 1) or 1)
pixels = ds.pixel_array.astype(np.float64)
if int(getattr(ds, "SamplesPerPixel", 1)) == 3:
    # Colour (pydicom gives RGB, YBR converted): its luma, ITU-R BT.601.
    pixels = 0.299 * pixels[..., 0] + 0.587 * pixels[..., 1] + 0.114 * pixels[..., 2]
if frames == 1:
    pixels = pixels[np.newaxis]
per_frame = getattr(ds, "PerFrameFunctionalGroupsSequence", None)
shared = getattr(ds, "SharedFunctionalGroupsSequence", [None])[0]


def lookup(i, group, name, default):
    for g in ([per_frame[i]] if per_frame else []) + ([shared] if shared is not None else []):
        seq = getattr(g, group, None)
        if seq and hasattr(seq[0], name):
            return seq[0][name].value
    return getattr(ds, name, default)


order = list(range(frames))
keys = []
for i in range(frames):
    iop = np.array(lookup(i, "PlaneOrientationSequence", "ImageOrientationPatient", [1, 0, 0, 0, 1, 0]), dtype=float)
    ipp = np.array(lookup(i, "PlanePositionSequence", "ImagePositionPatient", [0, 0, 0]), dtype=float)
    keys.append(float(np.dot(ipp, np.cross(iop[:3], iop[3:]))))
if per_frame:
    order.sort(key=lambda i: keys[i])
values = []
for i in order:
    slope = float(lookup(i, "PixelValueTransformationSequence", "RescaleSlope", 1) or 1)
    inter = float(lookup(i, "PixelValueTransformationSequence", "RescaleIntercept", 0) or 0)
    values.append(pixels[i] * slope + inter)
volume = np.stack(values)
# An RT dose: the stored values (rescaled, if at all) times DoseGridScaling are the doses.
scaling = float(getattr(ds, "DoseGridScaling", 1) or 1)
volume = volume * scaling
with open(out + ".json", "w") as f:
    # The largest rescale slope: one stored unit in output units.
    slopes = [abs(float(lookup(i, "PixelValueTransformationSequence", "RescaleSlope", 1) or 1)) * scaling for i in order]
    json.dump({"dims": [int(ds.Columns), int(ds.Rows), frames], "slope": max(slopes)}, f)
with open(out + ".f64", "wb") as f:
    f.write(volume.astype("<f8").tobytes(order="C"))
