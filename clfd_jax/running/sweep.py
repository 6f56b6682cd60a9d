"""A sweep: every point of a grid (``clfd_jax.core.grid``) as one vmapped, compiled program.

    python train.py sweep --grid configs/sweeps/reach_v0_w_delta_g.yaml
    python train.py --resume runs/<sweep>          # continues an interrupted sweep
    python train.py sweep --grid G --coordinator host-a:9876 --num-processes 2 --process-id 0   # (and 1 on host-b)

One ``Trainer`` for the grid; each point's hparams and initial state (the run ``train.py`` would do
with its config) stacked along a run axis, split over the devices by ``shard_map`` with no
communication; batches sized by XLA's ``memory_analysis``; segments of ``--segment-points``
evaluation points, each checkpointed (docs/ARCHITECTURE.md, "A sweep in detail"). Outputs in
``runs/<sweep>/``: ``sweep.yaml``, ``points.jsonl``, ``table.csv`` / ``table.md``, ``<knob>.png``
per swept knob, ``curves.png``, ``summary.json``.
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
import os
import pathlib
import time

import jax
import jax.numpy as jnp
import numpy as np
import yaml
from jax.sharding import Mesh, NamedSharding
from jax.sharding import PartitionSpec as P

from clfd_jax import methods
from clfd_jax.analysis import stats, sweep_report
from clfd_jax.core.grid import Grid, GridError
from clfd_jax.core.trainer import Trainer
from clfd_jax.core.whole_run import WholeRun, dedupe_evaluations, eval_points
from clfd_jax.methods.base import answered_on_host
from clfd_jax.running import compile_cache, distributed, runner
from clfd_jax.running.checkpoint import RunCheckpoints
from clfd_jax.running.metrics_log import to_python
from clfd_jax.schema import config_to_dict

MEMORY_FRACTION = 0.6  # of a device's memory a batch may plan to use (XLA needs headroom)


def stack(trees: list):
    return jax.tree.map(lambda *xs: jnp.stack(xs), *trees)


def tree_bytes(tree) -> int:
    return sum(int(np.prod(x.shape)) * x.dtype.itemsize for x in jax.tree.leaves(tree))


def device_memory(device) -> int:
    """Bytes a device can hold: the allocator's limit on GPU, this host's RAM split over the
    host's CPU devices otherwise."""
    stats = device.memory_stats() if hasattr(device, "memory_stats") else None
    if stats and "bytes_limit" in stats:
        return int(stats["bytes_limit"])
    ram = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    return ram // max(len(jax.local_devices(backend=device.platform)), 1)


def mesh_devices(n_devices: int | None = None) -> tuple[int, list]:
    """The sweep's devices: the first ``n_devices`` of each process (default: as many as the
    process with the fewest has), listed process by process, so that a process's devices hold a
    block of whole runs; returns that count per process and the list."""
    by_process: dict[int, list] = {}
    for d in jax.devices():
        by_process.setdefault(d.process_index, []).append(d)
    for ds in by_process.values():
        ds.sort(key=lambda d: d.id)
    local = by_process[jax.process_index()]
    n = n_devices or min(len(ds) for ds in by_process.values())
    if not 1 <= n <= len(local):
        raise GridError(f"--devices {n_devices}: this host has {len(local)} ({local[0].platform})")
    short = {p: len(ds) for p, ds in sorted(by_process.items()) if len(ds) < n}
    if short:
        raise GridError(f"--devices {n}: " + ", ".join(f"process {p} has {c}" for p, c in short.items())
                        + "; give every process as many devices, or sweep with fewer (--devices)")
    return n, [d for p in sorted(by_process) for d in by_process[p][:n]]


class Sweep:
    def __init__(self, grid: Grid, n_devices: int | None = None, segment_points: int | None = None,
                 max_batch: int | None = None):
        self.grid = grid
        self.cfg = grid.static_config()
        self.trainer = Trainer(self.cfg)
        if answered_on_host(self.trainer.method):
            raise GridError("a sweep runs without pauses, so its queries cannot go to a person (demonstrator=human); "
                            "sweep with demonstrator=pool or oracle, or run human sessions with train.py one by one")
        self.whole = WholeRun(self.trainer)
        self.points = grid.points()
        self.point_cfgs = grid.configs
        self._check_knobs_matter()
        self.process, self.n_processes = jax.process_index(), jax.process_count()
        self.n_local, self.devices = mesh_devices(n_devices)
        self.local_devices = [d for d in self.devices if d.process_index == self.process]
        self.mesh = Mesh(np.array(self.devices), ("runs",))
        R = self.cfg.run
        self.targets = eval_points(R.total_env_steps, R.eval_every)
        n_points = len(self.targets)
        self.segment_points = min(segment_points or max(1, math.ceil(n_points / 10)), n_points)
        self.n_segments = math.ceil(n_points / self.segment_points)
        pad = self.n_segments * self.segment_points - n_points  # repeat the last point: no iteration, same evaluation
        self.padded_targets = np.concatenate([self.targets, np.full(pad, self.targets[-1], np.int32)])
        self.max_batch = max_batch
        self._compiled = self._plan = None
        self._init_cache: dict[int, object] = {}

    def _check_knobs_matter(self) -> None:
        """A swept key whose values give identical traced hyperparameters has no effect here."""
        for key, values in self.grid.axes:
            if key == "run.seed" or len(values) < 2:
                continue
            first = {k: v[0] for k, v in self.grid.axes}
            hps = [jax.tree.leaves(self.trainer.hparams_for(self.point_cfgs[self.points.index({**first, key: v})]))
                   for v in values[:2]]
            if all(np.array_equal(a, b) for a, b in zip(*hps)):
                raise GridError(
                    f"grid key {key!r} does not change any traced hyperparameter of method {self.cfg.method.name!r}; "
                    f"its points would be copies of each other; drop it from the grid"
                )

    # ------------------------------------------------------------------ pieces
    def initial_state(self, cfg):
        """A point's initial state; points that share a seed share it, unless the learner has an
        offline phase, which the point's traced learner knobs change too."""
        key = cfg.run.seed
        if self.trainer.learner.offline_updates:
            key = (key, *(np.asarray(x).tobytes() for x in jax.tree.leaves(self.trainer.hparams_for(cfg).learner)))
        if key not in self._init_cache:
            self._init_cache[key] = runner.initial_state(self.trainer, cfg)
        return self._init_cache[key]

    def my_rows(self, batch: int) -> slice:
        """The rows of a batch that this process's devices hold: whole runs, a block of them (the
        mesh lists the devices process by process)."""
        per_process = batch // len(self.devices) * self.n_local
        return slice(self.process * per_process, (self.process + 1) * per_process)

    def put(self, tree, batch: int):
        """This process's rows (``my_rows``) of a batch as global arrays over the mesh."""
        sharding = NamedSharding(self.mesh, P("runs"))
        if self.n_processes == 1:
            return jax.device_put(tree, sharding)
        first = self.my_rows(batch).start

        def leaf(x):
            x = np.asarray(x)  # sliced on the host: slicing a device array compiles a program per shape

            def rows(index):
                s = index[0]
                return x[(s.start or 0) - first:(batch if s.stop is None else s.stop) - first]
            return jax.make_array_from_callback((batch, *x.shape[1:]), sharding, rows)
        return jax.tree.map(leaf, tree)

    def batch_inputs(self, indices: list[int]):
        """A batch's initial states and hyperparameters; each process builds only its own runs'."""
        mine = indices[self.my_rows(len(indices))]
        state = stack([self.initial_state(self.point_cfgs[i]) for i in mine])
        return self.put(state, len(indices)), self.batch_hparams(indices)

    def batch_hparams(self, indices: list[int]):
        mine = indices[self.my_rows(len(indices))]
        return self.put(stack([self.trainer.hparams_for(self.point_cfgs[i]) for i in mine]), len(indices))

    @functools.cached_property
    def run_template(self):
        """The shapes of one run's state (every point's are the same: one program)."""
        return runner.state_template(self.trainer, self.point_cfgs[0])

    def batch_template(self, indices: list[int]):
        """The shapes of ``batch_inputs``' states, for a checkpoint to restore into (nothing runs)."""
        shard = NamedSharding(self.mesh, P("runs"))
        return jax.tree.map(lambda x: jax.ShapeDtypeStruct((len(indices), *x.shape), x.dtype, sharding=shard),
                            self.run_template)

    def program(self):
        """jit(shard_map(vmap(segment))): every device runs its own runs' segment."""
        segment = jax.vmap(self.whole.segment, in_axes=(0, 0, None))
        sharded = jax.shard_map(segment, mesh=self.mesh, in_specs=(P("runs"), P("runs"), P()),
                                out_specs=(P("runs"), P("runs")), check_vma=False)
        return jax.jit(sharded, donate_argnums=0)

    def batch_indices(self, batch: int, b: int) -> list[int]:
        """Point indices of batch ``b`` (the last one padded with copies of its last point)."""
        idx = list(range(b * batch, min((b + 1) * batch, len(self.points))))
        return idx + [idx[-1]] * (batch - len(idx))

    def plan(self, log=print) -> dict:
        """Compiles the program for the largest batch that fits the device memory and says how
        the sweep will split; returns the plan (also written to summary.json). Done once: a
        sweep planned ahead (e.g. in a thread while another runs) is not compiled again."""
        if self._plan is not None:
            return self._plan
        log(compile_cache.compiling_note(f"sweep {self.grid.name}: one program for its "
                                         f"{len(self.points)} runs"))
        n_dev = len(self.devices)
        per_run_state = tree_bytes(self.run_template)
        limit = int(device_memory(self.local_devices[0]) * MEMORY_FRACTION)  # per device, as XLA reports use
        n = len(self.points)
        batch = math.ceil(min(n, self.max_batch or n) / n_dev) * n_dev
        self._check_every_process_has_runs(batch)
        # state in and out, plus the program's temporaries: start from the state alone, then ask XLA.
        batch = min(batch, max(1, limit // (3 * per_run_state)) * n_dev)
        targets = jnp.asarray(self.padded_targets[: self.segment_points])

        def compile_for(batch):
            indices = self.batch_indices(batch, 0)
            state, hp = self.batch_template(indices), self.batch_hparams(indices)  # shapes: nothing runs yet
            t = time.perf_counter()
            lowered = self.program().lower(state, hp, targets)
            compiled = lowered.compile()
            mem = compiled.memory_analysis()
            used = (mem.argument_size_in_bytes + mem.output_size_in_bytes + mem.temp_size_in_bytes
                    - mem.alias_size_in_bytes) if mem is not None else 3 * per_run_state * batch // n_dev
            return lowered, compiled, time.perf_counter() - t, used

        while True:
            lowered, compiled, compile_s, used = compile_for(batch)
            if used <= limit or batch == n_dev:
                break
            batch = max(n_dev, int(batch * limit / used) // n_dev * n_dev)
        agreed = min(int(b) for b in distributed.exchange("plan", str(batch)))  # the same program on every process
        if agreed != batch:
            batch = agreed
            lowered, compiled, compile_s, used = compile_for(batch)
        self._compiled = compiled
        self.row_shapes = lowered.out_info[1]  # [batch, segment_points, ...] per recorded quantity
        n_batches = math.ceil(n / batch)
        plan = {
            "runs": n, "processes": self.n_processes, "devices": n_dev, "device": self.devices[0].device_kind,
            "batch": batch, "batches": n_batches,
            "per_run_state_mb": round(per_run_state / 2**20, 2), "program_mb": round(used / 2**20, 1),
            "memory_limit_mb": round(limit / 2**20), "segment_points": self.segment_points,
            "segments": self.n_segments, "compile_s": round(compile_s, 1),
        }
        where = f"{n_dev} x {plan['device']}" if self.n_processes == 1 else \
            f"{self.n_processes} processes x {self.n_local} x {plan['device']}"
        padded = n_batches * batch - n
        log(f"sweep {self.grid.name}: {n} runs on {where}; state {plan['per_run_state_mb']} MB/run; "
            f"program for {batch} runs needs {plan['program_mb']} MB per device of {plan['memory_limit_mb']} MB "
            f"planned -> {n_batches} batch(es) of {batch}; {self.n_segments} segment(s) of {self.segment_points} "
            "evaluation points; "
            f"compiled in {compile_s:.1f} s"
            + (f"; {padded} padding copies of the last run fill the last batch (dropped)" if padded else ""))
        self._plan = plan
        return plan

    def _check_every_process_has_runs(self, batch: int) -> None:
        """Runs are dealt out in blocks per process; a grid too small for the processes would give
        the last one nothing but padding copies: refused, with the numbers."""
        if self.n_processes == 1:
            return
        n, per_process = len(self.points), self.my_rows(batch).stop - self.my_rows(batch).start
        if n <= (self.n_processes - 1) * per_process:
            most = math.ceil(n / per_process)
            raise GridError(
                f"the grid has {n} runs; over {self.n_processes} processes x {self.n_local} devices they go "
                f"{batch // len(self.devices)} per device, {per_process} per process, "
                f"so process {self.n_processes - 1} would run only padding copies: run it on at most {most} "
                f"processes, or fewer devices per process (--devices), or sweep more runs")

    def gather(self, rows):
        """A segment's rows, whole, on every process (process 0 writes them; every process saves them)."""
        return distributed.allgather(rows, self.mesh)

    def run_segment(self, state, hp, s: int):
        targets = jnp.asarray(self.padded_targets[s * self.segment_points:(s + 1) * self.segment_points])
        return self._compiled(state, hp, targets)


# ---------------------------------------------------------------------------- the host loop
def _rows_template(sweep: Sweep, batch: int) -> dict[str, np.ndarray]:
    """Zero rows [runs, padded points] for every recorded quantity (fixed shape: a checkpoint template)."""
    n_pts, n_runs = len(sweep.padded_targets), math.ceil(len(sweep.points) / batch) * batch
    return {k: np.zeros((n_runs, n_pts, *v.shape[2:]), v.dtype) for k, v in sweep.row_shapes.items()}


def _point_name(point: dict) -> str:
    return ",".join(f"{k.split('.')[-1]}={v}" for k, v in point.items())


def _diverged_at(mine: dict[str, np.ndarray]) -> int | None:
    """The env step of a run's first evaluation after losses that were NaN/inf, or None.

    A run whose losses became NaN/inf keeps running in its batch (it cannot stop alone): it is
    flagged so that a diverged seed never reads as a method that failed to learn. Read from the
    exact ``first_nonfinite_update`` (``runner.diverged``); ``mine`` are the run's deduplicated rows
    (``dedupe_evaluations``): the row at step 0 precedes any iteration and holds no update."""
    bad = np.flatnonzero(runner.diverged(mine["iter/first_nonfinite_update"]) & (mine["env_steps"] > 0))
    return int(mine["env_steps"][bad[0]]) if bad.size else None


def _point_records(sweep: Sweep, rows: dict[str, np.ndarray]) -> list[dict]:
    n_points = len(sweep.targets)
    out = []
    for i, point in enumerate(sweep.points):
        mine = dedupe_evaluations({k: v[i, :n_points] for k, v in rows.items()})
        steps, succ = mine["env_steps"].tolist(), mine["success_rate"].astype(float).tolist()
        last = {k.removeprefix("iter/"): to_python(v[-1]) for k, v in mine.items()
                if k.startswith("iter/")}  # NaN: null
        out.append({
            "name": _point_name(point), **point,
            "final_success": succ[-1], "best_success": max(succ),
            "convergence_step": stats.convergence_step(steps, succ), "env_steps": steps[-1],
            "diverged_at_step": _diverged_at(mine), "env_steps_curve": steps, "success_curve": succ,
            "eval_length_curve": mine["eval_length"].astype(float).tolist(), "last_iteration": last,
            **({"curriculum_eval_steps_curve": mine["iter/curriculum_eval_steps"].tolist()}  # clfd: see CLfDState
               if "iter/curriculum_eval_steps" in mine else {}),
        })
    return out


def _started_as(settings: dict) -> str:
    p, d = settings.get("processes", 1), settings.get("devices")
    return f"{p} process{'es' if p > 1 else ''} x {d} device{'s' if d != 1 else ''} each"


def _check_same_everywhere(sweep: Sweep, record: dict, out: pathlib.Path, resume: bool) -> None:
    """Every process must run the same sweep: each one's resolved grid, config and settings (a hash
    of them, then what differs) against process 0's, before anything runs or is written."""
    mine = json.dumps({"record": record, "out": str(out), "resume": resume}, sort_keys=True, default=str)
    texts = distributed.exchange("sweep", mine)
    first = json.loads(texts[0])
    for p, text in enumerate(texts):
        if text == texts[0]:
            continue
        other = json.loads(text)
        a, b = first["record"], other["record"]
        changes = [f"grid {k}: {a['grid'][k]!r} -> {v!r}" for k, v in b["grid"].items()
                   if k != "overrides" and a["grid"].get(k) != v]
        added = [o for o in b["grid"]["overrides"] if o not in a["grid"]["overrides"]]
        missing = [o for o in a["grid"]["overrides"] if o not in b["grid"]["overrides"]]
        changes += ([f"overrides it adds: {' '.join(added)}"] if added else []) + (
            [f"overrides it lacks: {' '.join(missing)}"] if missing else [])
        changes += runner.config_changes(a["static_config"], b["static_config"])
        changes += [f"{k}: {a['settings'].get(k)!r} -> {v!r}" for k, v in b["settings"].items()
                    if a["settings"].get(k) != v]
        changes += [f"{k}: {first[k]!r} -> {other[k]!r}" for k in ("out", "resume") if first[k] != other[k]]
        digest = [hashlib.sha256(t.encode()).hexdigest()[:12] for t in (texts[0], text)]
        raise GridError(f"process {p} was started with another sweep than process 0 (hash {digest[1]} against "
                        f"{digest[0]}: {'; '.join(changes) or 'see the command lines'}); start every process with the "
                        f"same grid, config, overrides and flags (only the process id differs)")


def run_sweep(grid: Grid, out_root: pathlib.Path | None = None, n_devices: int | None = None,
              segment_points: int | None = None, max_batch: int | None = None, progress: bool = True,
              resume: bool = False, prepared: Sweep | None = None) -> dict:
    """Runs (or continues) a sweep; returns its summary (also in ``<out>/summary.json``).
    ``prepared``: this grid's ``Sweep``, already built (and maybe planned) by the caller.

    In several processes (``distributed.initialize`` first) every process calls this with the
    same arguments: each runs its own block of runs, process 0 writes the sweep's files, and every
    process writes its shards of each checkpoint."""
    out = pathlib.Path(out_root or (prepared.cfg if prepared else grid.static_config()).run.out_dir) / grid.name
    saved = yaml.safe_load((out / "sweep.yaml").read_text()) if resume and (out / "sweep.yaml").is_file() else None
    if saved is not None and n_devices is None and prepared is None:  # resume on the devices it was started with
        n_devices = saved["settings"].get("devices")
        if n_devices is not None:
            n_devices = min(n_devices, len(jax.local_devices()))
    sweep = prepared or Sweep(grid, n_devices, segment_points, max_batch)
    record = {"grid": grid.to_dict(), "static_config": config_to_dict(sweep.cfg),
              "settings": {"segment_points": sweep.segment_points, "max_batch": sweep.max_batch,
                           "processes": sweep.n_processes, "devices": sweep.n_local}}
    _check_same_everywhere(sweep, record, out, resume)
    record = _check_start(sweep, out, record, saved, resume)
    if sweep.process == 0:
        out.mkdir(parents=True, exist_ok=True)
        (out / "sweep.yaml").write_text(yaml.safe_dump(record, sort_keys=False))
    loop = SweepLoop(sweep, out, progress, resume)
    try:
        loop.run()
    except KeyboardInterrupt:
        runner.say(f"{distributed.label()}interrupted; the sweep continues from its last finished segment with "
                   f"`python train.py --resume {out}`" + (" (every process, with the flags it was started with)"
                                                         if sweep.n_processes > 1 else ""))
        raise
    finally:
        loop.close()
    summary = {"sweep": grid.name, "out_dir": str(out), "wall_s": round(loop.wall_s(), 1), "plan": loop.plan,
               "backend": jax.default_backend()}
    if sweep.process == 0:
        sweep_report.write_all(out, grid, _point_records(sweep, loop.rows), summary)
    distributed.sync("the sweep's report", patient=True)  # then every process returns what process 0 wrote
    return summary if sweep.process == 0 else json.loads((out / "summary.json").read_text())


def _check_start(sweep: Sweep, out: pathlib.Path, record: dict, saved: dict | None, resume: bool) -> dict:
    """The start-up checks, which end on every process or none: a resume against the ``saved``
    sweep.yaml (the same grid, config, process and device counts), a fresh start in a folder
    without checkpoints. Returns the record to write (a resume keeps the settings it began with)."""
    error = None
    try:
        if resume:
            if saved is None:
                raise runner.ResumeError(f"no sweep.yaml in {out} to resume" + (
                    " (on this process's host: the sweep folder must be on a filesystem every process sees)"
                    if sweep.n_processes > 1 else ""))
            changes = (["grid"] if saved["grid"] != record["grid"] else []) + runner.config_changes(
                saved["static_config"], record["static_config"], methods.config_keys(sweep.cfg))
            if changes:
                raise runner.ResumeError(f"refusing to resume {out}: its sweep.yaml differs from the sweep asked for "
                                         f"({'; '.join(changes)}); rerun with the settings it was started with")
            was, now = saved["settings"], record["settings"]
            if "devices" in was and (was.get("processes", 1), was["devices"]) != (now["processes"], now["devices"]):
                raise runner.ResumeError(
                    f"{out} was started as {_started_as(was)}; this resume runs {_started_as(now)}: resume it with "
                    f"{was.get('processes', 1)} process(es) (--num-processes) of {was['devices']} device(s) each "
                    f"(--devices {was['devices']}), so that every run continues on the program it began with")
            record = {**record, "settings": {**now, **was}}
        elif runner.has_checkpoint(out):
            raise runner.ResumeError(f"{out} already holds a sweep with checkpoints; continue it with "
                                     f"`python train.py --resume {out}`, or give the grid another `name:`")
    except runner.ResumeError as e:
        error = e
    distributed.agree("the start of the sweep", error)
    return record


class SweepLoop:
    """A sweep's host loop: the memory plan, its batches, each in segments, the rows so far (a
    checkpoint after every segment holds them with the batch's state), the progress bar."""

    def __init__(self, sweep: Sweep, out: pathlib.Path, progress: bool, resume: bool):
        from tqdm.auto import tqdm

        self.sweep, self.out, self.progress, self.primary = sweep, out, progress, sweep.process == 0
        self.plan = sweep.plan(log=self.say)
        self.batch = self.plan["batch"]
        self.rows = _rows_template(sweep, self.batch)
        self.ckpts = RunCheckpoints(out)
        self.b0, self.s0, wall0, self.restored = 0, 0, 0.0, None
        if resume and self.ckpts.manager.latest_step() is not None:
            wall0 = self._restore()
        self.t0 = time.perf_counter() - wall0
        self.bar = tqdm(total=self.plan["batches"] * sweep.n_segments, initial=self.b0 * sweep.n_segments + self.s0,
                        unit="segment", disable=not (progress and self.primary), dynamic_ncols=True)

    def say(self, message: str) -> None:
        if self.primary:
            from tqdm.auto import tqdm

            tqdm.write(message) if self.progress else print(message, flush=True)

    def wall_s(self) -> float:
        return time.perf_counter() - self.t0

    def _restore(self) -> float:
        """The newest checkpoint (every process's, or none), run in batches of this plan's size;
        returns its wall time."""
        template = {"state": self.sweep.batch_template(self.sweep.batch_indices(self.batch, 0)), "rows": self.rows}
        error = None
        try:
            restored, meta = self.ckpts.latest(template)
            if meta["batch_size"] != self.batch:
                raise runner.ResumeError(f"{self.out} was run in batches of {meta['batch_size']}, this machine plans "
                                         f"{self.batch}; resume with --max-batch {meta['batch_size']} (or start the "
                                         f"sweep anew)")
        except runner.ResumeError as e:
            error = e
        distributed.agree("the checkpoint restore", error)
        self.b0, self.s0, self.restored = meta["batch"], meta["segment"], restored
        self.rows = {k: np.asarray(v) for k, v in restored["rows"].items()}
        return meta["wall_s"]

    def run(self) -> None:
        """Every batch from the checkpoint's on; after each, process 0 writes the points so far."""
        sweep = self.sweep
        for b in range(self.b0, self.plan["batches"]):
            first = self.s0 if b == self.b0 else 0
            state, hp = self._inputs(b, first)
            for s in range(first, sweep.n_segments):
                # the batch's first segment also waits for every process's initial states (demo pools,
                # offline phases: compiles of their own)
                state = self._segment(state, hp, b, s, patient=s == first)
            if self.primary:
                done = min((b + 1) * self.batch, len(sweep.points))
                sweep_report.write_points(self.out, _point_records(sweep, self.rows)[:done])

    def _inputs(self, b: int, first: int):
        """Batch ``b``'s states and hyperparameters; a batch resumed mid-way (``first`` segment > 0)
        takes its states from the checkpoint (no offline phase reruns)."""
        indices = self.sweep.batch_indices(self.batch, b)
        if first == 0:
            return self.sweep.batch_inputs(indices)
        state = self.restored["state"]
        if self.sweep.n_processes == 1:
            state = jax.device_put(state, NamedSharding(self.sweep.mesh, P("runs")))
        return state, self.sweep.batch_hparams(indices)

    def _segment(self, state, hp, b: int, s: int, patient: bool):
        """Segment ``s`` of batch ``b``: its rows into the table (gathered from every process), the
        bar and the segment's line, a checkpoint."""
        sweep, batch, S = self.sweep, self.batch, self.sweep.segment_points
        state, seg_rows = sweep.run_segment(state, hp, s)
        if sweep.n_processes > 1:  # the barrier comes after this process's runs finished the segment,
            jax.block_until_ready(seg_rows)  # so it names a process that died while computing it too
        distributed.sync(f"segment {s + 1} of batch {b + 1}", patient=patient)
        seg_rows = sweep.gather(seg_rows)
        for k, v in seg_rows.items():
            self.rows[k][b * batch:(b + 1) * batch, s * S:(s + 1) * S] = v
        self.bar.update(1)
        self._show(seg_rows, b, s)
        meta = {"batch": b, "segment": s + 1, "batch_size": batch, "wall_s": self.wall_s()}
        if s + 1 == sweep.n_segments:  # batch done: the next one starts from its initial state
            meta.update(batch=b + 1, segment=0)
        self.ckpts.save(b * sweep.n_segments + s + 1, {"state": state, "rows": self.rows}, meta)
        return state

    def _show(self, seg_rows: dict, b: int, s: int) -> None:
        """The bar's status after a segment; a line per segment for logs (no bar, or not process 0)."""
        sweep, batch = self.sweep, self.batch
        # process 0: the whole batch; another process (a line per segment): its own runs
        view = slice(None) if self.primary else sweep.my_rows(batch)
        status = dict(batch=f"{b + 1}/{self.plan['batches']}", steps=int(seg_rows["env_steps"][view, -1].min()),
                      success=f"{float(np.mean(seg_rows['success_rate'][view, -1])):.2f}")
        so_far = slice(b * batch, (b + 1) * batch), slice(0, (s + 1) * sweep.segment_points)
        diverged = sum(_diverged_at(dedupe_evaluations({k: v[so_far][j] for k, v in self.rows.items()})) is not None
                       for j in range(batch)[view])
        if diverged:
            status["diverged"] = diverged
        self.bar.set_postfix(status, refresh=False)
        if not self.progress or not self.primary:
            mine = "" if self.primary else f"its runs {view.start}-{view.stop - 1} of the batch: "
            print(f"{distributed.label()}segment {s + 1}/{sweep.n_segments} {mine}"
                  + " ".join(f"{k}={v}" for k, v in status.items()), f"wall={self.wall_s():.0f}s", flush=True)

    def close(self) -> None:
        self.bar.close()
        self.ckpts.close()


def resume_sweep(run_dir: pathlib.Path, progress: bool = True, n_devices: int | None = None) -> dict:
    """Continues the sweep in ``run_dir`` as it was started (its grid, settings and, in several
    processes, every process again with its flags: the same process and device counts)."""
    error = saved = None
    try:
        saved = yaml.safe_load((run_dir / "sweep.yaml").read_text())
    except OSError as e:
        error = runner.ResumeError(f"no sweep to resume in {run_dir} ({e.strerror} : sweep.yaml)" + (
            "; the sweep folder must be on a filesystem every process sees" if distributed.process_count() > 1 else ""))
    distributed.agree("reading sweep.yaml", error)
    grid = Grid.from_dict(saved["grid"])
    s = saved["settings"]
    return run_sweep(grid, run_dir.parent, n_devices, s["segment_points"], s["max_batch"], progress, resume=True)


__all__ = ["Sweep", "run_sweep", "resume_sweep", "GridError"]
