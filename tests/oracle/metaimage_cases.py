#!/usr/bin/env python3
"""Writes MetaImage files for the tests into DIR: by ITK's own writer (SimpleITK), in every
sample type, attached and detached, compressed or not, oblique, 4-D and of two channels, from
real volumes given as SOURCES (read by ITK: a NRRD CT, a 4-D oblique NIfTI), and headers
written here for what ITK's writer never writes but its reader reads (byte orders, HeaderSize,
LIST and pattern data files, the other names of a key, gzip data, ascii, CRLF lines).

Usage: metaimage_cases.py DIR [SOURCE ...]
Prints one line per file: NAME FRAMES (frames along the fourth axis, or channels; 1 for a
3-D scalar image).
"""
import gzip
import sys
import zlib
from pathlib import Path

import numpy as np
import SimpleITK as sitk

sitk.ProcessObject_SetGlobalWarningDisplay(False)

out = Path(sys.argv[1])
rng = np.random.default_rng(20261221)
# A rotation about an oblique axis, as ITK's direction (columns: the axes' directions).
c, s = np.cos(0.4), np.sin(0.4)
rotation = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]) @ np.array([[1, 0, 0], [0, np.cos(0.3), -np.sin(0.3)], [0, np.sin(0.3), np.cos(0.3)]])


def volume(dtype, shape=(3, 4, 5)):
    """Random samples of `dtype` over its range (z, y, x)."""
    if np.issubdtype(dtype, np.integer):
        info = np.iinfo(dtype)
        return rng.integers(info.min, info.max, size=shape, endpoint=True, dtype=dtype)
    return (rng.standard_normal(shape) * 1000).astype(dtype)


def place(image, n=3):
    image.SetSpacing((0.7, 0.8, 2.5, 1.0)[:n])
    image.SetOrigin((-10.5, 20.25, -30.0, 0.0)[:n])
    direction = np.eye(n)
    direction[:3, :3] = rotation
    image.SetDirection(direction.ravel().tolist())
    return image


def written(name, image, compress, frames=1):
    sitk.WriteImage(image, str(out / name), compress)
    print(name, frames)


for dtype in [np.int8, np.uint8, np.int16, np.uint16, np.int32, np.uint32, np.float32, np.float64]:
    tag = np.dtype(dtype).name
    image = place(sitk.GetImageFromArray(volume(dtype)))
    written(f"itk-{tag}.mha", image, True)
    written(f"itk-{tag}.mhd", image, False)
four = place(sitk.JoinSeries([sitk.GetImageFromArray(volume(np.int16)) for _ in range(3)]), 4)
written("itk-4d.mha", four, True, 3)
written("itk-4d.mhd", four, False, 3)
vector = place(sitk.GetImageFromArray(volume(np.float32, (3, 4, 5, 2)), isVector=True))
written("itk-channels.mha", vector, True, 2)

# Real volumes read by ITK, written by it.
for k, source in enumerate(sys.argv[2:]):
    image = sitk.ReadImage(source)
    frames = image.GetSize()[3] if image.GetDimension() == 4 else 1
    written(f"real-{k}.mha", image, True, frames)
    written(f"real-{k}.mhd", image, False, frames)

# Headers ITK's writer does not write, its reader reads.
dims = "DimSize = 5 4 3\n"
base = "NDims = 3\n" + dims
samples = volume(np.int16)
raw = samples.astype("<i2").tobytes()


def header(name, text, data=None, files=(), frames=1):
    with open(out / name, "wb") as f:
        f.write(text.encode())
        if data is not None:
            f.write(data)
    for file_name, file_data in files:
        (out / file_name).write_bytes(file_data)
    print(name, frames)


header("msb.mha", base + "ElementType = MET_SHORT\nBinaryDataByteOrderMSB = True\nElementDataFile = LOCAL\n",
       samples.astype(">i2").tobytes())
header("element-msb.mhd", base + "ElementType = MET_USHORT\nElementByteOrderMSB = T\nElementDataFile = element-msb.raw\n",
       files=[("element-msb.raw", samples.astype(">u2").tobytes())])
header("header-size.mhd", base + "ElementType = MET_SHORT\nHeaderSize = 17\nElementDataFile = header-size.raw\n",
       files=[("header-size.raw", b"x" * 17 + raw)])
header("header-size-end.mhd", base + "ElementType = MET_SHORT\nHeaderSize = -1\nElementDataFile = header-size-end.raw\n",
       files=[("header-size-end.raw", b"a preamble of any length" + raw)])
header("header-size-local.mha", base + "ElementType = MET_SHORT\nHeaderSize = 200\nElementDataFile = LOCAL\n",
       b"\0" * (200 - len(base + "ElementType = MET_SHORT\nHeaderSize = 200\nElementDataFile = LOCAL\n")) + raw)
slices = [raw[k * 40:(k + 1) * 40] for k in range(3)]
header("list.mhd", base + "ElementType = MET_SHORT\nElementDataFile = LIST\nlist-0.raw\nlist-1.raw\nlist-2.raw\n",
       files=[(f"list-{k}.raw", slices[k]) for k in range(3)])
header("list-2d.mhd", base + "ElementType = MET_SHORT\nElementDataFile = LIST 2D\nlist2-0.raw\nlist2-1.raw\nlist2-2.raw\n",
       files=[(f"list2-{k}.raw", slices[k]) for k in range(3)])
header("pattern.mhd", base + "ElementType = MET_SHORT\nElementDataFile = pattern-%02d.raw 1 3 1\n",
       files=[(f"pattern-{k + 1:02d}.raw", slices[k]) for k in range(3)])
header("list-compressed.mhd", base + "ElementType = MET_SHORT\nCompressedData = True\nElementDataFile = LIST\nz-0.zraw\nz-1.zraw\nz-2.zraw\n",
       files=[(f"z-{k}.zraw", zlib.compress(slices[k])) for k in range(3)])
header("gzip.mhd", base + "ElementType = MET_SHORT\nCompressedData = True\nElementDataFile = gzip.raw.gz\n",
       files=[("gzip.raw.gz", gzip.compress(raw))])
header("synonyms.mha", base + "ElementType = MET_SHORT\nElementSize = 0.5 0.6 3\nPosition = 1 2 3\nRotation = "
       + " ".join(f"{v:.17g}" for v in rotation.T.ravel()) + "\nElementDataFile = LOCAL\n", raw)
header("negative-spacing.mha", base + "ElementType = MET_SHORT\nElementSpacing = -0.5 0.6 -3\nOffset = 1 2 3\nElementDataFile = LOCAL\n", raw)
header("colons.mha", "NDims: 3\nDimSize: 5 4 3\nElementType: MET_SHORT\nElementSpacing: 2 2 2\nElementDataFile: LOCAL\n", raw)
header("crlf.mha", (base + "ElementType = MET_SHORT\nElementSpacing = 0.9 0.9 1.5\nElementDataFile = LOCAL\n").replace("\n", "\r\n"), raw)
header("long.mhd", base + "ElementType = MET_LONG\nElementDataFile = long.raw\n",
       files=[("long.raw", volume(np.int32).astype("<i4").tobytes())])
header("ulong.mhd", base + "ElementType = MET_ULONG\nElementDataFile = ulong.raw\n",
       files=[("ulong.raw", volume(np.uint32).astype("<u4").tobytes())])
header("ascii.mha", base + "ElementType = MET_SHORT\nBinaryData = False\nElementDataFile = LOCAL\n",
       (" ".join(str(v) for v in samples.ravel()) + "\n").encode())
# What ITK reads oddly, read as it reads it (found by a review of firsthit's first reading).
header("header-size-zero.mha", base + "ElementType = MET_SHORT\nHeaderSize = 0\nElementDataFile = LOCAL\n", raw)
packed = zlib.compress(raw)
head = base + f"ElementType = MET_SHORT\nCompressedData = True\nCompressedDataSize = {len(packed)}\nHeaderSize = 300\nElementDataFile = LOCAL\n"
header("header-size-compressed.mha", head, b"\0" * (300 - len(head)) + packed)
# (A data file of its own, compressed, after HeaderSize bytes, ITK misreads: "Uncompress
# failed", and other values. tests/it/metaimage.rs reads one.)
with open(out / "latin1.mha", "wb") as f:
    f.write(b"Name = M\xfcller^J\xfcrgen\n0010|0010 = M\xfcller\n" + (base + "ElementType = MET_SHORT\nElementDataFile = LOCAL\n").encode() + raw)
print("latin1.mha", 1)
two = volume(np.int16, (3, 4, 5, 2))
header("channels-list.mhd", base + "ElementNumberOfChannels = 2\nElementType = MET_SHORT\nElementDataFile = LIST 2D\ncl-0.raw\ncl-1.raw\ncl-2.raw\n",
       files=[(f"cl-{k}.raw", two[k].astype("<i2").tobytes()) for k in range(3)], frames=2)
header("pattern-space.mhd", base + "ElementType = MET_SHORT\nElementDataFile = a slice %d.raw 0 2 1\n",
       files=[(f"a slice {k}.raw", slices[k]) for k in range(3)])
header("precedence.mha", base + "ElementType = MET_SHORT\nPosition = 7 8 9\nOffset = 1 2 3\nOrigin = 4 5 6\n"
       "TransformMatrix = 0 1 0 1 0 0 0 0 1\nRotation = 1 0 0 0 1 0 0 0 1\nElementSpacing = 1 1 1\nElementSpacing = 0.5 0.75 2\n"
       "ElementByteOrderMSB = True\nBinaryDataByteOrderMSB = False\nElementDataFile = LOCAL\n", raw)
header("truths.mha", base + "ElementType = MET_SHORT\nBinaryDataByteOrderMSB = no\nCompressedData = off\nElementDataFile = LOCAL\n", raw)
header("surplus.mha", "NDims = 3\nDimSize = 5 4 3 1\nElementType = MET_SHORT\nElementSpacing = 0.5 0.5 2 9\nOffset = 1 2 3 4\nElementDataFile = LOCAL\n", raw)
header("ascii-compressed.mha", base + "ElementType = MET_SHORT\nBinaryData = False\nCompressedData = True\nElementDataFile = LOCAL\n",
       (" ".join(str(v) for v in samples.ravel()) + "\n").encode())
# Runs of separators before a value, which MetaIO passes over.
big = zlib.compress(samples.astype(">i2").tobytes())
header("separators.mha", base + f"ElementType = MET_SHORT\nCompressedData = : True\nCompressedDataSize = {len(big)}\n"
       "BinaryDataByteOrderMSB := True\nElementSpacing =: 0.5 1 2\nElementDataFile := LOCAL\n", big)
