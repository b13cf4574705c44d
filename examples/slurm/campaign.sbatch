#!/bin/bash
# A campaign as a Slurm job array, and its merge as a job that depends on the array.
#
#   sbatch --array=0-15 examples/slurm/campaign.sbatch campaigns/occlusion.toml results/occlusion
#
# Each array task runs one shard (vinebench reads SLURM_ARRAY_TASK_ID and
# SLURM_ARRAY_TASK_COUNT) on the CPUs Slurm gave it, into OUT/shard-<task>; the first
# task submits `vinebench campaign merge`, which waits for the whole array to end
# (afterany) and writes OUT/merged: the same trials.csv, report.md and figures one
# machine running the whole campaign would. A shard whose trials errored or broke an
# invariant still writes its results and exits 1, and so does the merge of it; a
# shard that wrote nothing makes the merge fail, naming the missing trials. Extra arguments go to `vinebench campaign`
# (e.g. --trials 20). The binary is $VINEBENCH, or `vinebench` on the PATH; OUT must be
# on a filesystem every node sees.
#SBATCH --job-name=vinebench-campaign
#SBATCH --array=0-3
#SBATCH --cpus-per-task=1
#SBATCH --output=vinebench-campaign-%A_%a.out
set -euo pipefail
campaign="$1"
out="$2"
shift 2
bin="${VINEBENCH:-vinebench}"

# Submitted before this task's shard runs, so that its exit status cannot stop it.
if [ "$SLURM_ARRAY_TASK_ID" = "${SLURM_ARRAY_TASK_MIN:-0}" ]; then
  shards=""
  for k in $(seq "${SLURM_ARRAY_TASK_MIN:-0}" "${SLURM_ARRAY_TASK_MAX}"); do
    shards="$shards $out/shard-$k"
  done
  sbatch --job-name=vinebench-merge --dependency="afterany:$SLURM_ARRAY_JOB_ID" \
    --output="$out/merge.out" \
    --wrap "$bin campaign merge $shards --out $out/merged"
fi

exec "$bin" campaign "$campaign" "$@" --jobs "${SLURM_CPUS_PER_TASK:-1}" \
  --out "$out/shard-$SLURM_ARRAY_TASK_ID"
