#!/usr/bin/env bash
# Submits a study's job array and its merge job, which runs only when every
# array task has succeeded:  bash assets/slurm/submit.sh sweep|critical|validate
# Extra arguments go to both sbatch calls (e.g. --account=..., --partition=...).
set -euo pipefail
study=${1:?usage: submit.sh sweep|critical|validate [sbatch options]}
shift
here=$(cd "$(dirname "$0")" && pwd)
[ -f "$here/$study.sbatch" ] || { echo "submit.sh: no study '$study' (sweep, critical, validate)" >&2; exit 2; }
array=$(sbatch --parsable "$@" "$here/$study.sbatch")
merge=$(sbatch --parsable "$@" --dependency=afterok:"${array%%;*}" "$here/$study-merge.sbatch")
echo "submitted $study array $array and merge job $merge (runs after every task succeeds)"
