#!/bin/bash
# The GPU sweep, started by benchmarks/device/call.sh in the background: runs the steps named in
# /tmp/res/steps (call.sh's second argument) in that order. thesis, tuned: the nine-variant
# grids at 10 seeds (90 agents each; issue 10's final tables, issue 11's grid timing); gv, 4d:
# the project default's KAMMA-GV and KAMMA 4D at 10 seeds (tuned grid); tuned7: the tuned grid's
# other seven variants (70 agents in two programs, 40 and 30: a cut-off call keeps the first whole; its
# KAMMA 4D and KAMMA-GV rows are results/gpu-project-default's); tuned7a-d: the same seven in
# four grids of two, two, two and one variants (20 agents, ~9 min on an H200: one fits what a
# session's device time has left after its refused starts); gvcos, 4dcos: KAMMA-GV
# and KAMMA 4D with cosine-annealed learning rates (configs/grids/anneal.yaml; seeds of gv and
# 4d); anneal: 4d, 4dcos and gvcos as one program (30 agents: the GPU is far from saturated by
# 10); 4dgvcos: 4d and gvcos as one program (20 agents); smooth: KAMMA 4D with and without the
# CAPS smoothness terms or a 5x pre-activation penalty (configs/grids/smooth.yaml, 40 agents;
# smooth3: without the CAPS-1 row, 30 agents);
# dr: issue 12's DR KAMMA-GV (its non-DR twin is gv); dr4d: DR KAMMA 4D (twin: anneal's kamma);
# noise4d: KAMMA 4D with only DR's observation noise, with and without the privileged critic (10
# agents, one program, ~5 min); dr4d2x: dr4d with twice
# the training episodes (is DR's nominal cost a budget the randomised task needs? ~8 min);
# drdefault: the DR presets as they are now (fine inputs, CAPS, privileged critic), KAMMA-GV and
# KAMMA 4D, 5 seeds each, and KAMMA-GV with the error integrals (configs/grids/dr-default.yaml;
# 15 agents in two programs, ~11 min); drintegral: only its integral variant (5 agents, one
# program; the other two ran on 2026-12-21, results/gpu-dr-default); dr25: KAMMA-GV DR with and
# without the integrals on seeds 25-29 (two programs of 5, ~11 min: 10 seeds for the preset's choice);
# dr25i: only its integral program (~6 min; the other ran on 2026-12-22, results/gpu-dr25);
# drwide: the integral variant trained on 0.5-2.5 m/s commands with twice the episodes (seeds
# 20-24, ~10 min: does the full size keep the rest of the suite while the wide ramp's low commands
# are trained? At small size it did not, results/small-cpu-dr-integral-wide-commands; at full size
# it did on 4 of 5 seeds, results/gpu-drwide); drwide25: the same on seeds 25-29 (its 10 seeds).
# Both ran as kamma-gv-dr-integral with --episodes and --set; the grid's kamma-gv-dr-wide row
# (configs/dr/kamma-gv-wide.yaml) is that config, so the steps now name it;
# newton: the raw
# rollout at Newton 4/8 against 1/4 with the elliptic cone (envs/PHYSICS.md: equal speeds to 2e-6
# m/s without sliding), 256, 4,096 and 23,040 envs (the thesis grid's 90 agents x 256; ~2 min);
# throughput, cone: the trainer at 64 vs 16 updates and the friction cones' cost; diagnosis:
# issue 10's single-mechanism rows beside their thesis baseline (60 agents; diagnosis1 and
# diagnosis2: its two halves, each with the baseline, 30 and 35 agents); ablation: the
# default core at 16 updates (10 seeds) beside each ingredient taken out and the robust
# combination on the thesis file (35 agents); noise: the default core at 16 updates with
# exploration noise 0.2 and per-env levels 0.05-0.4 beside it (20 agents, one program);
# nstep3, batch2048: the rows with other array shapes; fine: the project default (fine inputs and
# CAPS temporal) KAMMA 4D and KAMMA-GV at 64 updates (10 seeds each) beside default-upd64 without
# either (25 agents, two programs);
# adaptive4d, adaptivegv: issue 13's adaptive grid (configs/grids/adaptive.yaml) in its two packs
# (50 and 60 agents, ~17-23 min each: more than one call); adaptive4d-a/-b, adaptivegv-a/-b: the
# same in halves of 20-30 agents (30 agents: 914 s on an H100, 2026-12-24, two calls; join them with
# python -m kamma_jax.merge adaptive --out DIR PARTS): -a the clock, the triggered schedule and
# the clock or sooner; -b the Q-filter, all combined (and GV's triggered curriculum).
# adaptivegv-a30: adaptivegv-a's rows at seeds 30-39 (30 agents, ~11 min on an H200): 20 seeds of
# the GV trigger against its clock under the robustness suite, where 10 hinted (P 0.73 under
# damping x0.5 and the wide ramp, results/gpu-adaptive-gv-a/shifts.md); merge with the -a part.
# il: KAMMA-IL on the project default with and without the pre-activation penalty (10 agents,
# ~6 min: does the penalty cap its torque at ~2.5 N·m? results/tuned).
# integral: the project default's KAMMA 4D and KAMMA-GV with the error integrals as inputs, 10
# seeds each (20 agents, one program, ~9.5 min on an H100): issue 10's best seed and KAMMA-GV's
# steady state, beside results/gpu-project-default.
# long: the project default's KAMMA 4D and KAMMA-GV at 10,000 episodes, 10 seeds each (20 agents,
# ~16 min on an H200; results/gpu-long: since then the default's length); ablation-default: the
# default with TD3, critic LayerNorm or the bounded target taken out, seeds 20-24 at 10,000 episodes
# (15 agents, ~13 min), beside results/gpu-long.
# cmdbuf: the trainer (256 envs, 64 updates, one agent) and the raw rollout under three XLA
# command-buffer settings, one process each (~6 min; ~105 s a process on an H200, 65 s of it
# compile, 2026-12-24): XLA's default (fusions and library calls
# as CUDA graphs), plus WHILE and CONDITIONAL (each lax.scan, the 60-substep physics and the 64
# updates, one graph), and none. One agent is latency-bound (RESULTS.md §9), so fewer launches
# are the cut that changes no number the learner sees.
# caps4d: KAMMA 4D on the project default with CAPS temporal weight 3, 10 seeds at 10,000
# episodes (10 agents, ~11 min): does it stop the 4D seed that chatters in results/gpu-long?
# envs1024: the project default's KAMMA 4D and KAMMA-GV at 1,024 envs per agent (64 updates per
# vectorised step, the average over 50 iterations), 10 seeds each at 10,000 episodes (20 agents,
# one program, 1,000 iterations; 315 s on an H200): the time-to-quality shape that beat PPO
# (RESULTS.md §8), judged on its final ramp beside results/gpu-long (256 envs). envs1024h: the
# same with the hand-over and GV's horizon over 100 k env steps (316 s). Both ran on 2026-12-25
# (results/gpu-envs1024: KAMMA 4D with the 100 k hand-over ends as the default); envs1024h is
# queued again on the critic ensemble, the full-size check that it learns as before.
# brax256, brax4096: benchmarks.brax_baselines (ours, Brax SAC and PPO in one process) at 256 and
# 4,096 envs (RESULTS.md §3: PPO was cut off on 2026-12-15, so it runs first now; a few minutes each).
# bdreplay: configs/grids/bd-replay.yaml, KAMMA-BD with 1 M, 200 k and 10 k replay (30 agents,
# ~10 min): does dropping the early, expert-era transitions end its late rise between the modes?
# throughput-probes: benchmarks.trainer_throughput at the default's shape (256 envs, 64 updates)
# for 1, 3 and 30 agents, without and with 16 probe pairs (~7 min: six compiles): what the triggered hand-over's
# probes cost now that they step in the agents' own physics call (they doubled an iteration when
# they had calls of their own; docs/adaptive.md).
# throughput-1024: benchmarks.trainer_throughput at 1,024 and 256 envs, 64 and 1 updates per
# vectorised step, 1 and 3 agents (~8 min: eight compiles): where an iteration's time goes at the
# 1,024-env shape that beat PPO to the Controller (RESULTS.md §8): physics and collection (1
# update) against the updates, alone and packed as the time-to-quality steps pack.
# updatecost: benchmarks.update_cost at 1, 3 and 30 agents, 64 updates, 1 M replay (~3 min: twelve
# compiles): what one update costs, and what a vmapped critic ensemble and a flattened Adam save.
# pack180: benchmarks.pack_scaling at 1 and 180 agents (~4 min; RESULTS.md §9's missing row).
# readme: the README's main command on its own (one agent), timed; its run lands in /tmp/res/readme.
# ttq-ours, ttq-sac-SEED, ttq-ppo-SEED: issue 11's time to quality (benchmarks/RESULTS.md §8) at
# 400 s of training clock per run, past the 10,000-episode default (~346 s alone on an H200):
# ttq-ours our seeds 20-22 packed in one program (~8 min), ttq-sac-20 … one Brax seed each
# (~8 min); a ttq step NAME:N trains N s of clock instead (ttq-ours:300: when less device time is
# left); merge the JSON files here with `python -m benchmarks.time_to_quality --merge`.
# ttq-ours-ENVS: ours as in ttq-ours at ENVS envs per agent (labelled ours-ENVS), 150 s of clock
# and an evaluation every 2 s (~5 min): does collecting the expert's 300 k hand-over steps sooner
# bring the learner to the Controller sooner? (RESULTS.md §8: at 256 envs it crosses at the
# hand-over, ~110 s.) The shipped actor's average spans 200 x 256 / ENVS iterations, the default's
# 51 k env steps (200 iterations at 4,096 envs would outlast the hand-over's 73).
# ttq-ours-ENVS-handover-STEPS, ttq-ours-ENVS-300hz, ttq-ours-ENVS-handover-STEPS-300hz: the
# same at ENVS envs with ttq-handover-STEPS's and/or ttq-300hz's settings (labelled
# ours-ENVS-...): the levers together (RESULTS.md §8, 2026-12-25: each alone, at 256 envs); a
# part `alone` (e.g. ttq-ours-1024-handover-100000-alone) trains each seed in its own program,
# one after another, as Brax's seeds are timed (~3x the step's time; a pack of three agents is
# ~20 % slower an iteration than one agent alone, RESULTS.md §8 "What the probe pairs cost").
# ttq-utd-ENVS (labelled ours-utd-ENVS): the same with 64 x ENVS / 256 updates per vectorised
# step, the default's updates per env step (results/small-cpu-envs128: a quarter of the updates at
# equal env steps tracked worse); the updates then cost what they cost at 256 envs, the physics a
# quarter or less.
# ttq-fastsac: ours at FastSAC's shape (ANCHORS.md: 4,096 envs, batch 8,192, 8 updates per
# vectorised step; holosoma), 150 s: few large-batch updates, where ttq-utd-4096's 1,024 small ones
# make the update work the time to quality.
# ttq-early, ttq-sched: ours at the default's shape with issue 13's triggered hand-over (the clock
# or sooner once the learner's probes beat the Controller's; or the performance-triggered p),
# 16 probe pairs, 150 s (NAME:200 for more): does handing over when the learner is ready bring
# the time to quality below the clock's hand-over at ~110-135 s (RESULTS.md §8)?
# ttq-handover-STEPS: ours at the default's shape with the expert's decay and GV's horizon over
# STEPS env steps instead of 300 k (e.g. ttq-handover-100000:200): the crossing follows the
# hand-over (RESULTS.md §8); does an earlier one keep the learner at the Controller (at small size
# half the hand-over tracked worse at the end, results/small-cpu-upd32-handover10k)?
# ttq-300hz: ours at the default's shape trained at half the physics rate (30 substeps a control
# step, not 60), scored on the default 600 Hz robot (--score-set): the physics is about half an
# iteration (RESULTS.md §8); 300 Hz moves the Controller's ramp by 5e-5 m/s (envs/PHYSICS.md).
# Shift suites and sim2sim run on the CPU from the policies that come back
# (kamma_jax.packs.load_run). A grid step NAME:N trains N seeds instead of the grid's own count
# (e.g. 4d:5). Each step's log and results land in /tmp/res/NAME; queue.log says what started
# and ended.
cd /tmp/repo
export PYTHONPATH=/tmp/site:. PYTHONUNBUFFERED=1
S=/tmp/res; mkdir -p $S
step() { local name=$1; shift; echo "$(date -u +%FT%TZ) start $name" >> $S/queue.log
  "$@" > $S/$name.log 2>&1; echo "$(date -u +%FT%TZ) end $name rc=$?" >> $S/queue.log; }
# ttq_shape STEP LABEL ENVS UPDATES [ARGS...]: ours at ENVS envs and UPDATES updates per
# vectorised step, its actor averaged over the default's 51 k env steps (200 x 256 / ENVS steps);
# its seeds packed in one program unless PACK is set (PACK= : one program per seed, as Brax's).
ttq_shape() { local name=$1 label=$2 envs=$3 upd=$4; shift 4
  step $name python3 -m benchmarks.time_to_quality --trainers ours ${PACK---pack-ours} --envs $envs \
    --ours-label $label --budget-s ${N:-150} --eval-every-s 2 --set agent.updates_per_step=$upd \
    --set agent.policy_average_steps=$((200 * 256 / envs)) "$@" --json $S/$name.json; }
# The levers' settings, shared by ttq-handover-*, ttq-300hz and the ttq-ours-* parts.
handover() { echo --set schedule.decay_steps=$1 --set curriculum.horizon_steps=$1; }
HZ300=(--set robot.physics_hz=300 --score-set robot.physics_hz=600)
grid() { local name=$1; shift; step "$name" python3 -m kamma_jax.grid "$@" --out $S/$name --no-progress $SEEDS; }
declare -A ADAPTIVE=([adaptive4d-a]="kamma kamma-sched kamma-early" [adaptive4d-b]="kamma-q kamma-all"
  [adaptivegv-a]="kamma-gv kamma-gv-sched kamma-gv-early" [adaptivegv-b]="kamma-gv-cur kamma-gv-q kamma-gv-all")
ADAPTIVE[adaptive4d]="${ADAPTIVE[adaptive4d-a]} ${ADAPTIVE[adaptive4d-b]}"
ADAPTIVE[adaptivegv]="${ADAPTIVE[adaptivegv-a]} ${ADAPTIVE[adaptivegv-b]}"
nvidia-smi --query-gpu=name,memory.total --format=csv > $S/gpu.txt
for s in $(cat $S/steps); do
  N=; [[ $s == *:* ]] && N=${s#*:}; SEEDS=${N:+--seeds $N}; unset PACK
  case ${s%%:*} in
    thesis) grid thesis thesis ;;
    tuned) grid tuned tuned ;;
    tuned7) grid tuned7 tuned --variants ka-ddpg-1d ka-ddpg-2d ka-ddpg-4d kamma-il kamma-bd \
      kamma-gv-fifo kamma-bd-fifo --max-agents 40 ;;
    tuned7a) grid tuned7a tuned --variants ka-ddpg-1d ka-ddpg-2d ;;
    tuned7b) grid tuned7b tuned --variants ka-ddpg-4d kamma-il ;;
    tuned7c) grid tuned7c tuned --variants kamma-bd kamma-gv-fifo ;;
    tuned7d) grid tuned7d tuned --variants kamma-bd-fifo ;;
    gv) grid gv tuned --variants kamma-gv ;;
    4d) grid 4d tuned --variants kamma ;;
    gvcos) grid gvcos anneal --variants kamma-gv-lrcos ;;
    4dcos) grid 4dcos anneal --variants kamma-lrcos ;;
    anneal) grid anneal anneal ;;
    smooth) grid smooth smooth ;;
    smooth3) grid smooth smooth --variants kamma kamma-caps-0.1 kamma-preact-0.05 ;;
    4dgvcos) grid 4dgvcos anneal --variants kamma kamma-gv-lrcos ;;
    dr) grid dr dr --variants kamma-gv-dr ;;
    dr4d) grid dr4d dr --variants kamma-dr ;;
    noise4d) grid noise4d dr --variants kamma-noise-dr kamma-noise-dr-asym ;;
    dr4d2x) grid dr4d2x dr --variants kamma-dr --episodes 10000 ;;
    drdefault) grid drdefault dr-default --variants kamma-gv-dr kamma-dr kamma-gv-dr-integral ;;
    drintegral) grid drintegral dr-default --variants kamma-gv-dr-integral ;;
    dr25) grid dr25 dr-default --variants kamma-gv-dr kamma-gv-dr-integral --first-seed 25 ;;
    dr25i) grid dr25i dr-default --variants kamma-gv-dr-integral --first-seed 25 ;;
    il) grid il diagnosis --variants il-default il-no-preact ;;
    integral) grid integral diagnosis --variants project-default-integral project-default-gv-integral ;;
    long) grid long diagnosis --variants project-default project-default-gv --episodes 10000 ;;
    ablation-default) grid ablation-default diagnosis --variants project-default-ddpg \
      project-default-no-layernorm project-default-no-q-bound --episodes 10000 ;;
    bdreplay) grid bdreplay bd-replay ;;
    caps4d) grid caps4d diagnosis --variants project-default-caps3 --episodes 10000 ;;
    envs1024) grid envs1024 diagnosis --variants project-default-1024 project-default-gv-1024 \
      --episodes 10000 ;;
    envs1024h) grid envs1024h diagnosis --variants project-default-1024-handover100k \
      project-default-gv-1024-handover100k --episodes 10000 ;;
    drwide|drwide25) grid ${s%%:*} dr-default --variants kamma-gv-dr-wide \
      $([ ${s%%:*} = drwide25 ] && echo --first-seed 25) ;;
    newton) step newton python3 -m benchmarks.env_throughput --envs 256 4096 23040 --steps 10 --repeats 3 \
      --variants sphere:4:8 sphere:1:4 --json $S/env_newton.json ;;
    throughput) step throughput python3 -m benchmarks.trainer_throughput --envs 256 --updates 64 16 \
      --iterations 20 --json $S/trainer_throughput.json ;;
    throughput-1024) step throughput-1024 python3 -m benchmarks.trainer_throughput --envs 1024 256 \
      --updates 64 1 --agents 1 3 --iterations 20 --json $S/trainer_throughput_1024.json ;;
    updatecost) step updatecost python3 -m benchmarks.update_cost --agents 1 3 30 --updates 64 \
      --json $S/update_cost.json ;;
    throughput-probes) step throughput-probes python3 -m benchmarks.trainer_throughput --envs 256 \
      --updates 64 --agents 1 3 30 --probes 0 16 --iterations 20 --json $S/trainer_throughput_probes.json ;;
    cmdbuf) for v in "default|" "while|FUSION,CUBLAS,CUBLASLT,CUSTOM_CALL,CUDNN,CONDITIONAL,WHILE" "none|"; do
        e=(); [ "${v%%|*}" = default ] \
          || e=("XLA_FLAGS=${XLA_FLAGS:+$XLA_FLAGS }--xla_gpu_enable_command_buffer=${v#*|}")
        step cmdbuf-${v%%|*} env "${e[@]}" python3 -m benchmarks.trainer_throughput \
          --envs 256 --updates 64 --agents 1 --iterations 20 --json $S/cmdbuf_${v%%|*}.json; done ;;
    cone) step cone python3 -m benchmarks.friction_cone --envs 256 4096 65536 --steps 10 --repeats 5 \
      --json $S/friction_cone.json ;;
    nstep3) grid nstep3 diagnosis --variants default-nstep3 ;;
    diagnosis) grid diagnosis diagnosis --variants thesis gamma-0.99 gamma-0.97 reward-x0.1 \
      obs-norm q-bound preact-0.01 trunc-terminal noise-per-env handover-150k td3 layernorm ;;
    diagnosis1) grid diagnosis1 diagnosis --variants thesis gamma-0.99 gamma-0.97 reward-x0.1 \
      obs-norm q-bound ;;
    diagnosis2) grid diagnosis2 diagnosis --variants thesis preact-0.01 trunc-terminal \
      noise-per-env handover-150k td3 layernorm ;;
    ablation) grid ablation diagnosis --variants default default-ddpg default-no-layernorm \
      default-no-obs-norm default-no-q-bound robust ;;
    batch2048) grid batch2048 diagnosis --variants default-batch2048 ;;
    noise) grid noise diagnosis --variants default default-noise0.2 default-noise-per-env ;;
    fine) grid fine diagnosis --variants default-upd64 project-default project-default-gv ;;
    adaptive4d|adaptivegv|adaptive4d-a|adaptive4d-b|adaptivegv-a|adaptivegv-b)
      grid ${s%%:*} adaptive --variants ${ADAPTIVE[${s%%:*}]} ;;
    adaptivegv-a30) grid adaptivegv-a30 adaptive --variants ${ADAPTIVE[adaptivegv-a]} --first-seed 30 ;;
    ttq-ours) step ${s%%:*} python3 -m benchmarks.time_to_quality --trainers ours --pack-ours \
      --budget-s ${N:-400} --json $S/${s%%:*}.json ;;
    ttq-ours-*) IFS=- read -r -a w <<< "${s%%:*}"; x=(); i=3
      while [ $i -lt ${#w[@]} ]; do case ${w[i]} in
          handover) x+=($(handover ${w[i+1]})); i=$((i + 2)) ;;
          300hz) x+=("${HZ300[@]}"); i=$((i + 1)) ;;
          alone) PACK=; i=$((i + 1)) ;;
          *) echo "$(date -u +%FT%TZ) unknown part ${w[i]} of $s" >> $S/queue.log; break ;;
        esac; done
      [ $i -lt ${#w[@]} ] || { t=${s%%:*}; ttq_shape $t ours-${t#ttq-ours-} ${w[2]} 64 "${x[@]}"; } ;;
    ttq-utd-*) e=${s%%:*}; e=${e##*-}; ttq_shape ${s%%:*} ours-utd-$e $e $((64 * e / 256)) ;;
    ttq-early|ttq-sched) t=${s%%:*}; t=${t#ttq-}; ttq_shape ${s%%:*} ours-$t 256 64 --set probe.envs=16 \
      --set schedule.trigger=$([ $t = early ] && echo earliest || echo performance) ;;
    ttq-handover-*) e=${s%%:*}; e=${e##*-}; ttq_shape ${s%%:*} ours-handover-$e 256 64 $(handover $e) ;;
    ttq-300hz) ttq_shape ${s%%:*} ours-300hz 256 64 "${HZ300[@]}" ;;
    ttq-fastsac) ttq_shape ttq-fastsac ours-fastsac 4096 8 --set agent.batch_size=8192 ;;
    ttq-sac-*|ttq-ppo-*) t=${s%%:*}; t=${t#ttq-}; step ${s%%:*} python3 -m benchmarks.time_to_quality \
      --trainers ${t%%-*} --seeds ${t#*-} --budget-s ${N:-400} --json $S/${s%%:*}.json ;;
    brax256) step brax256 python3 -m benchmarks.brax_baselines --envs 256 --steps 102400 --algos ppo sac \
      --json $S/brax_baselines_256.json ;;
    brax4096) step brax4096 python3 -m benchmarks.brax_baselines --envs 4096 --steps 409600 --algos ppo sac \
      --json $S/brax_baselines_4096.json ;;
    pack180) step pack180 python3 -m benchmarks.pack_scaling --agents 1 180 --json $S/pack_scaling_180.json ;;
    readme) step readme bash -c "time python3 train.py --algo kamma --curriculum gv --num-envs 256 \
      --no-progress --run-dir $S/readme/run" ;;
    *) echo "$(date -u +%FT%TZ) unknown step $s" >> $S/queue.log ;;
  esac
done
echo "$(date -u +%FT%TZ) queue done" >> $S/queue.log
