#!/bin/sh
# Benchmark (not a test): instructions per frame of both renderers on the angioscopy frame,
# counted by valgrind's callgrind. Unlike seconds on a shared machine, the count repeats to
# the instruction for the same binary and input, so it shows what a change to the inner
# loops buys when frame times are lost in the noise (it does not see cache misses or
# division latency: confirm with `firsthit bench`).
#
#   scripts/frame-instructions.sh [BINARY]   (default: target/release/firsthit)
#
# Each frame's count is the run's total less that of the same command rendering 1x1 pixel
# (which loads the volume, builds the octree and sets up the frame alike): the rendering, and
# the shading and PNG writing that are the same for both renderers. One thread. Set
# VOLUME (and CAMERA, the camera and threshold options, e.g. for the lung1 trachea frame
# in docs/bench.md) to count a frame of a file instead of the demo. About a minute for the demo.
set -eu
root=$(cd "$(dirname "$0")/.." && pwd)
bin=${1:-"$root/target/release/firsthit"}
command -v valgrind >/dev/null || { echo "frame-instructions: valgrind is not installed" >&2; exit 1; }
[ -x "$bin" ] || { echo "frame-instructions: build first: cargo build --release -p firsthit" >&2; exit 1; }
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
if [ -n "${VOLUME:-}" ]; then
    input="$VOLUME ${CAMERA:-}"
else
    input="--demo angioscopy"
fi
total() {
    # shellcheck disable=SC2086 # $input is a list of arguments
    valgrind --tool=callgrind --callgrind-out-file="$out/cg" "$bin" --threads 1 render $input \
        -o "$out/frame.png" "$@" 2>"$out/log" >/dev/null \
        || { cat "$out/log" >&2; exit 1; }
    sed -n 's/^summary: *//p' "$out/cg"
}
for renderer in cell reference; do
    full=$(total --renderer "$renderer")
    empty=$(total --renderer "$renderer" --size 1x1)
    echo "$renderer: $((full - empty)) instructions per frame ($full - $empty for 1x1)"
done
