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
Prints "NAME VOLUMES" per case, one per line. A case of no volumes must fail to load: its
OUT_DIR/NAME.errors.json lists [frame, words the error holds] pairs. A NAME that is a
folder in OUT_DIR (a series of files) is loaded as the folder.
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


def case(
    name,
    volumes,
    frame_of,
    group_of,
    describe=None,
    rescale_of=None,
    dimensions=None,
    errors=None,
    report=True,
):
    """`volumes` volumes of 10 / volumes slices each (0: write no expectations). Frame f
    holds slice `frame_of(f)[0]` (a step count from the origin) of volume `frame_of(f)[1]`;
    `group_of(v)` gives the functional groups that tell volume v apart, `describe(v)` the
    attribute and its value, `rescale_of(v)` its (slope, intercept), if any; `dimensions`
    the DimensionIndexSequence's (pointer, functional group) pairs, if any, and then
    `group_of(v, s)` is given the slice too. `errors`: (frame, words its error must hold)
    pairs, written to NAME.errors.json. `report`: print the case (not for a file of a
    folder case)."""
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
    (out / f"{name}.dcm").parent.mkdir(exist_ok=True)
    ds.save_as(out / f"{name}.dcm", enforce_file_format=True)
    if errors:
        (out / f"{name}.errors.json").write_text(json.dumps(errors))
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
    if report:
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
# DiffusionBValue, DiffusionGradientOrientation, TemporalPositionIndex) other than the place
# in the stack; StackID and TemporalPositionIndex, the same in every frame, are left out
# (found by a review: they counted among the three a key holds).
FRAME_CONTENT = 0x00209111
DIRECTIONS = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.6, 0.8, 0.0]]
DIRECTION_TEXT = ["1\\0\\0", "0\\1\\0", "0\\0\\1", "0.6\\0.8\\0"]
DIFFUSION = 0x00189117
case(
    "dimensions",
    5,
    lambda f: (f % 2, f // 2),
    lambda v, s: {
        "FrameContentSequence": Sequence(
            [item(StackID="1", InStackPositionNumber=s + 1, TemporalPositionIndex=1, DimensionIndexValues=[1, s + 1, 1 if v == 0 else 2, max(v, 1), 1])]
        ),
        "MRDiffusionSequence": Sequence(
            [item(DiffusionBValue=0.0)]
            if v == 0
            else [
                item(
                    DiffusionBValue=1000.0,
                    DiffusionGradientDirectionSequence=Sequence(
                        [item(DiffusionGradientOrientation=DIRECTIONS[v - 1])]
                    ),
                )
            ]
        ),
    },
    lambda v: (
        "DimensionIndexValues",
        "1\\1 (DiffusionBValue 0)"
        if v == 0
        else f"2\\{v} (DiffusionBValue 1000, DiffusionGradientOrientation {DIRECTION_TEXT[v - 1]})",
    ),
    dimensions=[
        (0x00209056, FRAME_CONTENT),
        (0x00209057, FRAME_CONTENT),
        (0x00189087, DIFFUSION),
        (0x00189089, DIFFUSION),
        (0x00209128, FRAME_CONTENT),
    ],
)

# Two volumes of five slices by TemporalPositionIndex, the second's slices 0.5 mm deeper
# (they moved between the time points): two volumes, not one of ten slices resampled.
case(
    "moved",
    2,
    lambda f: (f % 5 + 0.2 * (f // 5), f // 5),
    lambda v: {"FrameContentSequence": Sequence([item(TemporalPositionIndex=v + 1)])},
    lambda v: ("TemporalPositionIndex", v + 1),
)

# Two volumes by TemporalPositionIndex, the second repeating its fourth slice in place of a
# fifth (frames 9 and 10, counted from 1): that repeat is named, within its volume.
case(
    "repeat-in-one",
    0,
    lambda f: (min(f % 5, 3 if f >= 5 else 4), f // 5),
    lambda v: {"FrameContentSequence": Sequence([item(TemporalPositionIndex=v + 1)])},
    errors=[
        [0, "ImagePositionPatient of frame 10 repeats that of frame 9 (frames counted from 1), within the volume of TemporalPositionIndex 2"],
        [1, "ImagePositionPatient of frame 10 repeats that of frame 9"],
    ],
)

# One slice's ten time points (a cine of one slice): no volume, said so.
case(
    "cine",
    0,
    lambda f: (0, f),
    lambda v: {"FrameContentSequence": Sequence([item(TemporalPositionIndex=v + 1)])},
    errors=[
        [0, "(frames counted from 1); all 10 frames lie at one position: a single slice's time points or copies, not a volume"],
        [1, "--frame 1: all 10 slices lie at one position"],
    ],
)

# Two files of one series, each with dimensions of its own (b = 0 and 1000 in the first,
# 500 and 1000 in the second, both indexed 1 and 2), the second's slices beyond the first's:
# indices of different files are not compared (found by a review: b = 0 and b = 500 made one
# volume), so nothing tells volumes apart.
for part, first in (("a", 0), ("b", 5)):
    case(
        f"twofiles/{part}",
        0,
        lambda f, first=first: (first + f // 2, f % 2),
        lambda v, s: {
            "FrameContentSequence": Sequence([item(DimensionIndexValues=[s + 1, v + 1])]),
        },
        dimensions=[(0x00209057, FRAME_CONTENT), (0x00189087, DIFFUSION)],
        report=False,
    )
(out / "twofiles.errors.json").write_text(
    json.dumps([[0, "(frames counted from 1); nothing tells apart volumes at one position (see --frame in --help)"], [1, "none of the attributes --frame reads"]])
)
print("twofiles 0")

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
    dimensions=[(0x00209056, FRAME_CONTENT), (0x00209057, FRAME_CONTENT)],
    errors=[[0, "ImagePositionPatient of frame 2 repeats that of frame 1"]],
)
