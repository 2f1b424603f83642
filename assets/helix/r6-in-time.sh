#!/usr/bin/env bash
# R6 in time (docs/validation.md): the κ = 1.5 rod of Fig. 4 at
# τ = 2.5π, 2.75π, 3π and 3.25π, μ = 0.01, on the default 64³ grid with
# validate's tilt and noise (1e-4), for 120 s each, two at a time on one
# thread each; the helix fitted to each recorded state (every 0.5 s)
# against time: its radius and pitch over eq. 23's, and its misfit.
#
#   bash assets/helix/r6-in-time.sh [OUT_DIR]
#
# The recordings go to OUT_DIR (default recordings/r6); the figures to
# assets/figures/r6-helix-{radius,pitch,misfit}.png. The ibrod binary is
# target/release/ibrod (IBROD=PATH overrides it). About 5 minutes on the
# 2-core AMD EPYC VM.
set -euo pipefail
ibrod=${IBROD:-target/release/ibrod}
out=${1:-recordings/r6}
fig=assets/figures
mkdir -p "$out" "$fig"
run() {
  "$ibrod" run straight --threads 1 --set "rod.curvature=[1.5, 0.0]" --set "rod.twist=$1" \
    --set rod.noise=1e-4 --set time.end=120 --set 'record.every="0.5 s"' \
    --out "$out/tau-$1.mcap" > "$out/tau-$1.txt"
}
run 2.5pi & run 2.75pi & wait
run 3pi & run 3.25pi & wait
files=("$out/tau-2.5pi.mcap" "$out/tau-2.75pi.mcap" "$out/tau-3pi.mcap" "$out/tau-3.25pi.mcap")
for field in radius pitch; do
  "$ibrod" plot --runs "${files[@]}" --field "helix/$field" --log-y -o "$fig/r6-helix-$field.png"
done
"$ibrod" plot --runs "${files[@]}" --field helix/misfit -o "$fig/r6-helix-misfit.png"
grep -H -E '^(run|shape|helix) ' "$out"/tau-*.txt
