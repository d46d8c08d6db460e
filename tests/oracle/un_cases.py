#!/usr/bin/env python3
"""Writes copies of an enhanced CT (pydicom-data's eCT_Supplemental.dcm, two frames, Explicit
VR Little Endian) in which sequences the reader needs are written as UN, as archives that do
not know them write them (PS3.5 6.2.2: the items in Implicit VR Little Endian), with a
defined length and with an undefined one: the functional-group sequences themselves, and
sequences in their items (pixel value transformation, plane position, pixel measures).

Usage: un_cases.py OUT_DIR   (prints the file names written, one per line)
The data folder is $FIRSTHIT_DATA, else .cache/data in the repository.
"""
import os
import struct
import sys
from pathlib import Path

import pydicom
from pydicom.filebase import DicomBytesIO
from pydicom.filewriter import write_dataset

root = Path(os.environ.get("FIRSTHIT_DATA", Path(__file__).resolve().parents[2] / ".cache/data"))
source = root / "pydicom-data/eCT_Supplemental.dcm"
out = Path(sys.argv[1])
out.mkdir(parents=True, exist_ok=True)


def encoded(ds, implicit):
    """`ds` in little endian, implicit or explicit VR."""
    fp = DicomBytesIO()
    fp.is_little_endian = True
    fp.is_implicit_VR = implicit
    write_dataset(fp, ds)
    return fp.getvalue()


def un_value(items, undefined, implicit=True):
    """The items of a sequence in Implicit VR Little Endian (explicit VR if not `implicit`),
    as a UN value's bytes."""
    value = b""
    for item in items:
        body = encoded(item, implicit)
        if undefined:
            value += struct.pack("<HHI", 0xFFFE, 0xE000, 0xFFFFFFFF) + body
            value += struct.pack("<HHI", 0xFFFE, 0xE00D, 0)
        else:
            value += struct.pack("<HHI", 0xFFFE, 0xE000, len(body)) + body
    if undefined:
        value += struct.pack("<HHI", 0xFFFE, 0xE0DD, 0)
    return value


# (name, path to the sequence: keywords and item indices)
cases = [
    ("shared", ["SharedFunctionalGroupsSequence"]),
    ("per-frame", ["PerFrameFunctionalGroupsSequence"]),
    ("shared-transformation", ["SharedFunctionalGroupsSequence", 0, "PixelValueTransformationSequence"]),
    ("shared-measures", ["SharedFunctionalGroupsSequence", 0, "PixelMeasuresSequence"]),
    ("frame-1-position", ["PerFrameFunctionalGroupsSequence", 1, "PlanePositionSequence"]),
]
# Against the standard, some writers keep the items' explicit VRs (pydicom reads them).
cases.append(("shared-transformation-explicit", ["SharedFunctionalGroupsSequence", 0, "PixelValueTransformationSequence"]))
for name, path in cases:
    for undefined in (False,) if name.endswith("explicit") else (False, True):
        ds = pydicom.dcmread(source)
        node = ds
        for step in path[:-1]:
            node = node[step] if isinstance(step, int) else getattr(node, step)
        tag = pydicom.datadict.tag_for_keyword(path[-1])
        value = un_value(node[tag].value, undefined, not name.endswith("explicit"))
        # An OB of random bytes of the same size stands in, to be swapped for the UN element.
        marker = os.urandom(len(value))
        node[tag] = pydicom.DataElement(tag, "OB", marker)
        file = out / f"{name}-{'undefined' if undefined else 'defined'}.dcm"
        ds.save_as(file, enforce_file_format=True)
        data = file.read_bytes()
        group, element = tag >> 16, tag & 0xFFFF
        ob = struct.pack("<HH", group, element) + b"OB\0\0" + struct.pack("<I", len(marker)) + marker
        un = struct.pack("<HH", group, element) + b"UN\0\0"
        un += struct.pack("<I", 0xFFFFFFFF if undefined else len(value)) + value
        assert data.count(ob) == 1 and len(ob) == len(un)
        file.write_bytes(data.replace(ob, un))
        print(file.name)
