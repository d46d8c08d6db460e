#!/usr/bin/env python3
"""Writes NRRD files with pynrrd (an independent writer and reader of the format) into
OUT_DIR: 3-D and 4-D, the 4-D ones' axis not in space first, second or last and named by
`none` among the space directions, by `kinds` alone or by a `nan` spacing; raw, gzip and
ascii encodings, both byte orders, attached and detached, every scalar type firsthit reads,
LPS and RAS spaces, oblique directions, spacings without directions.

Usage: nrrd_cases.py OUT_DIR    (prints, one file a line: NAME FRAMES AXIS, where AXIS is the
axis not in space, -1 for a 3-D file)
"""
import sys
from pathlib import Path

import nrrd
import numpy as np

out = Path(sys.argv[1])
out.mkdir(parents=True, exist_ok=True)
rng = np.random.default_rng(11)
angle = 0.3
rot = np.array([[np.cos(angle), -np.sin(angle), 0.0], [np.sin(angle), np.cos(angle), 0.0], [0.0, 0.0, 1.0]])
oblique = (rot @ np.diag([0.7, 0.9, 2.5])).T  # a row per axis, as the header writes them
space = (5, 4, 3)
none = [np.nan] * 3


def samples(dtype, shape):
    if np.issubdtype(dtype, np.integer):
        info = np.iinfo(dtype)
        return rng.integers(max(info.min, -3000), min(info.max, 3000), size=shape, endpoint=True).astype(dtype)
    return rng.uniform(-5.0, 5.0, size=shape).astype(dtype)


def write(name, data, header, frames=1, axis=-1, **kw):
    nrrd.write(str(out / name), data, header, **kw)
    print(name, frames, axis)


geometry = {"space": "left-posterior-superior", "space directions": oblique, "space origin": [12.5, -30.0, 7.25]}
for dt in [np.uint8, np.int8, np.int16, np.uint16, np.int32, np.uint32, np.float32, np.float64]:
    write(f"type-{np.dtype(dt).name}.nrrd", samples(dt, space), dict(geometry, encoding="raw"))
write("gzip.nrrd", samples(np.int16, space), dict(geometry, encoding="gzip"))
write("ascii.nrrd", samples(np.int16, space), dict(geometry, encoding="ascii"))
write("ascii-f32.nrrd", samples(np.float32, space), dict(geometry, encoding="ascii"))
write("big-endian.nrrd", samples(np.int16, space).astype(">i2"), dict(geometry, encoding="raw", endian="big"))
write("ras.nrrd", samples(np.int16, space), dict(geometry, space="right-anterior-superior", encoding="raw"))
write("spacings.nrrd", samples(np.int16, space), {"encoding": "raw", "space dimension": 3, "spacings": [0.8, 1.1, 2.5]})
write("detached.nhdr", samples(np.int16, space), dict(geometry, encoding="raw"), detached_header=True)
write("detached-gz.nhdr", samples(np.uint16, space), dict(geometry, encoding="gzip"), detached_header=True)

# 4-D: the axis not in space first (diffusion MR: a vector per voxel), second, or last (a
# sequence of volumes), told by a none direction, by kinds, or by a nan spacing.
for axis, encoding, dt in [(0, "raw", np.int16), (0, "gzip", np.float32), (1, "raw", np.uint8), (3, "raw", np.int16),
                           (3, "gzip", np.int16), (0, "ascii", np.int16), (1, "gzip", np.int32)]:
    shape = list(space)
    shape.insert(axis, 3)
    directions = list(oblique)
    directions.insert(axis, none)
    kinds = ["domain"] * 3
    kinds.insert(axis, "list" if axis < 3 else "time")
    header = {"space": "left-posterior-superior", "space directions": np.array(directions), "kinds": kinds,
              "space origin": [1.0, 2.0, 3.0], "encoding": encoding}
    write(f"four-d-axis{axis}-{encoding}-{np.dtype(dt).name}.nrrd", samples(dt, tuple(shape)), header, 3, axis)
for axis in [0, 3]:
    shape = list(space)
    shape.insert(axis, 4)
    kinds = ["domain"] * 3
    kinds.insert(axis, "vector")
    spacings = [0.8, 1.1, 2.5]
    spacings.insert(axis, np.nan)
    write(f"four-d-kinds-spacings-axis{axis}.nrrd", samples(np.int16, tuple(shape)),
          {"encoding": "gzip", "kinds": kinds, "spacings": spacings}, 4, axis)
shape = (5, 4, 3, 2)
write("four-d-nan-spacing.nrrd", samples(np.int16, shape), {"encoding": "raw", "spacings": [0.8, 1.1, 2.5, np.nan]}, 2, 3)
write("four-d-detached.nhdr", samples(np.int16, (2,) + space),
      {"encoding": "gzip", "kinds": ["list", "domain", "domain", "domain"], "spacings": [np.nan, 0.8, 1.1, 2.5]},
      2, 0, detached_header=True)
