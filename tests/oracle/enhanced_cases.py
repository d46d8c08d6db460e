#!/usr/bin/env python3
"""Enhanced multi-frame DICOM files holding several volumes at the same positions, written
with pydicom from pydicom-data's emri_small.dcm (an Enhanced MR image of 10 frames, 64 x 64,
without functional groups), with what each volume should be.

Usage: enhanced_cases.py OUT_DIR SOURCE
SOURCE is emri_small.dcm (in the fetched data's pydicom-data folder). For each case
writes OUT_DIR/NAME.dcm and, for each volume k (in ascending order of the attribute that
tells the volumes apart), OUT_DIR/NAME.k.json ({"dims": [columns, rows, slices],
"affine_lps": 3 rows of 4, "field": the attribute, "value": its value}) and OUT_DIR/NAME.k.f64
(RescaleSlope * pixel_array + RescaleIntercept of the volume's frames ordered by the
projection of their position on the slice normal, little-endian float64, x fastest).
Prints "NAME VOLUMES" per case, one per line. "repeat" has no volumes to find: its frames
repeat positions with one TemporalPositionIndex (it prints "repeat 0"), and loading it
must fail.
"""
import json
import sys
from pathlib import Path

import numpy as np
import pydicom
from pydicom.dataset import Dataset
from pydicom.sequence import Sequence

out, source = Path(sys.argv[1]), Path(sys.argv[2])

ROW = np.array([1.0, 0.0, 0.0])
COL = np.array([0.0, 0.8, 0.6])
NORMAL = np.cross(ROW, COL)
ORIGIN = np.array([-30.0, -20.0, 10.0])
SPACING = (0.9, 0.8)  # PixelSpacing: between rows, then between columns
STEP = 2.5


def item(**fields):
    d = Dataset()
    for k, v in fields.items():
        setattr(d, k, v)
    return d


def case(name, volumes, frame_of, group_of, describe, rescale_of=None, dimensions=None):
    """`volumes` volumes of 10 / volumes slices each (0: write no expectations). Frame f
    holds slice `frame_of(f)[0]` of volume `frame_of(f)[1]`; `group_of(v)` gives the
    functional groups that tell volume v apart, `describe(v)` the attribute and its value,
    `rescale_of(v)` its (slope, intercept), if any; `dimensions` the DimensionIndexSequence's
    (pointer, functional group) pairs, if any, and then `group_of(v, s)` is given the slice
    too."""
    ds = pydicom.dcmread(source)
    n = int(ds.NumberOfFrames)
    shared = item(
        PlaneOrientationSequence=Sequence(
            [item(ImageOrientationPatient=[*ROW, *COL])]
        ),
        PixelMeasuresSequence=Sequence(
            [item(PixelSpacing=list(SPACING), SliceThickness=STEP)]
        ),
    )
    ds.SharedFunctionalGroupsSequence = Sequence([shared])
    if dimensions:
        ds.DimensionIndexSequence = Sequence(
            [item(DimensionIndexPointer=p, FunctionalGroupPointer=g) for p, g in dimensions]
        )
    per_frame = []
    placed = []  # (volume, depth, position, frame)
    for f in range(n):
        s, v = frame_of(f)
        position = ORIGIN + NORMAL * STEP * s
        groups = item(
            PlanePositionSequence=Sequence([item(ImagePositionPatient=list(position))]),
            **(group_of(v, s) if dimensions else group_of(v)),
        )
        if rescale_of:
            slope, intercept = rescale_of(v)
            groups.PixelValueTransformationSequence = Sequence(
                [item(RescaleSlope=slope, RescaleIntercept=intercept, RescaleType="US")]
            )
        per_frame.append(groups)
        placed.append((v, float(np.dot(position, NORMAL)), position, f))
    ds.PerFrameFunctionalGroupsSequence = Sequence(per_frame)
    ds.save_as(out / f"{name}.dcm", enforce_file_format=True)
    # What each volume should be, from pydicom's reading of the file just written.
    back = pydicom.dcmread(out / f"{name}.dcm")
    pixels = back.pixel_array.astype(np.float64)
    for v in range(volumes):
        mine = sorted((p for p in placed if p[0] == v), key=lambda p: p[1])
        slope, intercept = rescale_of(v) if rescale_of else (1.0, 0.0)
        first, last = mine[0][2], mine[-1][2]
        step = (last - first) / max(len(mine) - 1, 1)
        dr, dc = SPACING
        affine = np.column_stack([ROW * dc, COL * dr, step, first])
        values = np.stack([pixels[p[3]] * slope + intercept for p in mine])
        field, value = describe(v)
        (out / f"{name}.{v}.json").write_text(
            json.dumps(
                {
                    "dims": [int(back.Columns), int(back.Rows), len(mine)],
                    "affine_lps": affine.tolist(),
                    "field": field,
                    "value": value,
                }
            )
        )
        values.astype("<f8").tofile(out / f"{name}.{v}.f64")
    print(name, volumes)


# Two volumes of five slices, their frames interleaved (slice 0 of both, then slice 1, ...),
# told apart by the frame content's TemporalPositionIndex.
case(
    "index",
    2,
    lambda f: (f // 2, f % 2),
    lambda v: {"FrameContentSequence": Sequence([item(TemporalPositionIndex=v + 1)])},
    lambda v: ("TemporalPositionIndex", v + 1),
)

# Five volumes of two slices, by the cardiac trigger delay alone; the frames stored the
# last volume first and each volume's slices deepest first.
case(
    "trigger",
    5,
    lambda f: (1 - f % 2, 4 - f // 2),
    lambda v: {"CardiacSynchronizationSequence": Sequence([item(NominalCardiacTriggerDelayTime=100.0 * v)])},
    lambda v: ("NominalCardiacTriggerDelayTime", 100.0 * v),
)

# Two volumes of five slices, one after the other, by TemporalPositionTimeOffset, each
# with its own rescale (per frame).
case(
    "offset",
    2,
    lambda f: (f % 5, f // 5),
    lambda v: {"TemporalPositionSequence": Sequence([item(TemporalPositionTimeOffset=1.5 * v)])},
    lambda v: ("TemporalPositionTimeOffset", 1.5 * v),
    rescale_of=lambda v: (2.0, -100.0) if v else (1.0, 0.0),
)

# An enhanced diffusion MR: five volumes of two slices (b = 0, then b = 1000 in four
# directions), told apart only by the dimensions (StackID, InStackPositionNumber,
# DiffusionBValue, DiffusionGradientOrientation) other than the place in the stack.
FRAME_CONTENT = 0x00209111
DIFFUSION = 0x00189117
case(
    "dimensions",
    5,
    lambda f: (f % 2, f // 2),
    lambda v, s: {
        "FrameContentSequence": Sequence(
            [item(StackID="1", InStackPositionNumber=s + 1, DimensionIndexValues=[1, s + 1, 1 if v == 0 else 2, max(v, 1)])]
        ),
        "MRDiffusionSequence": Sequence([item(DiffusionBValue=0.0 if v == 0 else 1000.0)]),
    },
    lambda v: (
        "DimensionIndexValues",
        f"1\\{1 if v == 0 else 2}\\{max(v, 1)} (of StackID, DiffusionBValue, DiffusionGradientOrientation)",
    ),
    dimensions=[
        (0x00209056, FRAME_CONTENT),
        (0x00209057, FRAME_CONTENT),
        (0x00189087, DIFFUSION),
        (0x00189089, DIFFUSION),
    ],
)

# Positions repeated in pairs, one TemporalPositionIndex and dimensions that tell only the
# place in the stack: nothing tells the volumes apart.
case(
    "repeat",
    0,
    lambda f: (f // 2, 0),
    lambda v, s: {
        "FrameContentSequence": Sequence(
            [item(TemporalPositionIndex=1, StackID="1", InStackPositionNumber=s + 1, DimensionIndexValues=[1, s + 1])]
        )
    },
    lambda v: ("TemporalPositionIndex", 1),
    dimensions=[(0x00209056, FRAME_CONTENT), (0x00209057, FRAME_CONTENT)],
)
