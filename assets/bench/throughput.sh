#!/usr/bin/env bash
# Every throughput figure of docs/performance.md in one go,
# a new binary against a baseline, each comparison interleaved:
#
#   bash assets/bench/throughput.sh BASELINE-EXE OUT-DIR [NEW-EXE]
#
# NEW-EXE defaults to target/release/ibrod (build it first). OUT-DIR gets
# fftw-compare.txt and fftw-compare-2.txt (the 3D transforms beside FFTW's,
# twice, at the start and at the end), step64.md and step128.md (the step,
# `ibrod bench` in turn, with every round's JSON), loop-rate.txt/.json (whole
# runs of the default loop scene) and when.txt (the time of each stage).
# About 5 minutes on 2 cores.
set -euo pipefail
cd "$(dirname "$0")/../.."
[ $# -ge 2 ] || { echo "usage: bash assets/bench/throughput.sh BASELINE-EXE OUT-DIR [NEW-EXE]" >&2; exit 2; }
base=$1
out=$2
new=${3:-target/release/ibrod}
for exe in "$base" "$new"; do
    [ -x "$exe" ] || { echo "throughput.sh: $exe: not an executable" >&2; exit 2; }
done
mkdir -p "$out"
stamp() { echo "$(date -u '+%Y-%m-%d %H:%M:%S UTC') $1" >> "$out/when.txt"; }
: > "$out/when.txt"
stamp start
python3 assets/bench/fftw-compare.py --grid 64,128 --rounds 7 --reps 10 --baseline "$base" --ibrod "$new" > "$out/fftw-compare.txt"
stamp fftw-compare
python3 assets/bench/step-compare.py --baseline "$base" --exe "$new" --rounds 8 --out "$out" -- --grid 64 --threads 1,2 --schemes euler,midpoint --steps 40 > "$out/step64.md"
stamp step64
python3 assets/bench/step-compare.py --baseline "$base" --exe "$new" --rounds 3 --out "$out" -- --grid 128 --threads 1,2 --schemes euler,midpoint --steps 10 --no-recording > "$out/step128.md"
stamp step128
python3 assets/bench/loop-rate.py --exe "$new" --baseline "$base" --threads 1,2 --pairs 7 --warmup 1 --json "$out/loop-rate.json" > "$out/loop-rate.txt"
stamp loop-rate
python3 assets/bench/fftw-compare.py --grid 64,128 --rounds 7 --reps 10 --baseline "$base" --ibrod "$new" > "$out/fftw-compare-2.txt"
stamp done
cat "$out/fftw-compare.txt" "$out/step64.md" "$out/step128.md" "$out/loop-rate.txt" "$out/fftw-compare-2.txt"
