#!/usr/bin/env bash
# `ibrod validate --full` as a Slurm job array: each task runs the rows at
# positions i % SLURM_ARRAY_TASK_COUNT == SLURM_ARRAY_TASK_ID of the table.
# Submit with `bash assets/slurm/submit.sh validate`; validate-merge then
# prints the one table. Rerunning the array skips finished rows.
#
# Edit here: STUDY is what follows `ibrod validate`.
#SBATCH --job-name=ibrod-validate
#SBATCH --array=0-15
#SBATCH --cpus-per-task=1
#SBATCH --mem=1G
#SBATCH --time=24:00:00
#SBATCH --requeue
#SBATCH --output=ibrod-validate-%A_%a.out
set -euo pipefail
STUDY=${STUDY:-"--full"}
IBROD=${IBROD:-ibrod}
OUT_DIR=${OUT_DIR:-results/validate}
mkdir -p "$OUT_DIR"
# Exit 1 means "a row is not reproduced": a result, not a failed task.
status=0
# shellcheck disable=SC2086
"$IBROD" validate $STUDY --threads 1 \
  --out "$OUT_DIR/shard-${SLURM_ARRAY_TASK_ID:?run as a Slurm array task}.jsonl" || status=$?
[ "$status" -eq 0 ] || [ "$status" -eq 1 ] || exit "$status"
