#!/usr/bin/env bash
# Fan one quadsim evaluation out over a Slurm job array: array task k runs shard k/N.
#
#   sbatch --array=0-7 deploy/slurm/array.sh survival --policy policy.json --episodes 1000
#   # when every task has finished (or chain it: sbatch --dependency=afterok:<array job id> ...):
#   trainer merge results/survival/shard-*           --out results/survival/merged
#   trainer merge results/survival/shard-*/open-loop --out results/survival/merged/open-loop
#
# Arguments: the experiment, then any `trainer eval` options except --shard, --out and
# --workers, which this script sets. Every task must get the same ones (they do: it is one
# sbatch command). Environment (sbatch passes the submitting shell's environment to the tasks):
#
#   QUADSIM_BIN_DIR      folder of trainer, sim-server and policy-runtime (default: trainer on
#                        PATH; the trainer starts the other two from beside its own executable)
#   QUADSIM_RESULTS      results root, relative to the submit directory or absolute; task k
#                        writes $QUADSIM_RESULTS/<experiment>/shard-k (default: results)
#   QUADSIM_SHARDS       N; needed only when the array is not 0-(N-1), e.g. when you resubmit
#                        one task by hand with --array=5 (default: the array's task count)
#   QUADSIM_WORKERS      rollout workers, one sim-server process each (default: the task's CPUs)
#   QUADSIM_MAX_RETRIES  how many times a failed task requeues itself (default: 2)
#   QUADSIM_FAIL_ONCE_TASK  testing only: task k fails its first attempt (deploy/slurm/local-test)
#
# Why the results equal one machine's: every episode's seed is derived from (--seed, episode
# index), never from the task, the node or the attempt, so a shard is the same bytes wherever
# and however often it runs, and `trainer merge` rebuilds exactly the table and episode records
# an unsharded `trainer eval` writes. merge refuses a missing or duplicated shard, and shards
# of another evaluation (experiment, episodes, seed, policy or config differ).
#
# Retries: --requeue alone lets Slurm requeue a task after a node failure or a preemption; it
# does not rerun a task whose script exits non-zero. So on failure the script requeues itself
# (`scontrol requeue`, which a job's owner may do) while SLURM_RESTART_COUNT < QUADSIM_MAX_RETRIES;
# Slurm then runs it again from the top. A requeued job waits out the cluster's credential
# lifetime (AuthInfo cred_expire, 120 s by default) before it starts again. A task writes into
# .shard-k.partial and renames it to shard-k only when its evaluation succeeded, so a killed or
# failed attempt never leaves a shard that merge could take for a finished one.
#
#SBATCH --job-name=quadsim-eval
# Two CPUs: the trainer process plus QUADSIM_WORKERS=2 sim-server processes (the trainer mostly
# waits on them). Memory: each sim is a few MB; 2G leaves room for the policy and the records.
#SBATCH --cpus-per-task=2
#SBATCH --mem=2G
#SBATCH --time=04:00:00
# Requeue after node failure or preemption; also what lets the script requeue itself below.
#SBATCH --requeue
# Append, so a retried task's log keeps its failed attempt.
#SBATCH --open-mode=append
# In the submit directory, which exists (a folder that does not makes the task fail unlogged).
#SBATCH --output=quadsim-eval-%A_%a.out
set -euo pipefail

usage="usage: sbatch --array=0-<N-1> deploy/slurm/array.sh EXPERIMENT [trainer eval options]"
EXPERIMENT=${1:?$usage}
shift
K=${SLURM_ARRAY_TASK_ID:?run it as a job array: $usage}
if [ -n "${QUADSIM_SHARDS:-}" ]; then
  SHARDS=$QUADSIM_SHARDS
else
  SHARDS=${SLURM_ARRAY_TASK_COUNT:?run it as a job array: $usage}
  # --array=0-7 gives 8 shards; --array=3 or 2-7 would silently give the wrong N.
  if [ "${SLURM_ARRAY_TASK_MIN:-0}" != 0 ] || [ "${SLURM_ARRAY_TASK_MAX:-}" != $((SHARDS - 1)) ]; then
    echo "quadsim: the array is ${SLURM_ARRAY_TASK_MIN:-?}-${SLURM_ARRAY_TASK_MAX:-?} with $SHARDS tasks, not 0-$((SHARDS - 1)): set QUADSIM_SHARDS to the shard count" >&2
    exit 2
  fi
fi
if [ "$K" -ge "$SHARDS" ]; then
  echo "quadsim: task $K is outside 0-$((SHARDS - 1)) (QUADSIM_SHARDS=$SHARDS)" >&2
  exit 2
fi
BIN=${QUADSIM_BIN_DIR:+${QUADSIM_BIN_DIR%/}/}
WORKERS=${QUADSIM_WORKERS:-${SLURM_CPUS_PER_TASK:-2}}
MAX_RETRIES=${QUADSIM_MAX_RETRIES:-2}
ATTEMPT=${SLURM_RESTART_COUNT:-0}
TASK="${SLURM_ARRAY_JOB_ID:-?}_${K}"
DIR="${QUADSIM_RESULTS:-results}/${EXPERIMENT}"
OUT="$DIR/shard-${K}"
# Hidden, so that the merge's shard-* never picks up an unfinished attempt.
PARTIAL="$DIR/.shard-${K}.partial"

echo "quadsim: task $TASK shard $K/$SHARDS attempt $((ATTEMPT + 1)) on $(hostname) (job ${SLURM_JOB_ID:-?}, restarts $ATTEMPT) with $WORKERS workers"

# Shared-memory files of sim-servers killed earlier on this node (e.g. by a preempted attempt);
# live ones, other users' included, are left alone.
"${BIN}sim-server" instances --clean >/dev/null 2>&1 || true

mkdir -p "$DIR"
rm -rf "$PARTIAL"
rc=0
"${BIN}trainer" eval "$EXPERIMENT" "$@" --workers "$WORKERS" --shard "${K}/${SHARDS}" \
  --out "$PARTIAL" || rc=$?

if [ "$rc" -eq 0 ] && [ "${QUADSIM_FAIL_ONCE_TASK:-}" = "$K" ] && [ "$ATTEMPT" -eq 0 ]; then
  echo "quadsim: task $TASK: failing attempt 1 on purpose (QUADSIM_FAIL_ONCE_TASK=$K)" >&2
  rc=75
fi

if [ "$rc" -ne 0 ]; then
  if [ "$ATTEMPT" -lt "$MAX_RETRIES" ] && [ -n "${SLURM_JOB_ID:-}" ]; then
    echo "quadsim: task $TASK attempt $((ATTEMPT + 1)) failed (exit $rc): requeueing it, retry $((ATTEMPT + 1)) of $MAX_RETRIES" >&2
    # Slurm ends this attempt and runs the script again; the exit status below is not recorded.
    scontrol requeue "$SLURM_JOB_ID" || echo "quadsim: task $TASK: scontrol requeue failed; resubmit it: QUADSIM_SHARDS=$SHARDS sbatch --array=$K ..." >&2
  else
    echo "quadsim: task $TASK failed (exit $rc) after $((ATTEMPT + 1)) attempts; resubmit it: QUADSIM_SHARDS=$SHARDS sbatch --array=$K ..." >&2
  fi
  exit "$rc"
fi

rm -rf "$OUT"
mv "$PARTIAL" "$OUT"
echo "quadsim: task $TASK shard $K/$SHARDS done: $OUT"
