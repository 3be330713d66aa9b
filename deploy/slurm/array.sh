#!/usr/bin/env bash
# Fan one quadsim evaluation out over a Slurm job array: array task k runs shard k/N.
#
#   sbatch --array=0-7 deploy/slurm/array.sh survival /path/to/policy.json
#   # after the array finished:
#   trainer merge results/survival/shard-* --out results/survival/merged
#
# Every episode's seed is derived from (--seed, episode index), never from the task, so the
# merged table equals what one machine running all episodes prints. A failed task can simply
# be resubmitted (sbatch --array=K ...): its shard reruns bit-identically.
#SBATCH --job-name=quadsim-eval
#SBATCH --cpus-per-task=2
#SBATCH --mem=2G
#SBATCH --time=04:00:00
#SBATCH --output=results/slurm-%A_%a.out
set -euo pipefail

EXPERIMENT=${1:?usage: sbatch --array=0-N deploy/slurm/array.sh EXPERIMENT POLICY [EPISODES]}
POLICY=${2:?policy file (or zero)}
EPISODES=${3:-1000}
SHARDS=${SLURM_ARRAY_TASK_COUNT:?run as a job array}
K=${SLURM_ARRAY_TASK_ID:?run as a job array}

mkdir -p "results/${EXPERIMENT}"
exec trainer eval "${EXPERIMENT}" --policy "${POLICY}" --episodes "${EPISODES}" --seed 0 \
  --workers "${SLURM_CPUS_PER_TASK:-2}" --shard "${K}/${SHARDS}" \
  --out "results/${EXPERIMENT}/shard-${K}" --json
