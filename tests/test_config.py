"""Config loading and validation: every rule has a test, every field is documented."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
import yaml

import train
from kamma_jax import config as C
from tests.conftest import PATIENCE_S

ROOT = Path(__file__).resolve().parent.parent


@pytest.mark.parametrize("data, message", [
    ({"agent": {"algo": "sac"}}, "agent.algo must be one of ddpg, ka-ddpg, kamma, kamma-il"),
    ({"curriculum": {"kind": "xx"}}, "curriculum.kind must be one of none, gv, bd"),
    ({"schedule": {"kind": "cosine"}}, "schedule.kind must be one of"),
    ({"agent": {"guide_norm": "l1"}}, "agent.guide_norm"),
    ({"agent": {"batch_size": 0}}, "agent.batch_size must be a positive number"),
    ({"agent": {"batch_size": 100, "replay_capacity": 50}},
     r"agent.batch_size \(100\) must not exceed agent.replay_capacity \(50\)"),
    ({"agent": {"learning_starts": 20000, "replay_capacity": 10000}},
     r"agent.learning_starts \(20000\) must not exceed agent.replay_capacity \(10000\)"),
    ({"agent": {"hidden": [64, -1]}}, "agent.hidden"),
    ({"agent": {"tau": 1.5}}, "agent.tau"),
    ({"agent": {"lr_final": 1.5}}, r"agent.lr_final must be a fraction in \[0, 1\], got 1.5"),
    ({"agent": {"noise_std": -0.1}}, "agent.noise_std"),
    ({"agent": {"policy_average_steps": -3}},
     r"agent.policy_average_steps must be an integer >= 0 \(0 ships the last actor\), got -3"),
    ({"agent": {"updates_per_step": 0}}, "agent.updates_per_step"),
    ({"train": {"num_envs": 0}}, "train.num_envs must be a positive number"),
    ({"train": {"episodes": -5}}, "train.episodes"),
    ({"train": {"num_seeds": 0}}, "train.num_seeds"),
    ({"train": {"seed": -1}}, "train.seed"),
    ({"train": {"chunk_iterations": 0}}, "train.chunk_iterations"),
    ({"schedule": {"decay_steps": 0}}, "schedule.decay_steps"),
    ({"curriculum": {"v_low": 2.0, "v_high": 1.0}}, "curriculum.v_low"),
    ({"curriculum": {"gv_stages": -1}}, "curriculum.gv_stages"),
    ({"curriculum": {"v_low": 0.5}}, "must lie inside the task range"),
    ({"task": {"action_dim": 3}}, "task.action_dim must be 1, 2 or 4"),
    ({"robot": {"physics_hz": 605}}, r"robot.physics_hz \(605\) must be a multiple"),
    ({"robot": {"torque_min": 3.0}}, "robot.torque_min"),
    ({"agent": {"batchsize": 5}}, "unknown config key.*agent.batchsize"),
    ({"trian": {}}, "unknown config key.*trian"),
    ({"agent": {"batch_size": "big"}}, "agent.batch_size must be of type int"),
    ({"agent": {"actor_lr": True}}, "agent.actor_lr must be of type float"),
    ({"agent": {"hidden": 512}}, "agent.hidden must be a list"),
    ({"agent": 3}, "agent. must be a mapping"),
])
def test_invalid_configs_name_the_value(data, message):
    with pytest.raises(ValueError, match=message):
        C.from_dict(data)


def test_every_field_is_documented():
    helps = C.field_help()
    assert len(helps) > 60
    assert not [k for k, v in helps.items() if len(v) < 10]


def test_every_cli_flag_maps_to_one_field():
    helps = C.field_help()
    assert all(field in helps for field, _ in train.FLAGS.values())
    assert len({f for f, _ in train.FLAGS.values()}) == len(train.FLAGS)


def test_cli_resolution_and_overrides():
    args = train.parser().parse_args(["--algo", "ka-ddpg", "--curriculum", "gv", "--num-envs",
                                      "64", "--action-dim", "2", "--set", "agent.tau=0.02"])
    cfg = train.resolve(args)
    assert (cfg.agent.algo, cfg.curriculum.kind, cfg.train.num_envs, cfg.task.action_dim,
            cfg.agent.tau, cfg.name) == ("ka-ddpg", "gv", 64, 2, 0.02, "ka-ddpg-gv")
    with pytest.raises(ValueError, match="unknown config key 'agent.taux'"):
        train.resolve(train.parser().parse_args(["--set", "agent.taux=1"]))
    with pytest.raises(ValueError, match="--set expects field=value"):
        train.resolve(train.parser().parse_args(["--set", "agent.tau"]))


def test_cli_rejects_bad_values_before_compiling():
    out = subprocess.run([sys.executable, "train.py", "--num-envs", "0"], cwd=ROOT,
                         capture_output=True, text=True, timeout=PATIENCE_S)
    assert out.returncode == 2 and "train.num_envs must be a positive number" in out.stderr
    out = subprocess.run([sys.executable, "train.py", "--algo", "sac"], cwd=ROOT,
                         capture_output=True, text=True, timeout=PATIENCE_S)
    assert out.returncode == 2 and "invalid choice: 'sac'" in out.stderr
    out = subprocess.run([sys.executable, "train.py", "--help"], cwd=ROOT, capture_output=True,
                         text=True, timeout=PATIENCE_S)
    assert out.returncode == 0 and "[agent.replay_capacity]" in out.stdout


def test_every_config_file_loads_and_round_trips(tmp_path):
    files = sorted((ROOT / "configs").glob("**/*.yaml"))
    files = [f for f in files if f.parent.name != "grids"]
    assert len(files) >= 9 + 10 + 6
    for f in files:
        cfg = C.load(f)
        C.save(cfg, tmp_path / "x.yaml")
        assert C.load(tmp_path / "x.yaml") == cfg
    assert C.load(ROOT / "configs/kamma-gv-fifo.yaml").agent.replay_capacity == 10_000


def test_resume_diff_names_fields():
    a = C.ExperimentConfig()
    b = C.override(a, ["agent.tau=0.5", "train.num_envs=8"])
    assert C.differing_fields(a, b) == ["agent.tau", "train.num_envs"]


def test_total_iterations_round_to_whole_chunks():
    cfg = C.from_dict({"train": {"num_envs": 256, "episodes": 5000, "chunk_iterations": 100}})
    # ceil(5000 * 100 / 256) = 1954 -> 20 chunks of 100.
    assert cfg.total_iterations == 2000 and cfg.chunk_iterations == 100
    small = C.from_dict({"train": {"num_envs": 4, "episodes": 2, "chunk_iterations": 100}})
    assert small.total_iterations == 50 and small.chunk_iterations == 50


THESIS_AGENT = {"core": "ddpg", "critic_heads": 1, "hidden": (512, 512, 128), "actor_lr": 3e-4,
                "critic_lr": 1e-3, "lr_final": 1.0, "batch_size": 512, "noise_std": 0.1,
                "tau": 0.01, "gamma": 0.999, "critic_layernorm": False, "obs_norm": False,
                "fine_inputs": 0.0, "smooth_temporal": 0.0, "reward_scale": 1.0, "q_bound": False,
                "actor_preact_penalty": 0.0, "policy_average_steps": 0}
"""SPEC §5 / thesis Table 4.2, the thesis preset's agent."""


def test_thesis_preset_is_spec_section_5_and_differs_from_the_default_in_core_and_length():
    for f in sorted((ROOT / "configs" / "thesis").glob("*.yaml")):
        thesis, default = C.load(f), C.load(ROOT / "configs" / f.name)
        assert {k: getattr(thesis.agent, k) for k in THESIS_AGENT} == THESIS_AGENT, f.name
        assert (thesis.task, thesis.curriculum, thesis.schedule, thesis.name) == (
            default.task, default.curriculum, default.schedule, default.name)
        assert thesis.agent.algo == default.agent.algo
        assert thesis.agent.replay_capacity == default.agent.replay_capacity
        assert thesis.train.episodes == 5000, f.name  # SPEC §5
    # The project default trains twice as long (results/gpu-long: best seed 0.343 -> 0.338).
    assert C.ExperimentConfig().agent.core == "td3" and C.ExperimentConfig().train.episodes == 10000


def test_dr_presets_cover_the_robustness_suite():
    for f in sorted((ROOT / "configs" / "dr").glob("*.yaml")):
        r = C.load(f).randomization
        assert r.enabled
        assert C.load(f).agent.critic_privileged, f.name  # results/small-cpu-asym-dr
        lo_hi = {"mass_scale": (0.8, 1.2), "friction_scale": (0.7 / 0.85, 1.0 / 0.85),
                 "damping_scale": (0.5, 2.0), "torque_gain": (0.9, 0.9)}
        for name, (lo, hi) in lo_hi.items():
            rng = getattr(r, name)
            assert rng[0] <= lo and rng[1] >= hi, (f.name, name)
        # As they were measured: results/dr-default at 5,000, the wide one results/gpu-drwide25.
        assert C.load(f).train.episodes == (10000 if f.stem == "kamma-gv-wide" else 5000), f.name


def test_the_wide_dr_preset_is_what_the_drwide_runs_trained():
    """configs/dr/kamma-gv-wide.yaml claims results/gpu-drwide and gpu-drwide25's numbers: it
    must be the config they stored, and the dr-default grid's kamma-gv-dr-wide row (the preset
    under the grid's checkpoint settings) must train it again."""
    from kamma_jax.grid import load_grid
    from kamma_jax.merge import config_mismatch
    preset = C.load(ROOT / "configs/dr/kamma-gv-wide.yaml")
    assert (preset.task.obs_error_integral, preset.curriculum.v_low, preset.curriculum.v_high,
            preset.curriculum.gv_sigma_end) == (True, 0.5, 2.5, 1.0)
    wanted = load_grid("dr-default", only=["kamma-gv-dr-wide"]).variants["kamma-gv-dr-wide"]
    assert C.differing_fields(preset, wanted) == ["train.checkpoint_every", "train.checkpoint_replay"]
    for part in ("gpu-drwide", "gpu-drwide25"):
        f = ROOT / "results" / part / "runs/pack0-kamma-gv-dr-integral/config.yaml"
        assert config_mismatch(yaml.safe_load(f.read_text()), wanted, set()) == "", part
    narrow = C.load(ROOT / "configs/dr/kamma-gv.yaml")
    assert "differs in" in config_mismatch(C.to_dict(narrow), wanted, set())


def test_grid_entries_carry_their_own_overrides_and_seed_counts():
    from kamma_jax.grid import load_grid, packs

    g = load_grid("diagnosis", only=["thesis", "robust", "default"])
    assert g.seeds_of("thesis") == (20, 21, 22, 23, 24)
    assert g.seeds_of("default") == tuple(range(20, 30))
    robust = g.variants["robust"].agent
    assert (robust.core, robust.gamma, robust.reward_scale, robust.critics) == ("td3", 0.99, 0.1, 2)
    assert g.variants["thesis"].agent.gamma == 0.999 and g.variants["thesis"].agent.critics == 2
    assert packs(g, None) == [["thesis", "robust", "default"]]
    # A pack is filled up to max_agents agents: 5 + 5 fit in 12, the 10-seed variant does not.
    assert packs(g, 12) == [["thesis", "robust"], ["default"]]
    # --first-seed moves every variant's seeds, its own counts kept; --seeds then sets the count.
    moved = load_grid("diagnosis", only=["thesis", "default"], first_seed=25)
    assert moved.seeds_of("thesis") == (25, 26, 27, 28, 29)
    assert moved.seeds_of("default") == tuple(range(25, 35))
    assert load_grid("diagnosis", seeds=2, only=["thesis"], first_seed=7).seeds_of("thesis") == (7, 8)
    with pytest.raises(ValueError, match="--first-seed must be >= 0, got -1"):
        load_grid("tiny", first_seed=-1)


def test_a_grid_row_splices_a_shared_list_of_overrides(tmp_path):
    from kamma_jax.grid import load_grid

    cfg = ROOT / "configs/kamma.yaml"
    grid = tmp_path / "g.yaml"
    grid.write_text(f"""set: [agent.gamma=0.9]
variants:
  a: {{config: {cfg}, set: &shared [agent.tau=0.02, agent.batch_size=64]}}
  b: {{config: {cfg}, set: [*shared, agent.batch_size=32]}}
  c: {{config: {cfg}, set: *shared}}
""")
    v = load_grid(str(grid)).variants
    got = {n: (x.agent.gamma, x.agent.tau, x.agent.batch_size) for n, x in v.items()}
    assert got == {"a": (0.9, 0.02, 64), "b": (0.9, 0.02, 32), "c": (0.9, 0.02, 64)}
    grid.write_text(f"variants:\n  a: {{config: {cfg}, set: [[agent.tau=0.02, 3]]}}\n")
    with pytest.raises(ValueError, match="variant 'a': 'set' items must be FIELD=VALUE strings.*3"):
        load_grid(str(grid))
    grid.write_text(f"set: agent.tau=0.02\nvariants:\n  a: {cfg}\n")
    with pytest.raises(ValueError, match="'set' must be a list of FIELD=VALUE strings, got 'agent"):
        load_grid(str(grid))


def test_a_grid_run_on_some_variants_keeps_only_the_tables_that_say_something_new():
    from kamma_jax.grid import load_grid

    # configs/grids/small-cpu.yaml: small = [thesis, default, thesis-gv, default-gv, controller],
    # dr = [default-gv, default-gv-dr, controller], drsmooth = [default-gv-dr, its two CAPS rows,
    # controller]. With default-gv alone both come down to [default-gv, controller]: one table.
    # With default alone dr is the Controller's: none. With the DR row, drsmooth's one learner
    # row is already in dr: no third table; with the CAPS rows alone, drsmooth only.
    assert load_grid("small-cpu", only=["default-gv"]).tables == {"small": ["default-gv",
                                                                            "controller"]}
    assert load_grid("small-cpu", only=["default"]).tables == {"small": ["default", "controller"]}
    both = load_grid("small-cpu", only=["default-gv", "default-gv-dr"]).tables
    assert both == {"small": ["default-gv", "controller"],
                    "dr": ["default-gv", "default-gv-dr", "controller"]}
    caps = ["default-gv-dr-caps3", "default-gv-dr-spatial"]
    assert load_grid("small-cpu", only=caps).tables == {"drsmooth": [*caps, "controller"]}


def test_every_grid_file_loads_and_the_one_program_grids_pack_once():
    from kamma_jax.grid import load_grid, packs

    files = sorted((ROOT / "configs" / "grids").glob("*.yaml"))
    assert {"thesis", "tuned", "diagnosis", "small-cpu", "tiny"} <= {f.stem for f in files}
    for f in files:
        grid = load_grid(str(f))
        assert grid.variants and all(len(grid.seeds_of(v)) >= 1 for v in grid.variants), f
    # Their files say every row shares one compiled program (agent.critics=2 everywhere) but the
    # diagnosis rows that change array shapes (3-step returns, 64 updates, batch 2048, fine
    # inputs; 1,024 envs per agent), the small grid's default rows (fine inputs widen the
    # networks' input beside the thesis rows) and its domain-randomised rows; the anneal grid's
    # rates and the smooth grid's CAPS weights are traced (one program each).
    shaped = [["default-upd64"], ["default-batch2048"], ["default-nstep3"],
              ["project-default", "project-default-gv", "project-default-ddpg",
               "project-default-no-layernorm", "project-default-no-q-bound",
               "project-default-caps3", "il-default", "il-no-preact"],
              ["project-default-integral", "project-default-gv-integral"],
              ["project-default-1024", "project-default-gv-1024",
               "project-default-1024-handover100k", "project-default-gv-1024-handover100k"]]
    for name, agents, own in (("diagnosis", 28 * 5 + 11 * 10, shaped),
                              ("small-cpu", 7 * 5, [["default", "default-gv"],
                                                    ["default-gv-dr", "default-gv-dr-caps3",
                                                     "default-gv-dr-spatial"]]),
                              ("anneal", 3 * 10, []), ("smooth", 4 * 10, []),
                              ("smooth-q", 2 * 5, []), ("bd-replay", 3 * 10, [])):
        grid = load_grid(name)
        groups = packs(grid, None)
        assert len(groups) == 1 + len(own) and groups[1:] == own, name
        assert sum(len(grid.seeds_of(v)) for v in grid.variants) == agents, name
