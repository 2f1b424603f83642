#!/usr/bin/env bash
# What sets the trapezoidal scheme's largest stable step on the loop scene
# (64³, c = h, μ = 0.01; docs/stability.md): the same bisection as
# `ibrod stability` (300 fixed steps a probe, geometric, five halvings of
# the bracket) by hand, with one modulus or the density changed at a time.
#
#   bash assets/bench/trapezoidal-limit.sh > assets/studies/trapezoidal-limit.txt
#
# The ibrod binary is target/release/ibrod (IBROD=PATH overrides it).
# About 5 minutes on the 2-core AMD EPYC VM.
set -euo pipefail
ibrod=${IBROD:-target/release/ibrod}
scratch=$(mktemp -d)
trap 'rm -rf "$scratch"' EXIT
bisect() {
  local lo=$1 hi=$2 what=$3
  shift 3
  for _ in 1 2 3 4 5; do
    local mid
    mid=$(awk "BEGIN { print sqrt($lo * $hi) }")
    if "$ibrod" run loop --threads 1 --steps 300 --set "record.outputs=[\"$scratch/probe.mcap\"]" \
      --set time.scheme=trapezoidal --set "time.step=$mid" "$@" > /dev/null 2>&1; then
      lo=$mid
    else
      hi=$mid
    fi
  done
  printf '%-32s stable %.4e s, unstable %.4e s\n' "$what" "$lo" "$hi"
}
echo "trapezoidal scheme, loop scene (64³, c = h, μ = 0.01), 300 fixed steps a probe"
bisect 0.012 0.024 "Table I (b = 54, a = 0.3, a3 = 0.2)"
bisect 0.012 0.04 "advection off" --set fluid.advection=off
bisect 0.003 0.024 "b × 10" --set "rod.shear_modulus=[540.0, 540.0]" --set rod.stretch_modulus=540.0
bisect 0.002 0.03 "a1, a2 × 10" --set "rod.bending_modulus=[3.0, 3.0]"
bisect 0.002 0.03 "a3 × 10" --set rod.twist_modulus=2.0
bisect 0.006 0.04 "a1, a2, a3 ÷ 10" --set "rod.bending_modulus=[0.03, 0.03]" --set rod.twist_modulus=0.02
bisect 0.004 0.0125 "density ÷ 4" --set fluid.density=0.25
bisect 0.01 0.08 "density × 4" --set fluid.density=4.0
