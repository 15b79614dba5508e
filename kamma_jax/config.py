"""Typed experiment configuration: dataclasses loaded from YAML, validated before anything compiles."""

from __future__ import annotations

import dataclasses
import math
import typing
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from kamma_jax.envs.params import Randomization, RobotParams, TaskParams
from kamma_jax.envs.params import documented as _doc

ALGOS = ("ddpg", "ka-ddpg", "kamma", "kamma-il")
CURRICULA = ("none", "gv", "bd")
SCHEDULES = ("linear", "exponential", "staged")
GUIDE_NORMS = ("norm", "squared")
CORES = ("ddpg", "td3")
TRIGGERS = ("clock", "performance", "earliest")
MASKED_ALGOS = ("kamma", "kamma-il")
"""Learners whose expert acts by KAMMA's Bernoulli mask (the only ones the Q-filter applies to)."""


def _positive(section: str, obj: Any, names: str) -> None:
    for name in names.split():
        value = getattr(obj, name)
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(
            value) or value <= 0:
            raise ValueError(f"{section}.{name} must be a positive number, got {value!r}")


def _choice(section: str, name: str, value: str, allowed: tuple[str, ...]) -> None:
    if value not in allowed:
        raise ValueError(f"{section}.{name} must be one of {', '.join(allowed)}; got {value!r}")


@dataclass(frozen=True)
class AgentConfig:
    """The learner and its off-policy core. Defaults are the project's robust core
    (docs/learning.md); configs/thesis/ holds SPEC §5 / thesis Table 4.2 exactly."""

    algo: str = _doc("learner: ddpg, ka-ddpg, kamma or kamma-il", default="kamma")
    hidden: tuple[int, ...] = _doc("hidden layer widths of actor and critic MLPs (ELU)",
                                   default=(512, 512, 128))
    actor_lr: float = _doc("Adam learning rate of the actor", default=3e-4)
    critic_lr: float = _doc("Adam learning rate of the critic", default=1e-3)
    lr_final: float = _doc(
        "both learning rates at the end of training as a fraction of actor_lr and critic_lr, "
        "annealed along a cosine over the run's gradient updates (FastTD3's cosine annealing; "
        "1 keeps them constant, as SPEC §5)", default=1.0)
    batch_size: int = _doc("transitions per gradient update", default=512)
    replay_capacity: int = _doc("ring replay capacity; the oldest transitions are overwritten first",
                                default=1_000_000)
    noise_std: float = _doc("Gaussian exploration noise std in actor-output units [0, 1]",
                            default=0.1)
    tau: float = _doc("soft target update rate", default=0.01)
    gamma: float = _doc("discount factor (thesis 0.999; see docs/learning.md)", default=0.99)
    updates_per_step: int = _doc(
        "gradient updates per vectorised env step (all envs stepped once); see docs/training.md "
        "and docs/learning.md (4x the updates took every small-run seed to the Controller)",
        default=64)
    n_step: int = _doc(
        "n-step returns: the critic target sums up to n stored rewards of one env (cut at its "
        "episode end) and bootstraps with gamma ** n (PQL uses 3; 1 = SPEC §5). Fixes the "
        "compiled program: agents packed together must agree", default=1)
    learning_starts: int = _doc("stored transitions before the first gradient update",
                                default=2048)
    guide_norm: str = _doc("guiding reward distance: 'norm' (Euclidean) or 'squared' (Alg. 1)",
                           default="norm")
    core: str = _doc("off-policy core: 'ddpg' (SPEC §5) or 'td3' (clipped double Q, target "
                     "smoothing, delayed actor; see kamma_jax/ddpg.py)", default="td3")
    critics: int = _doc("critic heads; 0 = what the core needs (ddpg 1, td3 2). Set 2 on ddpg "
                        "variants to pack them with td3 ones (the second head is then unused)",
                        default=0)
    critic_layernorm: bool = _doc("LayerNorm before every hidden activation of the critic",
                                  default=True)
    critic_privileged: bool = _doc(
        "asymmetric actor-critic (Pinto et al. 2018): the critic sees the env's noise-free "
        "observation while the actor sees the noisy one; differs from false only with "
        "observation noise (task.obs_noise_*, randomization.noise_*). The replay stores both "
        "views where a packed agent uses it (docs/learning.md)", default=False)
    obs_norm: bool = _doc("normalise observations by running mean and std (kept in checkpoints "
                          "and in the saved policy)", default=True)
    fine_inputs: float = _doc(
        "if > 0, actor and critic also see tanh(fine_inputs x obs / std) of every observation "
        "(not centred), resolving the near-zero errors that set the steady-state error "
        "(docs/learning.md: 10 took every small-size KAMMA 4D seed below the Controller); 0 = "
        "normalised observations only (SPEC §5). Fixes the compiled program", default=10.0)
    reward_scale: float = _doc("the critic learns the return of reward_scale x stored reward",
                               default=0.1)
    q_bound: bool = _doc("clip the Bellman target at reward_scale x task.bonus / (1 - gamma), "
                         "the largest possible return", default=True)
    actor_preact_penalty: float = _doc(
        "weight of the mean squared pre-sigmoid actor output in the actor loss (keeps the "
        "sigmoid off its flat ends)", default=0.01)
    smooth_temporal: float = _doc(
        "CAPS temporal smoothness (Mysore et al. 2021): weight of the mean squared change of "
        "mu(s) from a stored state to its stored successor (n steps on with n-step returns) in "
        "the actor loss (docs/learning.md: 1 made small-size KAMMA 4D and KAMMA-GV with fine "
        "inputs several times smoother at equal tracking); 0 compiles the term out unless a "
        "packed agent uses it (SPEC §5)", default=1.0)
    smooth_spatial: float = _doc(
        "CAPS spatial smoothness: weight of the mean squared change of mu(s) under Gaussian "
        "noise of std smooth_sigma on the normalised observation, in the actor loss", default=0.0)
    smooth_sigma: float = _doc(
        "std of the spatial term's perturbation, in normalised observation units (std 1)",
        default=0.05)
    noise_std_max: float = _doc(
        "if above noise_std, each env draws its noise std from U[noise_std, noise_std_max] at "
        "every episode start (per-env exploration levels); else every env uses noise_std",
        default=0.0)
    target_noise: float = _doc("td3: std of the target-policy smoothing noise, actor units",
                               default=0.1)
    target_noise_clip: float = _doc("td3: the smoothing noise is clipped to +/- this",
                                    default=0.25)
    policy_delay: int = _doc("td3: critic updates per actor and target update", default=2)
    bootstrap_truncation: bool = _doc(
        "bootstrap through time-limit truncations (SPEC §2); false treats them as terminal",
        default=True)
    expert_q_filter: bool = _doc(
        "KAMMA-Q: where the Bernoulli mask lets the expert act, it acts only if the critic rates "
        "its action above the learner's, Q(s, a_exp) > Q(s, mu(s)) (Nair et al. 2018), Q the min "
        "of the critic heads with td3; off before the first update. kamma / kamma-il only "
        "(docs/adaptive.md)", default=False)
    policy_average_steps: int = _doc(
        "ship an exponential moving average of the actor weights over about this many training "
        "iterations (env steps of each env) instead of the last actor; the average only is "
        "shipped, acting and learning use the online actor (docs/learning.md, late collapse: "
        "200 took the worst of 10 small-size KAMMA-GV seeds from 0.514 to 0.441 m/s). 0 ships "
        "the last actor (SPEC §5)", default=200)

    @property
    def smoothing(self) -> bool:
        """Whether the actor loss needs the CAPS terms at all."""
        return self.smooth_temporal > 0 or self.smooth_spatial > 0

    @property
    def critic_heads(self) -> int:
        """Critic heads actually built."""
        return self.critics or (2 if self.core == "td3" else 1)

    def __post_init__(self) -> None:
        _choice("agent", "algo", self.algo, ALGOS)
        _choice("agent", "guide_norm", self.guide_norm, GUIDE_NORMS)
        _choice("agent", "core", self.core, CORES)
        if self.expert_q_filter and self.algo not in MASKED_ALGOS:
            raise ValueError(f"agent.expert_q_filter filters KAMMA's expert mask; agent.algo "
                             f"{self.algo!r} has none (use {' or '.join(MASKED_ALGOS)})")
        _positive("agent", self, "actor_lr critic_lr batch_size replay_capacity tau gamma "
                  "updates_per_step n_step learning_starts reward_scale policy_delay")
        if (not isinstance(self.policy_average_steps, int) or isinstance(
                self.policy_average_steps, bool) or self.policy_average_steps < 0):
            raise ValueError(f"agent.policy_average_steps must be an integer >= 0 (0 ships the "
                             f"last actor), got {self.policy_average_steps!r}")
        if self.critics not in (0, 1, 2):
            raise ValueError(f"agent.critics must be 0 (auto), 1 or 2, got {self.critics!r}")
        if self.core == "td3" and self.critics == 1:
            raise ValueError("agent.core 'td3' needs two critic heads; set agent.critics to 0 or 2")
        if not isinstance(self.lr_final, (int, float)) or not 0 <= self.lr_final <= 1:
            raise ValueError(f"agent.lr_final must be a fraction in [0, 1], got {self.lr_final!r}")
        for name in ("actor_preact_penalty", "smooth_temporal", "smooth_spatial", "smooth_sigma",
                     "noise_std_max", "target_noise", "target_noise_clip", "fine_inputs"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
                raise ValueError(f"agent.{name} must be a finite number >= 0, got {value!r}")
        if not self.hidden or any(not isinstance(h, int) or h <= 0 for h in self.hidden):
            raise ValueError(f"agent.hidden must be positive layer widths, got {self.hidden!r}")
        if self.noise_std < 0:
            raise ValueError(f"agent.noise_std must be >= 0, got {self.noise_std!r}")
        if not 0 < self.tau <= 1 or not 0 < self.gamma <= 1:
            raise ValueError(f"agent.tau and agent.gamma must lie in (0, 1], got "
                             f"{self.tau!r}, {self.gamma!r}")
        if self.batch_size > self.replay_capacity:
            raise ValueError(f"agent.batch_size ({self.batch_size}) must not exceed "
                             f"agent.replay_capacity ({self.replay_capacity})")
        if self.learning_starts > self.replay_capacity:
            raise ValueError(f"agent.learning_starts ({self.learning_starts}) must not exceed "
                             f"agent.replay_capacity ({self.replay_capacity}): updates would never "
                             "start")


@dataclass(frozen=True)
class ScheduleConfig:
    """Expert schedule p_t (also alpha_t, beta_t) as a function of the env-step count (SPEC §6)."""

    kind: str = _doc("linear max(0, 1 - t/T), exponential exp(-t/T), or staged (steps of 1/n)",
                     default="linear")
    decay_steps: int = _doc("T: env steps (summed over envs) of the decay", default=300_000)
    stages: int = _doc("number of equal steps down for the staged schedule", default=4)
    trigger: str = _doc(
        "clock: p_t follows `kind` over decay_steps (the thesis); performance: p starts at p_max "
        "and moves by p_step at each probe decision (handover_ratio, takeback_ratio; needs "
        "probe.envs > 0; docs/adaptive.md); earliest: the lower of the two, so the expert "
        "leaves by the clock at the latest and sooner once the learner beats it (a decision "
        "moves the p acted on)",
        default="clock")
    p_max: float = _doc(
        "performance: highest p and its start. Below 1, because at p = 1 KAMMA stores zero "
        "reward on every step and the learner could never earn the first step down",
        default=0.9)
    p_min: float = _doc("performance: lowest p (the expert is handed over once p reaches it)",
                        default=0.0)
    p_step: float = _doc("performance: how much p moves at one decision", default=0.1)
    handover_ratio: float = _doc(
        "performance: p steps down when the learner's mean probe error is at most this times "
        "the Controller's on the same commands (below 1: it must beat the Controller by that "
        "margin)", default=1.1)
    takeback_ratio: float = _doc(
        "performance: p steps up when the learner's mean probe error is above this times the "
        "Controller's (it fell behind)", default=1.5)

    def __post_init__(self) -> None:
        _choice("schedule", "kind", self.kind, SCHEDULES)
        _choice("schedule", "trigger", self.trigger, TRIGGERS)
        _positive("schedule", self, "decay_steps stages p_step handover_ratio takeback_ratio")
        if not 0 <= self.p_min <= self.p_max <= 1:
            raise ValueError(f"schedule.p_min ({self.p_min}) and schedule.p_max ({self.p_max}) "
                             "must satisfy 0 <= p_min <= p_max <= 1")
        if self.takeback_ratio < self.handover_ratio:
            raise ValueError(f"schedule.takeback_ratio ({self.takeback_ratio}) must be at least "
                             f"schedule.handover_ratio ({self.handover_ratio})")


@dataclass(frozen=True)
class CurriculumConfig:
    """How commands are drawn at each episode start (SPEC §6)."""

    kind: str = _doc("none (uniform), gv (growing variance) or bd (bimodal drift)", default="none")
    horizon_steps: int = _doc("env steps over which GV widens and BD drifts", default=300_000)
    v_low: float = _doc("lowest command in m/s (all curricula clip to [v_low, v_high])",
                        default=1.0)
    v_high: float = _doc("highest command in m/s", default=2.0)
    gv_sigma_start: float = _doc("GV std at step 0 in m/s", default=0.05)
    gv_sigma_end: float = _doc("GV std at the end of the horizon in m/s", default=0.5)
    gv_stages: int = _doc("GV widens in this many equal stages; 0 widens smoothly", default=0)
    bd_std: float = _doc("std of each BD mode in m/s", default=0.05)
    trigger: str = _doc(
        "clock: GV widens and BD drifts over horizon_steps (the thesis); performance: they "
        "advance by level_step at each probe decision the learner passes (advance_ratio; needs "
        "probe.envs > 0 and kind gv or bd; docs/adaptive.md); earliest: the further of the two, "
        "so the curriculum is complete by the clock at the latest (a decision moves the "
        "progress acted on)", default="clock")
    level_step: float = _doc(
        "performance: progress added per passed decision (0: narrowest / modes together, 1: "
        "widest / modes at v_low and v_high)", default=0.1)
    advance_ratio: float = _doc(
        "performance: the curriculum advances when the learner's mean probe error on the "
        "current command distribution is at most this times the Controller's on the same "
        "commands", default=1.1)

    def __post_init__(self) -> None:
        _choice("curriculum", "kind", self.kind, CURRICULA)
        _choice("curriculum", "trigger", self.trigger, TRIGGERS)
        _positive("curriculum", self, "horizon_steps gv_sigma_start gv_sigma_end bd_std "
                  "level_step advance_ratio")
        if self.trigger != "clock" and self.kind == "none":
            raise ValueError(f"curriculum.trigger {self.trigger!r} moves a gv or bd curriculum; "
                             "curriculum.kind is 'none'")
        if self.level_step > 1:
            raise ValueError(f"curriculum.level_step must be at most 1, got {self.level_step!r}")
        if self.v_low >= self.v_high:
            raise ValueError(f"curriculum.v_low ({self.v_low}) must be below curriculum.v_high "
                             f"({self.v_high})")
        if self.gv_stages < 0:
            raise ValueError(f"curriculum.gv_stages must be >= 0, got {self.gv_stages!r}")


@dataclass(frozen=True)
class ProbeConfig:
    """Shadow probe pairs: the learner alone and the Controller alone on the same commands, the
    evidence of the performance triggers (docs/adaptive.md)."""

    envs: int = _doc(
        "probe pairs per agent: each pair drives one env by the noise-free learner and its twin "
        "(same command, same reset key) by the Controller; not stored, not counted as training "
        "episodes. 0: none. Fixes array shapes: agents packed together must agree", default=0)
    window: int = _doc("probe episodes per decision of the performance triggers", default=8)

    def __post_init__(self) -> None:
        _positive("probe", self, "window")
        if isinstance(self.envs, bool) or not isinstance(self.envs, int) or self.envs < 0:
            raise ValueError(f"probe.envs must be an integer >= 0, got {self.envs!r}")


@dataclass(frozen=True)
class TrainConfig:
    """Size and bookkeeping of a run."""

    num_envs: int = _doc("parallel environments per agent", default=256)
    episodes: int = _doc(
        "training episodes per agent, counted over all its envs (the thesis: 5000, SPEC §5; the "
        "project default trains twice as long, results/gpu-long)", default=10000)
    num_seeds: int = _doc("independent agents (own keys, networks, replay) in one program",
                          default=1)
    seed: int = _doc("seed of the first agent; agent i uses seed + i", default=20)
    chunk_iterations: int = _doc(
        "vectorised env steps per compiled call (one log line and progress tick each)",
        default=100)
    checkpoint_every: int = _doc("chunks between checkpoints (always one at the end)", default=5)
    keep_checkpoints: int = _doc("how many of the latest checkpoints to keep", default=2)
    checkpoint_replay: bool = _doc(
        "store the replay buffer in checkpoints; without it a resumed run starts with an empty "
        "buffer and is no longer identical to an uninterrupted one", default=True)
    evaluate: bool = _doc("run the SPEC §7 evaluation at the end and write eval.json",
                          default=True)
    eval_commands: int = _doc(
        "speed commands of the evaluation ramp, linspace(1, 2, n) m/s; SPEC §7's protocol is 50 "
        "(fewer only for a quick check, whose numbers do not compare with the protocol's)",
        default=50)

    def __post_init__(self) -> None:
        _positive("train", self, "num_envs episodes num_seeds chunk_iterations checkpoint_every "
                  "keep_checkpoints eval_commands")
        if self.seed < 0:
            raise ValueError(f"train.seed must be >= 0, got {self.seed!r}")


@dataclass(frozen=True)
class ExperimentConfig:
    """One named experiment: robot, task, learner, schedules and run size."""

    name: str = _doc("experiment name (used for run directories and tables)", default="kamma")
    description: str = _doc("free text describing the variant", default="")
    robot: RobotParams = _doc("physical robot and simulation", default_factory=RobotParams)
    task: TaskParams = _doc("command, observation, reward and expert", default_factory=TaskParams)
    randomization: Randomization = _doc(
        "domain randomisation of physics and sensing, drawn per env at each reset (off by default)",
        default_factory=Randomization)
    agent: AgentConfig = _doc("learner", default_factory=AgentConfig)
    schedule: ScheduleConfig = _doc("expert schedule", default_factory=ScheduleConfig)
    curriculum: CurriculumConfig = _doc("command curriculum", default_factory=CurriculumConfig)
    probe: ProbeConfig = _doc("learner-vs-Controller probe pairs (performance triggers)",
                              default_factory=ProbeConfig)
    train: TrainConfig = _doc("run size and bookkeeping", default_factory=TrainConfig)

    def __post_init__(self) -> None:
        if self.curriculum.v_low < self.task.v_cmd_low or self.curriculum.v_high > self.task.v_cmd_high:
            raise ValueError(
                f"curriculum range [{self.curriculum.v_low}, {self.curriculum.v_high}] must lie "
                f"inside the task range [{self.task.v_cmd_low}, {self.task.v_cmd_high}]")
        triggered = [f"{name}.trigger {getattr(self, name).trigger!r}"
                     for name in ("schedule", "curriculum") if getattr(self, name).trigger != "clock"]
        if triggered and self.probe.envs == 0:
            verb = "decides" if len(triggered) == 1 else "decide"
            raise ValueError(f"{' and '.join(triggered)} {verb} on probe episodes, but probe.envs "
                             "is 0; set probe.envs > 0 (e.g. 16)")

    @property
    def needed_iterations(self) -> int:
        """Vectorised env steps that cover the episode budget: episodes x length / env count."""
        return math.ceil(self.train.episodes * self.robot.episode_steps / self.train.num_envs)

    @property
    def chunk_iterations(self) -> int:
        """Iterations per compiled call, never more than the run needs."""
        return min(self.train.chunk_iterations, self.needed_iterations)

    @property
    def total_iterations(self) -> int:
        """The needed iterations rounded up to whole chunks."""
        return math.ceil(self.needed_iterations / self.chunk_iterations) * self.chunk_iterations


SECTIONS = {f.name: f.type for f in dataclasses.fields(ExperimentConfig)}


def _coerce(value: Any, annotation: Any, where: str) -> Any:
    """Check a YAML value against a field type, converting lists to tuples and ints to floats."""
    origin = typing.get_origin(annotation)
    if annotation is float and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if annotation is float and isinstance(value, str):
        try:  # YAML 1.1 reads 1e30 (no dot) as a string
            return float(value)
        except ValueError:
            pass
    if annotation is int and isinstance(value, float) and value.is_integer():
        return int(value)
    if origin is tuple:
        if not isinstance(value, (list, tuple)):
            raise ValueError(f"{where} must be a list, got {value!r}")
        item = typing.get_args(annotation)[0]
        return tuple(_coerce(v, item, f"{where}[{i}]") for i, v in enumerate(value))
    if isinstance(annotation, type) and not isinstance(value, annotation) or (
            annotation in (int, float) and isinstance(value, bool)):
        raise ValueError(f"{where} must be of type {annotation.__name__}, got {value!r}")
    return value


def _build(cls: type, data: dict[str, Any], where: str) -> Any:
    if not isinstance(data, dict):
        raise ValueError(f"{where or 'config'} must be a mapping, got {data!r}")
    hints = typing.get_type_hints(cls)
    fields = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - fields)
    if unknown:
        raise ValueError(f"unknown config key(s) {', '.join(f'{where}{k}' for k in unknown)}; "
                         f"allowed in {where.rstrip('.') or 'the top level'}: {', '.join(sorted(fields))}")
    kwargs = {}
    for name, value in data.items():
        hint = hints[name]
        if dataclasses.is_dataclass(hint):
            kwargs[name] = _build(hint, value, f"{where}{name}.")
        else:
            kwargs[name] = _coerce(value, hint, f"{where}{name}")
    return cls(**kwargs)


def from_dict(data: dict[str, Any]) -> ExperimentConfig:
    """Build and validate a config; unknown keys and wrong types raise naming the key."""
    return _build(ExperimentConfig, data, "")


def to_dict(cfg: ExperimentConfig) -> dict[str, Any]:
    """Plain nested dict (tuples as lists) for YAML and JSON."""
    def plain(x):
        if isinstance(x, tuple):
            return [plain(v) for v in x]
        if isinstance(x, dict):
            return {k: plain(v) for k, v in x.items()}
        return x
    return plain(dataclasses.asdict(cfg))


def load(path: str | Path) -> ExperimentConfig:
    """Load a YAML config file."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"config file {path} does not exist")
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as err:
        raise ValueError(f"config file {path} is not valid YAML: {yaml_problem(err)}") from None
    return from_dict(data or {})


def yaml_problem(err: yaml.YAMLError) -> str:
    """What is wrong and where, in one line (PyYAML's messages span several)."""
    mark = getattr(err, "problem_mark", None)
    where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
    return f"{getattr(err, 'problem', None) or str(err).splitlines()[0]}{where}"


def save(cfg: ExperimentConfig, path: str | Path) -> None:
    """Write the resolved config as YAML."""
    Path(path).write_text(yaml.safe_dump(to_dict(cfg), sort_keys=False))


def override(cfg: ExperimentConfig, assignments: list[str]) -> ExperimentConfig:
    """Apply `section.field=value` strings (values parsed as YAML) and re-validate."""
    data = to_dict(cfg)
    for item in assignments:
        key, sep, raw = item.partition("=")
        if not sep:
            raise ValueError(f"--set expects field=value, got {item!r}")
        node = data
        parts = key.strip().split(".")
        for part in parts[:-1]:
            if not isinstance(node.get(part), dict):
                raise ValueError(f"unknown config section {part!r} in {key!r}; sections: "
                                 f"{', '.join(s for s in SECTIONS if isinstance(data[s], dict))}")
            node = node[part]
        if parts[-1] not in node:
            raise ValueError(f"unknown config key {key!r}; allowed: {', '.join(sorted(node))}")
        try:
            node[parts[-1]] = yaml.safe_load(raw)
        except yaml.YAMLError as err:
            raise ValueError(f"--set {item!r}: the value is not valid YAML "
                             f"({yaml_problem(err)})") from None
    return from_dict(data)


def differing_fields(a: ExperimentConfig, b: ExperimentConfig, prefix: str = "") -> list[str]:
    """Dotted names of the fields whose values differ between two configs."""
    out = []
    for f in dataclasses.fields(a):
        va, vb = getattr(a, f.name), getattr(b, f.name)
        if dataclasses.is_dataclass(va):
            out += differing_fields(va, vb, f"{prefix}{f.name}.")
        elif va != vb:
            out.append(f"{prefix}{f.name}")
    return out


def field_help() -> dict[str, str]:
    """Dotted field name -> its documentation, for every leaf field."""
    out = {}
    for section in dataclasses.fields(ExperimentConfig):
        hint = typing.get_type_hints(ExperimentConfig)[section.name]
        if dataclasses.is_dataclass(hint):
            for f in dataclasses.fields(hint):
                out[f"{section.name}.{f.name}"] = f.metadata.get("help", "")
        else:
            out[section.name] = section.metadata.get("help", "")
    return out

