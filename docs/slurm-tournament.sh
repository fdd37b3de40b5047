#!/usr/bin/env bash
# A 10 000-match tournament as a Slurm job array of 100 tasks, 100 matches
# each: every task plays its shard and writes its rows as Parquet into a
# shared folder; one more job merges them once all are done.
#
#   sbatch docs/slurm-tournament.sh
#   # when the array has finished:
#   mi20 tournament --merge /shared/mi20/wings-vs-rotational
#
# mi20 reads SLURM_ARRAY_TASK_ID, SLURM_ARRAY_TASK_MIN and
# SLURM_ARRAY_TASK_COUNT itself (--shard-from-env). Every task plays the
# match numbers i with i % 100 == its index, so the shards never overlap and
# the merge is the very table one run of all 10 000 seeds gives.
#SBATCH --job-name=mi20-tournament
#SBATCH --array=0-99
#SBATCH --cpus-per-task=2
#SBATCH --time=01:00:00
#SBATCH --output=mi20-tournament-%a.log
set -euo pipefail

out=${MI20_SHARDS:-/shared/mi20/wings-vs-rotational}
mkdir -p "$out"
exec mi20 tournament \
    --home one-three-rotational --away two-two-wings \
    --matches 10000 --duration 120 --first-seed 10001 \
    --jobs "${SLURM_CPUS_PER_TASK:-2}" \
    --shard-from-env --export "$out"
