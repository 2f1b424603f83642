#!/usr/bin/env bash
# The periodic box experiment of docs/validation.md ("The periodic box and
# the viscous results"), on a headless machine:
#
#   bash assets/box/box.sh [OUT_DIR]
#
# R9's rod at μ = 10 (κ = 0, τ = 4π, noise 1e-4, euler at the automatic
# step) and Fig. 8's μ = 10 column for κ = 0 and 1.5, each in every engine:
# the paper's inertial grid (navier-stokes), creeping flow in the same
# periodic box (stokes-periodic), in boxes of 15 and 20 cm at the same mesh
# width, and unbounded creeping flow (stokes) with the blob fitted to the
# sideways drag (the default, 1.73 c) and to the spin drag (2.44 c, from
# `ibrod calibrate`).
#
# 1. `ibrod calibrate` at h = c = 10/64 and 10/32 cm: the two blobs.
# 2. R9 at μ = 10, the settle rule off, to a fixed time: at h = c = 10/32 cm
#    (the grid in the 10 cm box, the periodic creeping flow in boxes of
#    10, 15 and 20 cm, both unbounded rods) to 100 000 s, and at the paper's h = c = 10/64 cm
#    (the periodic creeping flow in the 10 cm box at its automatic step, at
#    half of it and at the step of R9's grid run, the grid at half that
#    step, both unbounded rods) to 30 000 s or less (R9's grid run at that
#    resolution is docs/validation.md's "R9 to rest"); the
#    writhe against time of each set (assets/figures/box-r9-coarse.png,
#    box-r9-fine.png).
# 3. Fig. 8's μ = 10 column, κ = 0 and 1.5, bisected over [π, 5π] to
#    ±π/16 with the grid map's settings (200 μ·s caps, time.settle =
#    1e-3), in each engine and box at h = c = 10/32 cm; and the unbounded
#    spin-fitted rod at 10/64 cm with the settings of the map's
#    creeping-flow column, beside the map's columns.
#
# Summaries, bisections and calibrations go to assets/studies/box/, the
# recordings to OUT_DIR (default recordings/box). The ibrod binary is
# target/release/ibrod (IBROD=PATH overrides it). About 4 hours of one core
# of the 2-core AMD EPYC VM, most of it the periodic creeping flow at 64³
# (step 2: 1 h 7 min at its automatic step, 33 min at half of it).
set -euo pipefail
ibrod=${IBROD:-target/release/ibrod}
out=${1:-recordings/box}
studies=assets/studies/box
fig=assets/figures
mkdir -p "$out" "$studies" "$fig"

# The arms at h = c = 10/32 cm: NAME GRID BOX MODEL [--set ...], kernel
# width 0.3125 cm. R9 runs every one but the grid's larger boxes.
coarse=(
  "grid 32 10 navier-stokes"
  "grid15 48 15 navier-stokes"
  "grid20 64 20 navier-stokes"
  "box10 32 10 stokes-periodic"
  "box15 48 15 stokes-periodic"
  "box20 64 20 stokes-periodic"
  "free 32 10 stokes"
  "spin 32 10 stokes --set stokes.blob=0.76233"
)

# 1. The blobs fitted to the sideways and to the spin drag.
"$ibrod" calibrate --boxes 10,15,20 > "$studies/calibrate-64.txt"
"$ibrod" calibrate --boxes 10,15,20 --mesh-width 0.3125 > "$studies/calibrate-32.txt"
grep 'blob matching' "$studies/calibrate-64.txt" "$studies/calibrate-32.txt"

# 2. R9 at μ = 10 in every engine: NAME GRID BOX MODEL WIDTH END [--set ...].
r9() {
  local name=$1 grid=$2 box=$3 model=$4 width=$5 end=$6
  shift 6
  "$ibrod" run loop --set rod.points=120 --set rod.perturbation=1e-4 \
    --set rod.noise=1e-4 --set rod.twist=4pi --set fluid.viscosity=10 \
    --set time.scheme=euler --set time.step=auto --set time.settle=0 \
    --set fluid.grid="$grid" --set fluid.box="$box" --set fluid.model="$model" \
    --set kernel.width="$width" --set 'record.every="10 s"' \
    --set 'record.scalars_every="1 s"' "$@" --until "$end" --threads 1 --quiet \
    --summary-json "$studies/r9-$name.summary.json" --out "$out/r9-$name.rrd"
  echo "r9-$name: $(grep -o '"shape": *"[a-z+]*"' "$studies/r9-$name.summary.json")"
}
for arm in "${coarse[@]}"; do
  set -- $arm
  case $1 in grid15 | grid20) continue ;; esac
  name=$1 grid=$2 box=$3 model=$4
  shift 4
  r9 "coarse-$name" "$grid" "$box" "$model" 0.3125 100000 "$@"
done
r9 fine-box10 64 10 stokes-periodic 0.15625 30000
# The same with the settle rule on: where it stops the rod.
r9 fine-box10-rule 64 10 stokes-periodic 0.15625 30000 --set time.settle=1e-3
r9 fine-free 64 10 stokes 0.15625 30000
r9 fine-spin 64 10 stokes 0.15625 30000 --set stokes.blob=0.38118
# The periodic creeping flow at the fixed step R9's grid run took there,
# and at half its own automatic step.
r9 fine-box10-dt 64 10 stokes-periodic 0.15625 30000 --set time.step=0.15255790873700495 --steps 84191
r9 fine-box10-half 64 10 stokes-periodic 0.15625 30000 --set time.step=0.039139 --steps 205608
# The paper's grid itself at half the step of R9's grid run, to 8000 s.
r9 fine-grid-half 64 10 navier-stokes 0.15625 8000 --set time.step=0.076278954368502475
"$ibrod" plot --runs "$out"/r9-coarse-{grid,box10,box15,box20,free,spin}.rrd \
  --label "grid, 10 cm box" --label "creeping, 10 cm box" \
  --label "creeping, 15 cm box" --label "creeping, 20 cm box" \
  --label "unbounded, ε = 1.73 c" --label "unbounded, ε = 2.44 c" \
  --field diagnostics/writhe --log-x -o "$fig/box-r9-coarse.png"
"$ibrod" plot --runs "$out"/r9-fine-{box10,box10-dt,box10-half,grid-half,free,spin}.rrd \
  --label "creeping, 10 cm box" --label "creeping, 10 cm box, dt = 0.153 s" \
  --label "creeping, 10 cm box, dt = 0.039 s" --label "grid, 10 cm box, dt = 0.076 s" \
  --label "unbounded, ε = 1.73 c" \
  --label "unbounded, ε = 2.44 c" \
  --field diagnostics/writhe --log-x -o "$fig/box-r9-fine.png"

# 3. Fig. 8's μ = 10 column: NAME GRID BOX MODEL WIDTH END [--set ...].
fig8() {
  local name=$1 grid=$2 box=$3 model=$4 width=$5 end=$6
  shift 6
  "$ibrod" critical-twist --kappa 0,1.5 --viscosity 10 --lo 1pi --hi 5pi \
    --tol 0.125pi --until "$end" --set rod.noise=1e-4 --set time.settle=1e-3 \
    --set time.scheme=euler --set time.step=auto --set fluid.model="$model" \
    --set fluid.grid="$grid" --set fluid.box="$box" --set kernel.width="$width" \
    "$@" --threads 1 --out "$studies/fig8-$name.jsonl" > "$studies/fig8-$name.txt"
  echo "fig8-$name: $(grep -E 'tau_c/pi +contact' "$studies/fig8-$name.txt" | tr -s ' ' | tr '\n' ';')"
}
for arm in "${coarse[@]}"; do
  set -- $arm
  name=$1 grid=$2 box=$3 model=$4
  shift 4
  fig8 "coarse-$name" "$grid" "$box" "$model" 0.3125 2000 "$@"
done
# The unbounded spin-fitted rod with the command of the map's
# creeping-flow column (its scheme, 2000 μ·s caps, time.settle = 1e-2).
"$ibrod" critical-twist --kappa 0,1.5 --viscosity 10 --lo 1pi --hi 5pi --tol 0.125pi \
  --set fluid.model=stokes --set stokes.blob=0.38118 --set time.step=auto \
  --set time.settle=1e-2 --until 20000 --threads 1 \
  --out "$studies/fig8-fine-spin.jsonl" > "$studies/fig8-fine-spin.txt"
echo "fig8-fine-spin: $(grep -E 'tau_c/pi +contact' "$studies/fig8-fine-spin.txt" | tr -s ' ' | tr '\n' ';')"

# 4. The relaxed probe at the foot of each bracket of step 3 (h = c =
#    10/32 cm), carried on to 2000 μ·s: does it stay relaxed?
foot() {
  local name=$1 grid=$2 box=$3 model=$4 width=$5
  shift 5
  local k=0
  for kappa in 0 1.5; do
    k=$((k + 1))
    local lo
    lo=$(grep -E 'tau_c/pi +contact' "$studies/fig8-$name.txt" | sed -n "${k}p" |
      sed -E 's/.*bounds ([0-9.]+) .*/\1/')
    "$ibrod" run straight --set "rod.curvature=[$kappa, 0.0]" --set "rod.twist=${lo}pi" \
      --set rod.noise=1e-4 --set fluid.viscosity=10 --set time.settle=1e-3 \
      --set time.scheme=euler --set time.step=auto --set fluid.model="$model" \
      --set fluid.grid="$grid" --set fluid.box="$box" --set kernel.width="$width" \
      --set 'record.every="10 s"' --set 'record.scalars_every="1 s"' "$@" \
      --until 20000 --threads 1 --quiet \
      --summary-json "$studies/foot-$name-k$kappa.summary.json" --out "$out/foot-$name-k$kappa.rrd"
    echo "foot-$name κ = $kappa at ${lo}π: $(grep -o '"shape": *"[a-z+]*"' "$studies/foot-$name-k$kappa.summary.json")"
  done
}
for arm in "${coarse[@]}"; do
  set -- $arm
  name=$1 grid=$2 box=$3 model=$4
  shift 4
  foot "coarse-$name" "$grid" "$box" "$model" 0.3125 "$@"
done
