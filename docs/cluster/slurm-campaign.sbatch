#!/bin/bash
# A fleet campaign as a Slurm job array: 32 shards of one campaign, then one merge.
#
#   sbatch docs/cluster/slurm-campaign.sbatch          # submits the array and, after it, the merge
#
# Every array task runs the same command; `--shard auto` reads SLURM_ARRAY_TASK_ID and
# SLURM_ARRAY_TASK_COUNT and writes $CAMPAIGN/shard-K-of-32/. A preempted or failed task is
# re-run with `sbatch --array=K` (it replaces its own directory). $CAMPAIGN must be on a volume
# every node sees; `fleet` must be on every node's PATH (one static binary: copy it there).
#SBATCH --job-name=fleet-campaign
#SBATCH --array=0-31
#SBATCH --cpus-per-task=2
#SBATCH --mem=2G
#SBATCH --time=02:00:00
#SBATCH --output=fleet-campaign-%A_%a.out
set -euo pipefail
CAMPAIGN=${CAMPAIGN:-$HOME/fleet-campaigns/ch3-partial-fault}
mkdir -p "$CAMPAIGN"

# The merge: submitted once, by the first task, to run after every task of the array succeeded.
if [ "${SLURM_ARRAY_TASK_ID}" = "${SLURM_ARRAY_TASK_MIN:-0}" ]; then
    sbatch --dependency="afterok:${SLURM_ARRAY_JOB_ID}" --job-name=fleet-merge \
        --output=fleet-merge-%j.out \
        --wrap="fleet batch merge '$CAMPAIGN' --out '$CAMPAIGN/merged'"
fi

# One fleet at a time per task: a fleet is several processes already (docs/campaigns.md).
fleet batch ch3-partial-fault --seeds 100 --set control.gains.alpha=[3.4,4],[5,4] \
    --jobs 1 --shard auto --out "$CAMPAIGN"
