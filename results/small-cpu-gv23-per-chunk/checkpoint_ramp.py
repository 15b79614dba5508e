"""Ramp tracking error of the noise-free policy at every chunk checkpoint of a one-agent run:
whether the final snapshot is typical of the policy late in training.

    python results/small-cpu-gv23-per-chunk/checkpoint_ramp.py RUN_DIR
"""

import sys

import jax
import jax.numpy as jnp
import numpy as np

from kamma_jax import checkpointing, evaluate, packs
from kamma_jax.rundir import RunDir, read_variants

COMMANDS = jnp.asarray(evaluate.ramp_commands((1.0, 2.0, 11)), jnp.float32)
AT_LIMIT_NM = 0.05
"""How close to robot.torque_max a torque counts as at the limit."""


def main(run_dir: str) -> None:
    run = RunDir(run_dir)
    pack = packs.build_pack(read_variants(run))
    mngr = checkpointing.manager(run.checkpoints, 100)
    template = pack.trainer.init(pack.specs)
    limit = pack.cfg.robot.torque_max - AT_LIMIT_NM

    @jax.jit
    def ramp(params, specs):
        p, s = jax.tree.map(lambda x: x[0], (params, specs))
        return evaluate.rollout(pack.env, lambda o: pack.trainer.deterministic_action(p, s, o),
                                COMMANDS, pack.cfg.robot.episode_steps)

    print("| chunk | ramp TE (11 commands), m/s | mean torque, N m | share of torques at the limit |")
    print("|---|---|---|---|")
    for step in sorted(mngr.all_steps()):
        ep = ramp(checkpointing.restore(mngr, step, template).agent.policy_params, pack.specs)
        te = evaluate.episode_metrics(ep, COMMANDS, pack.env.dt)["tracking_error"].mean()
        torques = np.asarray(ep.torques)
        print(f"| {step} | {te:.3f} | {torques.mean():.2f} | {(torques > limit).mean():.2f} |")


if __name__ == "__main__":
    main(sys.argv[1])
