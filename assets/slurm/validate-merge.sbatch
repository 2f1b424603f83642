#!/usr/bin/env bash
# Joins the array's rows into one validation table (validate.txt, and
# validate.json).
#SBATCH --job-name=ibrod-validate-merge
#SBATCH --cpus-per-task=1
#SBATCH --mem=256M
#SBATCH --time=00:10:00
#SBATCH --output=ibrod-validate-merge-%j.out
set -euo pipefail
IBROD=${IBROD:-ibrod}
OUT_DIR=${OUT_DIR:-results/validate}
status=0
"$IBROD" validate merge "$OUT_DIR"/shard-*.jsonl > "$OUT_DIR/validate.txt" || status=$?
[ "$status" -eq 0 ] || [ "$status" -eq 1 ] || exit "$status"
"$IBROD" validate merge --json "$OUT_DIR"/shard-*.jsonl > "$OUT_DIR/validate.json" || true
