#!/usr/bin/env bash
# One evolution run on a SLURM allocation, without multicast (most clusters block it):
# the batch host is the head (a Fast DDS discovery server, the manager, the archive, the
# assigner and the recorder: vsr-launch --learners 0 --workers 0), and srun places one worker per
# allocated CPU and one learner per node. Every node needs only the project's venv,
# set up by `make setup` in a checkout on a file system all nodes share (the run's
# folder and its deployment key are written there too).
#
#   cd CHECKOUT && sbatch --nodes=4 --ntasks-per-node=32 examples/slurm/vsr.sbatch \
#          --task carry --strategy similar-many --pop 200 --gens 100 --evals 50 --seed 1
#
# The arguments are vsr-launch's run settings. Environment (all optional):
#   VSR_CHECKOUT      the checkout (default: where sbatch was run)
#   VSR_OUT           the run's folder (default: runs/slurm-<job id> in the checkout)
#   VSR_HEAD_ADDRESS  the head's address on the nodes' network (default: hostname -I's first)
#   VSR_SLOTS         bodies each learner learns at once (default: 2 per worker of its node, at least 4:
#                     BO is sequential per body, so a worker needs two bodies in flight to stay busy)
# A run killed with its job goes on from its bag with `sbatch ... vsr.sbatch --resume DIR`.
#SBATCH --job-name=vsr
#SBATCH --nodes=1
#SBATCH --ntasks-per-node=2
#SBATCH --output=vsr-%j.out
set -euo pipefail

checkout=${VSR_CHECKOUT:-$SLURM_SUBMIT_DIR}       # sbatch runs a copy of this file
bin=$checkout/.venv/bin
[ -x "$bin/vsr-launch" ] || { echo "no venv in $checkout: run make setup there first" >&2; exit 2; }
if [ "${1:-}" = --resume ]; then out=$2; run=("$@"); else
  out=${VSR_OUT:-$checkout/runs/slurm-$SLURM_JOB_ID}; run=(--out "$out" "$@"); fi
head=${VSR_HEAD_ADDRESS:-$(hostname -I | awk '{print $1}')}
tasks=${SLURM_NTASKS:-1}
nodes=${SLURM_JOB_NUM_NODES:-1}
slots=${VSR_SLOTS:-$(( 2 * tasks / nodes > 4 ? 2 * tasks / nodes : 4 ))}

mkdir -p "$out"
[ -f "$out/key" ] || "$bin/vsr-key" new "$out/key"
# Every process of the job (srun passes the environment on) discovers through the head's
# server, on a domain of the job's own so that jobs sharing a network stay apart.
export VSR_KEY=$out/key ROS_DISCOVERY_SERVER=$head:11811 ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET
export ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-$(( SLURM_JOB_ID % 100 + 1 ))}
echo "head $head, domain $ROS_DOMAIN_ID, $tasks workers and $nodes learners with $slots slots, run in $out"

# vsr-launch starts the server; its own nodes reach it on the loopback, the others at $head.
"$bin/vsr-launch" --discovery-server --learners 0 --workers 0 "${run[@]}" &
launcher=$!
srun --overlap --ntasks="$tasks" --kill-on-bad-exit=0 \
    bash -c 'exec "$0" --name "worker_${SLURM_JOB_ID}_${SLURM_PROCID}"' "$bin/vsr-worker" &
workers=$!
srun --overlap --ntasks="$nodes" --ntasks-per-node=1 --kill-on-bad-exit=0 \
    bash -c 'exec "$0" --slots "$1" --name "learner_${SLURM_JOB_ID}_${SLURM_NODEID}"' "$bin/vsr-learner" "$slots" &
learners=$!

status=0
wait "$launcher" || status=$?
scancel --signal=TERM "$SLURM_JOB_ID"      # the steps' nodes end cleanly (srun itself would SIGKILL them)
wait "$workers" "$learners" 2>/dev/null || true
exit "$status"
