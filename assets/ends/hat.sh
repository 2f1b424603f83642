#!/usr/bin/env bash
# The experiments of docs/ends.md, on a headless machine:
#
#   bash assets/ends/hat.sh [OUT_DIR]
#
# 1. The hat curve: the `tweezers` preset (a 10 cm rod in creeping flow,
#    clamped to a surface at its start, pulled and turned by a bead at its
#    end at 0.02 turns/s, strands that repel) at tensions of 1, 2 and 4 dyn,
#    each turned a few turns past its buckle; the extension and Lk against
#    the imposed turns (assets/figures/tweezers-hat.png,
#    tweezers-hat-linking.png) and the 2 dyn rod at its end
#    (tweezers-final.png).
# 2. Greenhill's criterion against tension: `ibrod critical-twist greenhill`
#    at 0.25, 0.5, 1 and 2 dyn, each bracket beside Greenhill's
#    τc = 2 √(A T + π² A² / L²) / a3 for the preset's A = 0.3, a3 = 0.2 and
#    L = 3 cm (OUT_DIR/greenhill.txt).
# 3. The same Greenhill rod at 1.75π on the immersed boundary grid (32³,
#    c = 2h, μ = 1 and the paper's μ = 0.01) beside creeping flow with the
#    same kernel width and with the default one: the bending energy
#    against time (assets/figures/greenhill-engines.png), and the
#    creeping-flow rod at 1000 s (greenhill-final.png).
#
# The recordings go to OUT_DIR (default recordings/ends). The ibrod binary
# is target/release/ibrod (IBROD=PATH overrides it). About 22 minutes on
# the 2-core AMD EPYC VM.
set -euo pipefail
ibrod=${IBROD:-target/release/ibrod}
out=${1:-recordings/ends}
fig=assets/figures
mkdir -p "$out" "$fig"

# 1. The hat curve: turns past each tension's buckle, at the preset's rate.
hat=()
labels=()
for spec in "1 14" "2 18" "4 24"; do
  set -- $spec
  tension=$1 turns=$2
  time=$(awk "BEGIN { print $turns / 0.02 }")
  file="$out/tweezers-T$tension.mcap"
  "$ibrod" run tweezers \
    --set "ends.end.force=[0.0, 0.0, $tension]" \
    --set "ends.end.turns=$turns" --set "ends.end.turn_time=$time" \
    --set "time.end=$time" --out "$file" > "$out/tweezers-T$tension.txt"
  grep -E '^(run|ends) ' -A1 "$out/tweezers-T$tension.txt" | head -4
  hat+=("$file")
  labels+=(--label "T = $tension dyn")
done
"$ibrod" plot --runs "${hat[@]}" "${labels[@]}" --field ends/extension \
  --against ends/imposed_turns -o "$fig/tweezers-hat.png"
"$ibrod" plot --runs "${hat[@]}" "${labels[@]}" --field ends/linking \
  --against ends/imposed_turns -o "$fig/tweezers-hat-linking.png"
"$ibrod" render "$out/tweezers-T2.mcap" --last -o "$fig/tweezers-final.png"

# 2. Greenhill's criterion at four tensions.
{
  printf '%-10s %-22s %-12s %s\n' "T (dyn)" "bracket (τ/π, 1/cm)" "τc/π" "Greenhill τc/π"
  for tension in 0.25 0.5 1 2; do
    want=$(awk "BEGIN { a = 0.3; a3 = 0.2; l = 3; pi = atan2(0, -1);
      print 2 * sqrt(a * $tension + pi * pi * a * a / (l * l)) / a3 / pi }")
    lo=$(awk "BEGIN { print $want - 0.2 }")
    hi=$(awk "BEGIN { print $want + 0.3 }")
    line=$("$ibrod" critical-twist greenhill --viscosity 1 \
      --set "ends.end.force=[0.0, 0.0, $tension]" \
      --lo "${lo}pi" --hi "${hi}pi" --tol 0.03pi --json | tail -1)
    python3 - "$tension" "$want" "$line" <<'PY'
import json, sys
tension, want, line = sys.argv[1], float(sys.argv[2]), json.loads(sys.argv[3])
lo, hi = line["departure_bounds_over_pi"]
print(f"{tension:<10} {lo:.4f} .. {hi:.4f}       {0.5 * (lo + hi):<12.4f} {want:.4f}")
PY
  done
} | tee "$out/greenhill.txt"

# 3. One rod on the grid and in creeping flow.
"$ibrod" run greenhill --set fluid.model=navier-stokes --set fluid.grid=32 \
  --set kernel.width=2h --out "$out/greenhill-grid.mcap" > "$out/greenhill-grid.txt"
"$ibrod" run greenhill --set fluid.model=navier-stokes --set fluid.grid=32 \
  --set kernel.width=2h --set fluid.viscosity=0.01 --set time.end=200 \
  --out "$out/greenhill-grid-0.01.mcap" > "$out/greenhill-grid-0.01.txt"
"$ibrod" run greenhill --set kernel.width=0.625 \
  --out "$out/greenhill-stokes-wide.mcap" > "$out/greenhill-stokes-wide.txt"
"$ibrod" run greenhill --out "$out/greenhill-stokes.mcap" > "$out/greenhill-stokes.txt"
"$ibrod" plot --runs "$out/greenhill-grid.mcap" "$out/greenhill-grid-0.01.mcap" \
  "$out/greenhill-stokes-wide.mcap" "$out/greenhill-stokes.mcap" \
  --label "grid 32³, c = 0.625 cm, μ = 1" --label "grid 32³, c = 0.625 cm, μ = 0.01" \
  --label "creeping flow, c = 0.625 cm, μ = 1" --label "creeping flow, c = 0.156 cm, μ = 1" \
  --field energy/bend --log-y -o "$fig/greenhill-engines.png"
"$ibrod" render "$out/greenhill-stokes.mcap" --last -o "$fig/greenhill-final.png"
