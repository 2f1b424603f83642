#!/usr/bin/env bash
# Joins the array's bisections into the Fig. 8 table (critical.txt), JSON
# lines (critical.jsonl) and plot (critical.png).
#SBATCH --job-name=ibrod-critical-merge
#SBATCH --cpus-per-task=1
#SBATCH --mem=256M
#SBATCH --time=00:10:00
#SBATCH --output=ibrod-critical-merge-%j.out
set -euo pipefail
IBROD=${IBROD:-ibrod}
OUT_DIR=${OUT_DIR:-results/critical}
"$IBROD" critical-twist merge "$OUT_DIR"/shard-*.jsonl -o "$OUT_DIR/critical.jsonl" \
  --plot "$OUT_DIR/critical.png" > "$OUT_DIR/critical.txt"
