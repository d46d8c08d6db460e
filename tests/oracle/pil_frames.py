"""Reads an animation (GIF or APNG) with Pillow, independent of the Rust encoders firsthit
writes it with: `pil_frames.py FILE OUT` writes OUT.json (format, size, frames, loop, each
frame's duration in ms) and OUT.rgb (every frame as RGB bytes, one after the other)."""
import json
import sys

from PIL import Image

path, out = sys.argv[1], sys.argv[2]
im = Image.open(path)
durations = []
with open(out + ".rgb", "wb") as f:
    # Pillow composes each frame onto the last (disposal, blending) as a viewer shows it.
    for i in range(im.n_frames):
        im.seek(i)
        durations.append(im.info.get("duration"))
        f.write(im.convert("RGB").tobytes())
json.dump({"format": im.format, "size": list(im.size), "frames": im.n_frames,
           "loop": im.info.get("loop"), "durations": durations}, open(out + ".json", "w"))
