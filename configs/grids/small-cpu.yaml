# The thesis core against the project default at a size a 2-core CPU trains in well under an
# hour: KAMMA 4D and KAMMA-GV (the README command's variant), and KAMMA-GV under domain
# randomisation (configs/dr/), 5 seeds each, 32 envs, 128-128
# networks, batch 256, 8 updates per vectorised step, 640 episodes (2,000 vectorised steps),
# expert hand-over and curriculum over 20 k env steps (the ANCHORS CPU run's size). It tests the
# cores' robustness across seeds, not the full-size result (docs/learning.md).
name: small-cpu
seeds: 5
seed: 20
set:
  - agent.critics=2
  - agent.hidden=[128, 128]
  - agent.batch_size=256
  - agent.updates_per_step=8
  - agent.replay_capacity=100000
  - schedule.decay_steps=20000
  - curriculum.horizon_steps=20000
  - train.num_envs=32
  - train.episodes=640
  - train.chunk_iterations=100
  - train.checkpoint_every=1000000
  - train.checkpoint_replay=false
variants:
  thesis: configs/thesis/kamma.yaml
  # The default rows are their own program beside the thesis rows (fine inputs widen the
  # networks' input).
  default: configs/kamma.yaml
  thesis-gv: configs/thesis/kamma-gv.yaml
  default-gv: configs/kamma-gv.yaml
  # Its own program (randomisation fixes compiled constants): the DR preset of issue 12 (with
  # the privileged critic since 2026-12-18; results stored before ran the plain critic).
  default-gv-dr: configs/dr/kamma-gv.yaml
  # The DR preset's roughness (one seed of five chatters with the privileged critic,
  # results/small-cpu-asym-dr): three times the CAPS temporal weight, or the CAPS spatial term
  # at the scale of the observation noise. Traced weights: both pack with default-gv-dr.
  default-gv-dr-caps3: {config: configs/dr/kamma-gv.yaml, set: [agent.smooth_temporal=3.0]}
  default-gv-dr-spatial:
    config: configs/dr/kamma-gv.yaml
    set: [agent.smooth_spatial=1.0, agent.smooth_sigma=0.1]
tables:
  small: [thesis, default, thesis-gv, default-gv, controller]
  dr: [default-gv, default-gv-dr, controller]
  drsmooth: [default-gv-dr, default-gv-dr-caps3, default-gv-dr-spatial, controller]
