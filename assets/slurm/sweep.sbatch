#!/usr/bin/env bash
# A parameter sweep as a Slurm job array: each array task runs the points
# with index % SLURM_ARRAY_TASK_COUNT == SLURM_ARRAY_TASK_ID (ibrod reads both
# variables itself) and writes its own results file. Submit with
#   bash assets/slurm/submit.sh sweep
# which also queues sweep-merge.sbatch to run when every task has succeeded.
# Rerunning the same array skips the points already finished; a point that
# was preempted (SIGTERM) continues from its checkpoint.
#
# Edit the study here: STUDY is what follows `ibrod sweep`.
#SBATCH --job-name=ibrod-sweep
#SBATCH --array=0-15
#SBATCH --cpus-per-task=1
#SBATCH --mem=512M
#SBATCH --time=08:00:00
#SBATCH --requeue
#SBATCH --output=ibrod-sweep-%A_%a.out
set -euo pipefail
STUDY=${STUDY:-"loop --vary rod.twist=1pi..4.75pi:0.25pi --vary rod.curvature=0,0.5,1.5,2.5 --until 60"}
IBROD=${IBROD:-ibrod}
OUT_DIR=${OUT_DIR:-results/sweep}
mkdir -p "$OUT_DIR"
# exec: ibrod itself receives the scheduler's SIGTERM, finishes the step,
# checkpoints the running point and exits 130.
# shellcheck disable=SC2086
exec "$IBROD" sweep $STUDY --threads 1 \
  --out "$OUT_DIR/shard-${SLURM_ARRAY_TASK_ID:?run as a Slurm array task}.jsonl"
