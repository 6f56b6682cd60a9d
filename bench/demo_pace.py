"""How the scripted demonstrator's pace shapes its demos: success rate, length, curriculum stages.

    python -m bench demo_pace [--tasks ReachWithObstacleV0,PushWithObstacleV0] [--paces 1.0,0.6,0.3]
                              [--demos 60] [--noise 0.2]

For each task and pace (``demos.speed``, the oracle's action cap), ``--demos`` oracle demos from
rho_0 in one batch (one attempt each, no retries): the share that reaches the goal within the
horizon (and from as many valid starts uniform over the whole start area, the oracle test's
draw), the successful demos' lengths, and the stage spacing a base demo gives at delta_g = 10
(the key position's distance to the goal at s_base[T_b - g] for g = 1, 11, 21, ...), of the demo
from the start line's centre (the start that needs the detour around the obstacle). The noise is
the task kind's human-like share of the pace (``oracle.human_like``), or ``--noise`` in action
units at every pace. Pace and noise are traced, so each task compiles once. No training:
minutes on a CPU.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from bench import common

DELTA_G = 10
# Paces measured when --paces is not given, by the task's kind (its env class): the kind's former
# default first (0.5 and 1.0), then slower ones around the human pools' lengths.
PACES = {"ReachWithObstacle": (0.5, 0.2, 0.16, 0.13, 0.12, 0.11), "PushWithObstacle": (1.0, 0.9, 0.8, 0.7, 0.6)}


def _stage_distances(env, demo, delta_g: int = DELTA_G) -> list[float]:
    """Key-position distance to the goal at s_base[T_b - g], g = 1, 1 + delta_g, ... <= T_b."""
    states, length = np.asarray(demo.states), int(demo.length)
    goal = np.asarray(env.spec.goal[:2])
    return [round(float(np.linalg.norm(states[length - g, :2] - goal)), 4) for g in range(1, length + 1, delta_g)]


def main(argv: list[str]) -> dict:
    p = common.parser(__name__, __doc__)
    p.add_argument("--tasks", default="ReachWithObstacleV0,PushWithObstacleV0")
    p.add_argument("--paces", default=None, help="comma-separated paces for every task (default: PACES of its kind)")
    p.add_argument("--demos", type=int, default=60)
    p.add_argument("--noise", type=float, default=None, help="absolute noise at every pace (default: the share)")
    p.add_argument("--seed", type=int, default=0)
    a = p.parse_args(argv)
    if a.quick:
        a.tasks, a.paces, a.demos = "ReachWithObstacleV0", "1.0,0.5", 4
    import envs
    from envs import oracle, sampling

    tasks, given = a.tasks.split(","), a.paces and [float(x) for x in a.paces.split(",")]
    rec = common.Record(__name__, argv, {"tasks": tasks, "paces": given or PACES, "demos": a.demos, "noise": a.noise,
                                         "delta_g": DELTA_G, "seed": a.seed}, a.out)
    rows = []
    for task in tasks:
        env = envs.make(task)
        batch = jax.jit(jax.vmap(lambda k, n, s: oracle.demonstrate(env, env.sample_start(k), k, n, s),
                                 in_axes=(0, None, None)))
        anywhere = jax.jit(jax.vmap(lambda s, k, n, p: oracle.demonstrate(env, s, k, n, p), in_axes=(0, 0, None, None)))
        area_starts, _ = sampling.valid_uniform_starts(env, jax.random.PRNGKey(a.seed + 1), a.demos)
        centre = jax.jit(lambda k, n, s: oracle.demonstrate(env, env.start_line(jnp.zeros(())), k, n, s))
        keys = jax.random.split(jax.random.PRNGKey(a.seed), a.demos)
        for pace in given or PACES[type(env).__name__]:
            noise, _ = oracle.human_like(env, a.noise, pace)
            (t, demos) = common.timed(batch, keys, jnp.float32(noise), jnp.float32(pace), repeats=0)
            ok = np.asarray(demos.success)
            lengths = np.asarray(demos.length)[ok]
            area = anywhere(area_starts, keys, jnp.float32(noise), jnp.float32(pace))
            base = centre(jax.random.PRNGKey(a.seed), jnp.float32(noise), jnp.float32(pace))
            rows.append({
                "task": task, "pace": pace, "noise": round(noise, 4), "default": pace == oracle.human_like(env)[1],
                "success_rate": round(float(ok.mean()), 4),
                "area_success_rate": round(float(np.mean(np.asarray(area.success))), 4),
                "length_mean": round(float(lengths.mean()), 1) if ok.any() else None,
                "length_min": int(lengths.min()) if ok.any() else None,
                "length_max": int(lengths.max()) if ok.any() else None,
                "centre_demo_success": bool(base.success), "centre_demo_length": int(base.length),
                "centre_demo_stage_distances": _stage_distances(env, base) if bool(base.success) else None,
                "first_s": round(t["first_s"], 2),
            })
            rec.save({"rows": rows})
    return rec.save({"rows": rows})
