#!/bin/bash
# Data-parallel training under SLURM (docs/training.md): one worker per task, the global batch
# (train.batch_size) shared out over all of them, rank 0 serving the rendezvous.
#   sbatch scripts/slurm/train.sbatch CONFIG DATA OUT [--set KEY=VALUE]...
# OUT must be on a file system every node sees; submit the same job again to resume.
# GPUs: one worker per GPU (cuda:LOCAL_RANK), with c10d's NCCL group when libtorch has it:
#   DEVICE=cuda sbatch --gpus-per-node=4 scripts/slurm/train.sbatch CONFIG DATA OUT
#SBATCH --job-name=ego3dpose-train
#SBATCH --nodes=2
#SBATCH --ntasks-per-node=4
#SBATCH --cpus-per-task=8
#SBATCH --time=24:00:00
set -euo pipefail
if [ $# -lt 3 ]; then
  echo "usage: sbatch $0 CONFIG DATA OUT [--set KEY=VALUE]..." >&2
  exit 2
fi
config=$1 data=$2 out=$3
shift 3
bin=${BIN:-build/bin/ego3dpose}
device=${DEVICE:-cpu}
# srun sets SLURM_PROCID, SLURM_NTASKS, SLURM_LOCALID and SLURM_NTASKS_PER_NODE for each task;
# the rendezvous is on the job's first node.
MASTER_ADDR=$(scontrol show hostnames "$SLURM_JOB_NODELIST" | head -n 1)
export MASTER_ADDR
export MASTER_PORT=${MASTER_PORT:-29500}
srun "$bin" train --config "$config" --data "$data" --out "$out" --device "$device" \
  --set train.threads="$SLURM_CPUS_PER_TASK" "$@"
