#!/usr/bin/env bash
# Critical twist over (κ, μ) pairs (paper Fig. 8) as a Slurm job array: each
# task bisects the pairs with index % SLURM_ARRAY_TASK_COUNT ==
# SLURM_ARRAY_TASK_ID (κ-major order; 4 κ × 4 μ = 16 pairs, one per task
# below). Submit with `bash assets/slurm/submit.sh critical`; critical-merge
# then writes the table, JSON and plot. Rerunning the array skips finished
# pairs and finished probes; a preempted probe continues from its checkpoint.
#
# Edit the study here: STUDY is what follows `ibrod critical-twist`.
#SBATCH --job-name=ibrod-critical
#SBATCH --array=0-15
#SBATCH --cpus-per-task=1
#SBATCH --mem=512M
#SBATCH --time=24:00:00
#SBATCH --requeue
#SBATCH --output=ibrod-critical-%A_%a.out
set -euo pipefail
STUDY=${STUDY:-"--kappa 0,0.5,1.5,2.5 --viscosity 0.01,0.1,1,10 --lo 1pi --hi 5pi --tol 0.125pi --until 60"}
IBROD=${IBROD:-ibrod}
OUT_DIR=${OUT_DIR:-results/critical}
mkdir -p "$OUT_DIR"
# shellcheck disable=SC2086
exec "$IBROD" critical-twist $STUDY --threads 1 \
  --out "$OUT_DIR/shard-${SLURM_ARRAY_TASK_ID:?run as a Slurm array task}.jsonl"
