#!/bin/sh
# Benchmark (not a test): load a DICOM series and write it as NIfTI, firsthit against dcm2niix,
# in one hyperfine run so that both see the same machine load.
#
#   scripts/bench-load.sh [SERIES_DIR]    (default: the CatPhan series fetched by fetch-data.py)
#
# Needs hyperfine and dcm2niix (Debian: apt-get install hyperfine dcm2niix) and a release
# build (cargo build --release -p firsthit). Both tools write an uncompressed .nii; dcm2niix
# also writes its BIDS sidecar (its default). Set THREADS to pin firsthit's thread count.
set -eu
root=$(cd "$(dirname "$0")/.." && pwd)
series=${1:-"$root/.cache/data/catphan"}
bin="$root/target/release/firsthit"
for tool in hyperfine dcm2niix; do
    command -v "$tool" >/dev/null || { echo "bench-load: $tool is not installed" >&2; exit 1; }
done
[ -x "$bin" ] || { echo "bench-load: build first: cargo build --release -p firsthit" >&2; exit 1; }
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
threads=${THREADS:-$(nproc)}
hyperfine --warmup 2 --runs 15 --export-json "$out/bench.json" \
    -n firsthit "$bin --threads $threads convert '$series' -o '$out/firsthit.nii' --force" \
    -n dcm2niix "dcm2niix -z n -w 1 -o '$out' -f dcm2niix '$series'"
python3 - "$out/bench.json" <<'EOF'
import json, sys
r = {x["command"]: x for x in json.load(open(sys.argv[1]))["results"]}
f, d = r["firsthit"], r["dcm2niix"]
print(f"firsthit {f['mean']*1000:.1f} ms +- {f['stddev']*1000:.1f}, "
      f"dcm2niix {d['mean']*1000:.1f} ms +- {d['stddev']*1000:.1f}: "
      f"dcm2niix / firsthit = {d['mean']/f['mean']:.2f}")
EOF
