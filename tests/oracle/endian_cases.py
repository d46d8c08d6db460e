#!/usr/bin/env python3
"""Writes small DICOM files in Explicit VR Big Endian (retired, still met in archives) and
Little Endian, 8/16/32-bit, grey and RGB, OB and OW pixel data, with asymmetric sample
values (every byte differs), for comparison with pydicom's reading of them.

Usage: endian_cases.py OUT_DIR   (prints the file names written, one per line)
"""
import sys
from pathlib import Path

import numpy as np
import pydicom
from pydicom.dataset import Dataset, FileMetaDataset
from pydicom.uid import ExplicitVRBigEndian, ExplicitVRLittleEndian, generate_uid

out = Path(sys.argv[1])
out.mkdir(parents=True, exist_ok=True)
rows, cols = 5, 7
for big in (True, False):
    for bits in (8, 16, 32):
        for samples in (1, 3):
            for vr in ("OB", "OW"):
                if bits == 8 and vr == "OW" and not big:
                    continue
                dtype = {8: "u1", 16: "u2", 32: "u4"}[bits]
                n = rows * cols * samples
                # Every byte of every sample differs from its neighbours.
                values = (np.arange(n, dtype=np.uint64) * 0x01030507 + 0x0A0B0C0D) % (1 << bits)
                arr = values.astype(dtype).reshape(rows, cols, samples) if samples == 3 else values.astype(dtype).reshape(rows, cols)
                ds = Dataset()
                ds.file_meta = FileMetaDataset()
                ds.file_meta.TransferSyntaxUID = ExplicitVRBigEndian if big else ExplicitVRLittleEndian
                ds.file_meta.MediaStorageSOPClassUID = "1.2.840.10008.5.1.4.1.1.7"
                ds.file_meta.MediaStorageSOPInstanceUID = generate_uid()
                ds.SOPClassUID = ds.file_meta.MediaStorageSOPClassUID
                ds.SOPInstanceUID = ds.file_meta.MediaStorageSOPInstanceUID
                ds.SeriesInstanceUID = generate_uid()
                ds.Modality = "OT"
                ds.Rows, ds.Columns = rows, cols
                ds.SamplesPerPixel = samples
                ds.PhotometricInterpretation = "RGB" if samples == 3 else "MONOCHROME2"
                if samples == 3:
                    ds.PlanarConfiguration = 0
                ds.BitsAllocated = bits
                ds.BitsStored = bits
                ds.HighBit = bits - 1
                ds.PixelRepresentation = 0
                ds.PixelData = arr.astype(arr.dtype.newbyteorder(">" if big else "<")).tobytes()
                ds["PixelData"].VR = vr
                name = f"{'be' if big else 'le'}-{bits}bit-{samples}s-{vr}.dcm"
                ds.save_as(out / name, little_endian=not big, implicit_vr=False, enforce_file_format=True)
                print(name)
