#!/bin/bash
# The GPU sweep, in priority order, started by benchmarks/device/call.sh in the background: the
# first grid named by the call (default: the project default KAMMA-GV) and its shift suite,
# the friction-cone cost, issue 10's diagnosis rows, issue 12's DR grid and shift suites. Each step's log and
# results land in /tmp/res/NAME; queue.log says what started and ended.
cd /tmp/repo
export PYTHONPATH=/tmp/site:. PYTHONUNBUFFERED=1
S=/tmp/res; mkdir -p $S
step() { local name=$1; shift; echo "$(date -u +%FT%TZ) start $name" >> $S/queue.log
  "$@" > $S/$name.log 2>&1; echo "$(date -u +%FT%TZ) end $name rc=$?" >> $S/queue.log; }
nvidia-smi --query-gpu=name,memory.total --format=csv > $S/gpu.txt
step core python3 -m kamma_jax.grid $(cat $S/core_variants) --out $S/core --no-progress
for r in $S/core/runs/pack*; do step suite-core python3 -m kamma_jax.evaluate $r --suite robustness; done
step cone python3 -m benchmarks.friction_cone --envs 256 4096 65536 --steps 10 --repeats 5 --json $S/friction_cone.json
step upd64 python3 -m kamma_jax.grid diagnosis --out $S/upd64 --no-progress --variants default-upd64
step nstep3 python3 -m kamma_jax.grid diagnosis --out $S/nstep3 --no-progress --variants default-nstep3
step diagnosis python3 -m kamma_jax.grid diagnosis --out $S/diagnosis --no-progress --variants \
  gamma-0.99 reward-x0.1 obs-norm preact-0.01 trunc-terminal noise-per-env handover-150k \
  default-ddpg default-no-layernorm default-no-obs-norm default-no-q-bound
step batch2048 python3 -m kamma_jax.grid diagnosis --out $S/batch2048 --no-progress --variants default-batch2048
step dr python3 -m kamma_jax.grid dr --out $S/dr --no-progress
for r in $S/dr/runs/pack*; do step suite-$(basename $r) python3 -m kamma_jax.evaluate $r --suite robustness; done
echo "$(date -u +%FT%TZ) queue done" >> $S/queue.log
