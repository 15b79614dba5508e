#!/bin/bash
# The GPU sweep, in priority order, started by benchmarks/device/call.sh in the background: the
# first grid named by the call (default: the project default KAMMA-GV), the default KAMMA 4D,
# the friction-cone cost, issue 12's DR grid (shift suites and sim2sim run on the CPU from the
# policies that come back: kamma_jax.packs.load_run), issue 10's diagnosis rows (default-upd64
# is core4d). Each step's log and results land in /tmp/res/NAME; queue.log says what started
# and ended.
cd /tmp/repo
export PYTHONPATH=/tmp/site:. PYTHONUNBUFFERED=1
S=/tmp/res; mkdir -p $S
step() { local name=$1; shift; echo "$(date -u +%FT%TZ) start $name" >> $S/queue.log
  "$@" > $S/$name.log 2>&1; echo "$(date -u +%FT%TZ) end $name rc=$?" >> $S/queue.log; }
nvidia-smi --query-gpu=name,memory.total --format=csv > $S/gpu.txt
step core python3 -m kamma_jax.grid $(cat $S/core_variants) --out $S/core --no-progress
step core4d python3 -m kamma_jax.grid tuned --variants kamma --out $S/core4d --no-progress
step cone python3 -m benchmarks.friction_cone --envs 256 4096 65536 --steps 10 --repeats 5 --json $S/friction_cone.json
step dr python3 -m kamma_jax.grid dr --out $S/dr --no-progress
step nstep3 python3 -m kamma_jax.grid diagnosis --out $S/nstep3 --no-progress --variants default-nstep3
step diagnosis python3 -m kamma_jax.grid diagnosis --out $S/diagnosis --no-progress --variants \
  gamma-0.99 reward-x0.1 obs-norm preact-0.01 trunc-terminal noise-per-env handover-150k \
  default-ddpg default-no-layernorm default-no-obs-norm default-no-q-bound
step batch2048 python3 -m kamma_jax.grid diagnosis --out $S/batch2048 --no-progress --variants default-batch2048
echo "$(date -u +%FT%TZ) queue done" >> $S/queue.log
