"""Export one trained agent in the forms robot runtimes load (the project's issue 12).

    python -m kamma_jax.export RUN_DIR --out DIR [--agent N|LABEL]

writes to DIR:
    policy.onnx   observation (6,) or (n, 6) (+4 with task.obs_torques, +2 with
                  task.obs_error_integral) -> wheel torques (4,)
                  or (n, 4) in N·m; the normaliser, the MLP, sigmoid, slot mask, wheel
                  embedding and torque mapping and clipping are all in the graph (needs the
                  `onnx` package: extra `export`)
    policy.npz    the same as arrays, for `kamma_jax.numpy_policy` (numpy only)
    policy.json   observation layout, units, wheel order, control rate, source run and agent

The ONNX graph is built node by node from the weights with `onnx.helper` (MatMul, Add, ELU from
Relu / Min / Exp, Sigmoid, Mul, Clip; float64 inside, float32 in and out): jax2onnx 0.17.1 pins
orbax-checkpoint < 0.11.37, which conflicts with the project's orbax pin, and a 3-layer MLP needs
no tracer.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from kamma_jax import normalization, policy
from kamma_jax.envs import observation_fields
from kamma_jax.envs.skid_steer import INTEGRAL_FIELDS, TORQUE_FIELDS
from kamma_jax.errors import ArgumentParser, UserError, finish, run_command
from kamma_jax.trainer import WHEELS

OPSET = 17
IR_VERSION = 8
"""ONNX opset and IR version of the graph: old enough for every current ONNX Runtime."""
UNITS = {"v_cmd": "m/s", "omega_cmd": "rad/s", "e_v": "m/s", "e_omega": "rad/s",
         "a_v": "m/s^2", "a_omega": "rad/s^2", **dict.fromkeys(TORQUE_FIELDS, "N*m"),
         **dict(zip(INTEGRAL_FIELDS, ("m", "rad"), strict=True))}


def policy_arrays(pi: policy.Policy) -> dict[str, np.ndarray]:
    """The agent's normaliser, actor layers, slot mask, embedding and torque range as float32."""
    params, spec = pi.params
    norm = params.obs_norm
    std = normalization.std(norm)
    mlp = params.actor["params"]["MLP_0"]
    dense = sorted((k for k in mlp if k.startswith("Dense_")), key=lambda k: int(k.split("_")[1]))
    out: dict[str, Any] = {"obs_mean": norm.mean, "obs_std": std,
                           "fine_inputs": pi.cfg.agent.fine_inputs,
                           "hidden_layers": np.int32(len(dense) - 1)}
    for i, name in enumerate(dense):
        suffix = "out" if i == len(dense) - 1 else str(i)
        out[f"kernel_{suffix}"], out[f"bias_{suffix}"] = mlp[name]["kernel"], mlp[name]["bias"]
    robot = pi.cfg.robot
    out |= {"slot_mask": spec.action_mask, "embed": spec.embed,
            "torque_min": robot.torque_min, "torque_max": robot.torque_max}
    return {k: np.asarray(v, np.int32 if k == "hidden_layers" else np.float32)
            for k, v in out.items()}


def onnx_model(w: dict[str, np.ndarray]) -> Any:
    """The ONNX model of `numpy_policy.torques` for the arrays `w` (input `obs`, output `torques`)."""
    from onnx import TensorProto, helper, numpy_helper

    inits, nodes = [], []

    def const(name: str, value: np.ndarray) -> str:
        inits.append(numpy_helper.from_array(np.asarray(value, np.float64), name))
        return name

    def node(op: str, inputs: list[str], out: str, **attrs: Any) -> str:
        nodes.append(helper.make_node(op, inputs, [out], **attrs))
        return out

    # float32 in and out, float64 inside (as `numpy_policy`): see its docstring.
    obs = node("Cast", ["obs"], "obs64", to=TensorProto.DOUBLE)
    x = node("Sub", [obs, const("obs_mean", w["obs_mean"])], "centred")
    x = node("Div", [x, const("obs_std", w["obs_std"])], "normalised")
    if float(w.get("fine_inputs", 0.0)) > 0:
        f = node("Div", [obs, "obs_std"], "scaled")
        f = node("Mul", [f, const("fine_inputs", w["fine_inputs"])], "fine_pre")
        f = node("Tanh", [f], "fine")
        x = node("Concat", [x, f], "inputs", axis=-1)
    zero, one = const("zero", np.zeros(())), const("one", np.ones(()))
    for i in range(int(w["hidden_layers"])):
        x = node("MatMul", [x, const(f"kernel_{i}", w[f"kernel_{i}"])], f"dense_{i}")
        x = node("Add", [x, const(f"bias_{i}", w[f"bias_{i}"])], f"pre_{i}")
        # ELU as relu(x) + exp(min(x, 0)) - 1: ONNX Runtime has no float64 Elu kernel.
        neg = node("Exp", [node("Min", [x, zero], f"neg_{i}")], f"exp_{i}")
        x = node("Add", [node("Relu", [x], f"pos_{i}"), node("Sub", [neg, one], f"em1_{i}")],
                 f"hidden_{i}")
    x = node("MatMul", [x, const("kernel_out", w["kernel_out"])], "dense_out")
    x = node("Add", [x, const("bias_out", w["bias_out"])], "z")
    x = node("Sigmoid", [x], "u")
    x = node("Mul", [x, const("slot_mask", w["slot_mask"])], "slots")
    x = node("MatMul", [x, const("embed", w["embed"])], "wheel_u")
    low, high = w["torque_min"], w["torque_max"]
    x = node("Mul", [x, const("torque_span", high - low)], "span_u")
    x = node("Add", [x, const("torque_min", low)], "raw_torques")
    x = node("Clip", [x, "torque_min", const("torque_max", high)], "torques64")
    node("Cast", [x], "torques", to=TensorProto.FLOAT)
    graph = helper.make_graph(
        nodes, "kamma_policy",
        [helper.make_tensor_value_info("obs", TensorProto.FLOAT, None)],
        [helper.make_tensor_value_info("torques", TensorProto.FLOAT, None)], inits)
    d = len(w["obs_mean"])
    graph.doc_string = f"observation ({d},) or (n, {d}) -> wheel torques [fl, rl, fr, rr] in N·m"
    return helper.make_model(graph, opset_imports=[helper.make_opsetid("", OPSET)],
                             ir_version=IR_VERSION, producer_name="kamma_jax.export")


def metadata(pi: policy.Policy, run_dir: Path, files: list[str]) -> dict[str, Any]:
    """What a robot integration needs to know besides the weights."""
    robot = pi.cfg.robot
    return {
        "agent": pi.label, "run": str(run_dir), "action_dim": pi.cfg.task.action_dim,
        "observation": [{"name": f, "unit": UNITS[f]} for f in observation_fields(pi.cfg.task)],
        "observation_notes": "e_v = v_cmd - v, e_omega = omega_cmd - omega; a_v, a_omega are "
                             "the changes of v and omega over the last control step divided by "
                             "its length (0 at the first step); torque_* (if present) are the "
                             "torques the policy output at the previous step (0 at the first); "
                             "int_e_v, int_e_omega (if present) sum error*dt since the start, "
                             "counting only errors below error_integral_band, clipped to "
                             "+/- error_integral_limit",
        **({"error_integral": {"band": pi.cfg.task.error_integral_band,
                               "limit": pi.cfg.task.error_integral_limit}}
           if pi.cfg.task.obs_error_integral else {}),
        "trained_commands": {"v_cmd": [pi.cfg.task.v_cmd_low, pi.cfg.task.v_cmd_high],
                             "omega_cmd": pi.cfg.task.omega_cmd,
                             "note": "outside them the policy extrapolates; an observation "
                                     "that was constant in training (omega_cmd) is divided by "
                                     "the normaliser's floor std 1e-3"},
        "output": {"name": "torques", "wheels": list(WHEELS), "unit": "N*m",
                   "range": [robot.torque_min, robot.torque_max]},
        "control_hz": robot.control_hz, "files": files,
    }


def export(run_dir: str | Path, out: str | Path, agent: int | str = 0) -> list[Path]:
    """Write policy.npz, policy.json and (when `onnx` is installed) policy.onnx; returns them."""
    pi = policy.load(run_dir, agent)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    w = policy_arrays(pi)
    np.savez(out / "policy.npz", **w)
    written = [out / "policy.npz"]
    try:
        import onnx
    except ImportError:
        print("note: the onnx package is missing, so no policy.onnx was written "
              "(pip install 'kamma_jax[export]')", file=sys.stderr)
    else:
        onnx.save(onnx_model(w), out / "policy.onnx")
        written.append(out / "policy.onnx")
    info = out / "policy.json"
    info.write_text(json.dumps(metadata(pi, Path(run_dir), [p.name for p in written]), indent=1))
    return [*written, info]


def _agent(text: str) -> int | str:
    return int(text) if text.isdigit() else text


def main(argv: list[str] | None = None) -> int:
    ap = ArgumentParser(prog="python -m kamma_jax.export",
                        description="Export one agent's final policy as ONNX, .npz and metadata.")
    ap.add_argument("run_dir")
    ap.add_argument("--out", required=True, help="folder to write policy.onnx/.npz/.json to")
    ap.add_argument("--agent", type=_agent, default=0, help="agent index or label (default 0)")
    args = ap.parse_args(argv)
    if Path(args.out).resolve() == Path(args.run_dir).resolve():
        raise UserError("--out must not be the run directory (its policy.json is the run's)")
    for path in export(args.run_dir, args.out, args.agent):
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    finish(run_command(main))
