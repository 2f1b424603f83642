#!/usr/bin/env bash
# Joins the array's results into one JSON-lines file and CSV (queued by
# submit.sh with --dependency=afterok on the array).
#SBATCH --job-name=ibrod-sweep-merge
#SBATCH --cpus-per-task=1
#SBATCH --mem=256M
#SBATCH --time=00:10:00
#SBATCH --output=ibrod-sweep-merge-%j.out
set -euo pipefail
IBROD=${IBROD:-ibrod}
OUT_DIR=${OUT_DIR:-results/sweep}
"$IBROD" sweep merge "$OUT_DIR"/shard-*.jsonl -o "$OUT_DIR/sweep.jsonl" --csv "$OUT_DIR/sweep.csv"
