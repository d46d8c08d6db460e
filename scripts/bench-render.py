#!/usr/bin/env python3
"""Benchmark (not a test): the cell-based renderer against the reference on the demo chest
phantom (512x512x266) at 512x512, in one run, so that both see the same machine load.

    python3 scripts/bench-render.py [--threads 1] [--runs 5] [--iso 450 --iso 1100]
                                    [--intersections fast:2,exact,trivial] [--demo angioscopy]

Needs a release build (cargo build --release -p firsthit). Each configuration is rendered
`--runs` times, interleaved; the median frame time is reported (the phantom's build and the
octree's are not in it), with local rays and ray steps per pixel of the image.
"""
import argparse
import json
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BIN = ROOT / "target" / "release" / "firsthit"


def render(args, tmp, renderer, iso, intersection, extra=()):
    stats = Path(tmp) / "stats.json"
    thresholds = [] if args.demo == "angioscopy" else ["--iso", str(iso)]
    cmd = [str(BIN), "--threads", str(args.threads), "render", "--demo", args.demo, *thresholds,
           "--renderer", renderer, "--intersection", intersection,
           "-o", str(Path(tmp) / "out.png"), "--stats", str(stats), *extra]
    subprocess.run(cmd, check=True, capture_output=True)
    return json.loads(stats.read_text())


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--demo", choices=["chest", "angioscopy"], default="chest",
                    help="angioscopy: the eye in the stented aorta, its own two thresholds")
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--iso", type=float, action="append")
    ap.add_argument("--intersections", default="fast:2")
    args = ap.parse_args()
    isos = [0.0] if args.demo == "angioscopy" else (args.iso or [450.0, 1100.0])
    methods = args.intersections.split(",")
    if not BIN.exists():
        sys.exit("bench-render: build first: cargo build --release -p firsthit")
    configs = [(r, iso, m) for iso in isos for m in methods for r in ("reference", "cell")]
    times = {c: [] for c in configs}
    last = {}
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(args.runs):
            for c in configs:
                s = render(args, tmp, *c)
                times[c].append(s["frame_seconds"])
                last[c] = s
    print(f"demo {args.demo}, release build, {args.threads} thread(s), {args.runs} runs each, median frame time")
    print(f"{'iso':>6} {'method':>8} {'renderer':>9} {'seconds':>9} {'rays/px':>8} {'steps/px':>9} {'hit px':>7}")
    for iso in isos:
        for m in methods:
            med = {}
            for r in ("reference", "cell"):
                c = (r, iso, m)
                s = last[c]
                med[r] = statistics.median(times[c])
                print(f"{iso:6.0f} {m:>8} {r:>9} {med[r]:9.4f} {s['rays_per_pixel']:8.3f} "
                      f"{s['ray_steps_per_pixel']:9.3f} {s['pixels_hit']:7d}")
            print(f"{'':6} {'':8} {'ratio':>9} {med['reference'] / med['cell']:9.2f}x (reference / cell)")


if __name__ == "__main__":
    main()
