"""Physics settings against speed and fidelity: each ``envs.PHYSICS`` preset's cost per control step
and the scripted demonstrator's success under it.

    python -m bench physics                                  # all tasks, presets, batches 10,1024
    python -m bench physics --tasks PushWithObstacleV0 --batch-sizes 10,40 --starts 200

For each task and preset it times one jitted, vmapped oracle demonstration (a whole episode of
``horizon`` control steps, ``envs.oracle.demonstrate`` with the human-like noise and speed, so the
hand moves and pushes as in real roll-outs) per batch size, and reports ms per control step of
the batch. Fidelity, on ``--starts`` valid uniform starts: the oracle's success count and the
fastest the cube ever moved (Push; an unstable contact launches it at 2-6 m/s, the hand tops
out near 1 m/s). ``fast/default`` ratios are per batch size, from the same process.
"""

from __future__ import annotations

import jax
import numpy as np

import envs
from bench import common
from envs import oracle, sampling
from envs.push import PushWithObstacle

REPEATS = 3
CUBE_VELOCITY = slice(12, 15)  # Push observation: cube linear velocity


def bench_preset(name: str, physics: str, batch_sizes: list[int], n_starts: int, log=print) -> dict:
    env = envs.make(name, physics=physics)
    noise, speed = oracle.human_like(env)
    demos = jax.jit(jax.vmap(lambda s, k: oracle.demonstrate(env, s, k, noise, speed)))
    n = max(n_starts, *batch_sizes)
    starts, ok = sampling.valid_uniform_starts(env, jax.random.PRNGKey(11), n)
    keys = jax.random.split(jax.random.PRNGKey(12), n)
    timing = {}
    for b in batch_sizes:
        t, _ = common.timed(demos, starts[:b], keys[:b], repeats=REPEATS)
        timing[str(b)] = {"ms_per_control_step": 1e3 * t["best_s"] / env.spec.horizon, "compile_s": t["compile_s"]}
        log(f"[{name} {physics}] batch {b:>5}: {timing[str(b)]['ms_per_control_step']:.3f} ms per control step")
    tr = demos(starts[:n_starts], keys[:n_starts])
    fidelity = {"starts": n_starts, "valid_starts": int(ok[:n_starts].sum()),
                "oracle_successes": int(np.sum(tr.success))}
    if isinstance(env, PushWithObstacle):  # the cube is never launched
        valid = np.asarray(tr.valid, bool)
        v = np.linalg.norm(np.asarray(tr.obs[..., CUBE_VELOCITY]), axis=-1)
        fidelity["max_cube_speed"] = float(v[valid].max())
    log(f"[{name} {physics}] fidelity: {fidelity}")
    s = env.spec
    return {"settings": {"timestep": s.timestep, "substeps": s.substeps, "solver_iterations": s.solver_iterations,
                         "ls_iterations": s.ls_iterations},
            "timing": timing, "fidelity": fidelity}


def main(argv: list[str]) -> dict:
    p = common.parser(__name__, __doc__)
    p.add_argument("--tasks", default="all", help="'all' (the MJX tasks) or comma-separated task names")
    p.add_argument("--presets", default=",".join(envs.PHYSICS), help="comma-separated envs.PHYSICS names")
    p.add_argument("--batch-sizes", default="10,1024")
    p.add_argument("--starts", type=int, default=200, help="starts for the fidelity check")
    a = p.parse_args(argv)
    if a.quick:
        a.tasks, a.batch_sizes, a.starts = "ReachWithObstacleV0", "2", 4
    tasks = envs.mjx_names() if a.tasks == "all" else [t.strip() for t in a.tasks.split(",") if t.strip()]
    presets = [x.strip() for x in a.presets.split(",") if x.strip()]
    for t in tasks:
        for x in presets:
            envs.spec(t, physics=x)  # clear errors for bad names, before any compile
    batches = [int(b) for b in a.batch_sizes.split(",")]
    rec = common.Record(__name__, argv, {"tasks": tasks, "presets": presets, "batch_sizes": batches,
                                         "starts": a.starts, "repeats": REPEATS}, a.out)
    results = {"tasks": {}}
    for t in tasks:
        row = results["tasks"][t] = {}
        for x in presets:
            row[x] = bench_preset(t, x, batches, a.starts, log=lambda s: print(s, flush=True))
            rec.save(results)
        if "default" in row:
            for x in presets:
                row[x]["speedup_vs_default"] = {b: row["default"]["timing"][b]["ms_per_control_step"]
                                                / row[x]["timing"][b]["ms_per_control_step"] for b in row[x]["timing"]}
        rec.save(results)
    print(f"{'task':<22}{'preset':<10}" + "".join(f"{'ms@' + str(b):>10}" for b in batches)
          + f"{'oracle ok':>11}{'cube m/s':>10}")
    for t, row in results["tasks"].items():
        for x, r in row.items():
            f = r["fidelity"]
            print(f"{t:<22}{x:<10}" + "".join(f"{r['timing'][str(b)]['ms_per_control_step']:>10.3f}" for b in batches)
                  + f"{f['oracle_successes']:>6}/{f['starts']:<4}{f.get('max_cube_speed', float('nan')):>10.2f}")
    print(f"wrote {rec.path}")
    return rec.data
