"""The user-study protocol (paper Sec. IV-B): one participant's session, phase by phase.

    python -m clfd_jax.study.session run --participant P07 --group clfd --out study/P07
    python -m clfd_jax.study.session train study/P07 --env-steps 200000     # the per-phase policies

``run`` serves the teacher page (see ``clfd_jax.human.teleop``; localhost unless ``--host``)
and goes through

0. familiarisation: demos from random rho_0 starts until 5 succeed in a row or 5 minutes pass;
1. pre-guidance: 10 free demos on PushWithObstacleV0 (the person picks cube and hand), then an
   open question on how the starts were chosen;
2. guided: training with the group's method (``clfd`` or ``early``) and ``demonstrator=human``
   on PushWithObstacleV0 until 10 queried demos are in; then NASA-TLX (6 scales, 0-20) and an
   open question on the robot's query strategy;
3. post-guidance: 10 free demos on PushWithObstacleV0 and an open question;
4. transfer: 10 free demos on PushWithObstacleV1.

and then (unless ``--no-train``) ``train``: the paper's per-phase policies. Phases 1, 3, 4: the
group's method is trained with the phase's demos fed to it in order during its queries
(``live.ReplayTeacher``); ``--phase-learner awac`` trains AWAC on them offline instead. Phase 2:
its run resumes from the checkpoint taken after the 10th demo and trains on without further
queries. Each policy's final success rate (the evaluation protocol) goes to ``results.json``.

Everything lands in the session folder (``docs/HUMAN_STUDY.md`` has the layout): demos in the
demo-pool format, per-attempt timings and failures, questionnaire answers, the phase-2 run
(with its ``human_queries.jsonl``), the policies. A finished phase is never redone: run the
same command again after an interruption and the session goes on where it stopped (phase 2
resumes from its last checkpoint with every finished demo kept).
"""

from __future__ import annotations

import argparse
import datetime
import json
import pathlib
import sys
import time
from typing import Any, Callable

import numpy as np

GROUPS = ("clfd", "early")
TASKS = {1: "PushWithObstacleV0", 2: "PushWithObstacleV0", 3: "PushWithObstacleV0", 4: "PushWithObstacleV1"}
# A shorter pilot (and the tests): the same protocol on the Reach tasks.
PILOT_TASKS = {1: "ReachWithObstacleV0", 2: "ReachWithObstacleV0", 3: "ReachWithObstacleV0", 4: "ReachWithObstacleV1"}
TLX = (
    ("mental", "Mental demand: how mentally demanding was the task?", "very low", "very high"),
    ("physical", "Physical demand: how physically demanding was the task?", "very low", "very high"),
    ("temporal", "Temporal demand: how hurried or rushed was the pace of the task?", "very low", "very high"),
    ("performance", "Performance: how successful were you in accomplishing what you were asked to do?",
     "perfect", "failure"),
    ("effort", "Effort: how hard did you have to work to accomplish your level of performance?",
     "very low", "very high"),
    ("frustration", "Frustration: how insecure, discouraged, irritated, stressed and annoyed were you?",
     "very low", "very high"),
)
TLX_RANGE = (0, 20)  # the 21 gradations of the raw TLX scales


def form(phase: int) -> dict[str, Any]:
    """The questionnaire after a phase (phase 4 has none in the paper)."""
    if phase == 2:
        qs = [{"id": f"tlx_{k}", "kind": "scale", "text": t, "range": list(TLX_RANGE), "low": lo, "high": hi}
              for k, t, lo, hi in TLX]
        qs.append({"id": "strategy", "kind": "text",
                   "text": "How do you think the robot chose the starting positions it asked you for?"})
        return {"id": "phase2", "title": "Phase 2: workload (NASA-TLX) and the robot's strategy", "questions": qs}
    text = {1: "Which strategy did you use to choose the starting positions?",
            3: "Which strategy did you use to choose the starting positions this time?"}[phase]
    return {"id": f"phase{phase}", "title": f"Phase {phase}: your strategy",
            "questions": [{"id": "strategy", "kind": "text", "text": text}]}


class Session:
    """A participant's session folder: ``session.json`` + one folder per phase."""

    def __init__(self, root: str | pathlib.Path):
        self.root = pathlib.Path(root)
        self.meta_path = self.root / "session.json"

    def meta(self) -> dict[str, Any]:
        if not self.meta_path.exists():
            raise FileNotFoundError(f"{self.root} is not a session folder (no session.json); start one with `python "
                                    f"-m clfd_jax.study.session run --participant ID --group clfd --out {self.root}`")
        return json.loads(self.meta_path.read_text())

    def create(self, participant: str, group: str, n: int, overrides: list[str],
               tasks: dict[int, str] | None = None) -> dict[str, Any]:
        """A new session (or the existing one, if it is the same participant); ``tasks``: the
        task of each phase (default: the paper's, ``TASKS``; e.g. Reach tasks for a pilot)."""
        if group not in GROUPS:
            raise ValueError(f"group must be one of {GROUPS}, got {group!r}")
        if self.meta_path.exists():
            meta = self.meta()
            if (meta["participant"], meta["group"], meta["demos_per_phase"]) != (participant, group, n):
                raise ValueError(f"{self.root} holds participant {meta['participant']!r} (group {meta['group']}, "
                                 f"{meta['demos_per_phase']} demos per phase); use another --out")
            return meta
        self.root.mkdir(parents=True, exist_ok=True)
        meta = {"participant": participant, "group": group, "demos_per_phase": n, "overrides": overrides,
                "tasks": {str(k): v for k, v in (tasks or TASKS).items()},
                "created": datetime.datetime.now().isoformat(),
                "done": []}
        self.meta_path.write_text(json.dumps(meta, indent=2))
        return meta

    def mark(self, step: str) -> None:
        meta = self.meta()
        if step not in meta["done"]:
            meta["done"].append(step)
        self.meta_path.write_text(json.dumps(meta, indent=2))

    def done(self, step: str) -> bool:
        return step in self.meta()["done"]

    def phase(self, k: int) -> pathlib.Path:
        d = self.root / f"phase{k}"
        d.mkdir(parents=True, exist_ok=True)
        return d


def _answer(teacher, session: Session, phase: int) -> None:
    answers = teacher.ask(form(phase))
    (session.phase(phase) / "questionnaire.json").write_text(json.dumps(answers, indent=2))


def familiarise(teacher, env, out: pathlib.Path, streak: int = 5, limit_s: float = 300.0, seed: int = 0) -> dict:
    """Demos from random rho_0 starts (one attempt each) until ``streak`` succeed in a row or ``limit_s``."""
    rng, t0, row, run = np.random.default_rng(seed), time.monotonic(), 0, 0
    keep, teacher.max_attempts = teacher.max_attempts, 1
    try:
        while run < streak and time.monotonic() - t0 < limit_s:
            y = rng.uniform(-env.spec.start_half_width, env.spec.start_half_width)
            start = np.asarray(env.start_line(np.float32(y)))
            res = teacher.demonstrate(start, label=f"practice: {run} of {streak} in a row")
            run = run + 1 if res.success else 0
            row += 1
            with open(out, "a") as f:
                f.write(json.dumps({"try": row, **res.log_row()}) + "\n")
    finally:
        teacher.max_attempts = keep
    return {"tries": row, "passed": run >= streak, "seconds": round(time.monotonic() - t0, 1)}


def phase_config(group: str, task: str, overrides: list[str], extra: list[str]):
    """The session's overrides serve every phase's method, each reading what applies to it."""
    from clfd_jax.config import load_config, paper_setting

    return load_config(None, [*paper_setting(task, group), *overrides, *extra], unread="ignore")


def run_session(session: Session, teacher_for: Callable[[Any], Any], log: Callable[[str], None] = print,
                phases=(0, 1, 2, 3, 4), familiarise_s: float = 300.0) -> None:
    """Goes through the phases not done yet; ``teacher_for(env)`` gives the interface for a task
    (one ``Teleop`` per task; the page reconnects by itself)."""
    import envs
    from clfd_jax.running import runner
    from clfd_jax.study import free

    meta = session.meta()
    group, n, overrides = meta["group"], meta["demos_per_phase"], meta["overrides"]
    TASKS = {int(k): v for k, v in meta["tasks"].items()}  # noqa: N806 - the session's own
    teachers: dict[str, Any] = {}

    def teacher(task):
        if task not in teachers:
            for t in teachers.values():
                t.close()
            teachers.clear()
            teachers[task] = teacher_for(envs.make(task))
        return teachers[task]

    try:
        if 0 in phases and not session.done("familiarisation"):
            env = envs.make(TASKS[1])
            res = familiarise(teacher(TASKS[1]), env, session.root / "familiarisation.jsonl", limit_s=familiarise_s)
            (session.root / "familiarisation.json").write_text(json.dumps(res, indent=2))
            session.mark("familiarisation")
        for k in (1, 2, 3, 4):
            if k not in phases or session.done(f"phase{k}"):
                continue
            task, d = TASKS[k], session.phase(k)
            t = teacher(task)
            t.message(f"Phase {k} of 4 ({task}).")
            log(f"[study] {meta['participant']}: phase {k} ({task})")
            if k == 2:
                cfg = phase_config(group, task, overrides, [
                    "demonstrator=human", f"curriculum.demo_budget={n}", f"run.out_dir={d}", "run.name=run"])
                t0 = time.monotonic()
                resume = runner.has_checkpoint(d / "run")
                summary = runner.run(cfg, progress=False, resume=resume, teacher=t, stop_after_budget=True)
                timing = {"session_s": round(time.monotonic() - t0, 2), "resumed": resume,
                          "env_steps_at_stop": summary["env_steps"]}
                (d / "timing.json").write_text(json.dumps(timing, indent=2))
            else:
                free.collect(t, t.env, n, d / "demos.npz", label=f"phase {k}: demo", log=log)
            if k != 4:
                _answer(t, session, k)
            session.mark(f"phase{k}")
        teacher(TASKS[4]).message("The session is complete. Thank you!")
    finally:
        for t in teachers.values():
            t.close()


def train_policies(session: Session, env_steps: int, phase_learner: str = "group", extra: list[str] = (),
                   log: Callable[[str], None] = print, phases=(1, 2, 3, 4)) -> dict[str, float]:
    """The per-phase policies of a finished session; writes and returns ``results.json``."""
    import envs
    from clfd_jax.config import load_config
    from clfd_jax.human.live import ReplayTeacher
    from clfd_jax.running import runner
    from envs import demo_pool

    meta = session.meta()
    group, n, overrides = meta["group"], meta["demos_per_phase"], [*meta["overrides"], *extra]
    TASKS = {int(k): v for k, v in meta["tasks"].items()}  # noqa: N806 - the session's own
    path = session.root / "results.json"
    results = json.loads(path.read_text()) if path.exists() else {}
    for k in phases:
        d, task = session.root / f"phase{k}", TASKS[k]
        if not session.done(f"phase{k}"):
            raise ValueError(f"{session.root}: phase {k} is not finished; run the session first")
        out = [f"run.out_dir={session.root / 'policies'}", f"run.name=phase{k}", f"run.total_env_steps={env_steps}"]
        if k == 2:
            run_dir = d / "run"
            cfg = load_config(run_dir / "config.yaml",
                              [f"run.out_dir={d}", "run.name=run", f"run.total_env_steps={env_steps}"])
            summary = runner.run(cfg, progress=False, resume=True)
        elif phase_learner == "awac":
            cfg = phase_config("awac", task, overrides, [*out, f"demos.pool_path={d / 'demos.npz'}",
                                                         f"demos.pool_size={n}", f"demos.num_offline_demos={n}"])
            summary = runner.run(cfg, progress=False,
                                 resume=runner.has_checkpoint(session.root / "policies" / f"phase{k}"))
        else:
            cfg = phase_config(group, task, overrides, [*out, "demonstrator=human", f"curriculum.demo_budget={n}"])
            demos = demo_pool.load(d / "demos.npz", envs.make(task))
            summary = runner.run(cfg, progress=False, teacher=ReplayTeacher(demos),
                                 resume=runner.has_checkpoint(session.root / "policies" / f"phase{k}"))
        results[f"phase{k}"] = {"final_success": summary["final_success"], "env_steps": summary["env_steps"],
                                "learner": "resumed guided run" if k == 2 else phase_learner, "run": summary["out_dir"]}
        path.write_text(json.dumps(results, indent=2))
        log(f"[study] phase {k} policy: final success {summary['final_success']:.2f}")
    return results


def main(argv=None) -> int:
    from clfd_jax.config import ConfigError
    from clfd_jax.human.teleop import Teleop, TeleopError
    from clfd_jax.running import compile_cache

    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run", help="run (or continue) a participant's session")
    r.add_argument("--participant", required=True)
    r.add_argument("--group", required=True, choices=GROUPS, help="the active method guiding phase 2")
    r.add_argument("--out", required=True, help="the session folder")
    r.add_argument("--demos", type=int, default=10, help="successful demos per phase (paper: 10)")
    r.add_argument("--host", default="127.0.0.1", help="interface address (not localhost: a token is required)")
    r.add_argument("--port", type=int, default=8765)
    r.add_argument("--token", default=None)
    r.add_argument("--rate", type=float, default=25.0, help="control steps per second (25: real time)")
    r.add_argument("--max-attempts", type=int, default=20)
    r.add_argument("--familiarise-s", type=float, default=300.0, help="time limit of the practice phase (0: skip)")
    r.add_argument("--no-train", action="store_true", help="skip the per-phase policies (run `train` later)")
    r.add_argument("--tasks", choices=("paper", "reach"), default="paper",
                   help="paper: PushWithObstacleV0 (phases 1-3) and V1 (phase 4); reach: a pilot on ReachV0 / V1")
    for q in (r, sub.add_parser("train", help="train the per-phase policies of a finished session")):
        if q is not r:
            q.add_argument("session")
        q.add_argument("--env-steps", type=int, default=200_000, help="training length of each phase's policy")
        q.add_argument("--phase-learner", choices=("group", "awac"), default="group",
                       help="phases 1/3/4: feed the demos to the group's method (paper) or train AWAC on them")
        q.add_argument("--set", dest="overrides", action="append", default=[], metavar="SECTION.KEY=VALUE",
                       help="config override for every run of the session (e.g. learner.batch_size=256)")
    a = p.parse_args(argv)
    compile_cache.enable()
    try:
        if a.cmd == "run":
            session = Session(a.out)
            session.create(a.participant, a.group, a.demos, a.overrides, TASKS if a.tasks == "paper" else PILOT_TASKS)

            def teacher_for(env):
                t = Teleop(env, a.host, a.port, a.token, a.rate, a.max_attempts)
                t.start()
                return t

            phases = (1, 2, 3, 4) if a.familiarise_s <= 0 else (0, 1, 2, 3, 4)
            run_session(session, teacher_for, phases=phases, familiarise_s=a.familiarise_s)
            if a.no_train:
                return 0
        else:
            session = Session(a.session)
        print(json.dumps(train_policies(session, a.env_steps, a.phase_learner, [] if a.cmd == "run" else a.overrides),
                         indent=2))
    except (ConfigError, TeleopError, ValueError, FileNotFoundError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("interrupted: finished phases and demos are kept; run the same command to go on", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
