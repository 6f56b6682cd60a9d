"""The teleoperation demonstrator: a person answers queries through a local web page the trainer serves.

    t = Teleop(env, host="127.0.0.1", port=8765); t.start(); print(t.url)
    result = t.demonstrate(start, label="query 3 of 10")     # a DemoResult
    start = t.choose_start(label="free demo 1 of 10")         # the person picks cube / hand
    answers = t.ask(form)                                     # questionnaire (NASA-TLX, ...)
    t.close()
"""

from __future__ import annotations

import dataclasses
import time
from typing import Any, Callable

import jax
import jax.numpy as jnp
import numpy as np

from clfd_jax.human.protocol import ProtocolError, scene_of, validate_answers
from clfd_jax.human.server import PageServer, TeleopError
from envs.trajectory import Trajectory

__all__ = ["Attempt", "DemoResult", "Teleop", "TeleopError"]


@dataclasses.dataclass
class Attempt:
    outcome: str  # success | touch | timeout | disconnected
    steps: int
    seconds: float  # first input -> end of the attempt
    steps_per_s: float = 0.0  # control steps per second achieved (first to last step)


@dataclasses.dataclass
class DemoResult:
    """One query's answer: the successful demo (numpy ``Trajectory`` padded to the horizon;
    None if the person gave up after ``max_attempts``) and what it cost, in human time and
    attempts as docs/HUMAN_STUDY.md defines them."""

    start: np.ndarray
    demo: Trajectory | None
    human_s: float  # presenting the query -> the successful attempt's end (or the give-up)
    attempts: list[Attempt]

    @property
    def success(self) -> bool:
        return self.demo is not None

    @property
    def failed_attempts(self) -> int:
        return sum(a.outcome in ("touch", "timeout") for a in self.attempts)

    def log_row(self) -> dict[str, Any]:
        timed = [a for a in self.attempts if a.steps > 1]
        rate = sum(a.steps_per_s * a.steps for a in timed) / sum(a.steps for a in timed) if timed else None
        return {
            "start": [float(x) for x in self.start], "success": self.success, "human_s": round(self.human_s, 3),
            "failed_attempts": self.failed_attempts, "demo_length": int(self.demo.length) if self.demo else 0,
            "steps_per_s": round(rate, 2) if rate else None,
            "attempts": [{"outcome": a.outcome, "steps": a.steps, "seconds": round(a.seconds, 3),
                          "steps_per_s": round(a.steps_per_s, 2)} for a in self.attempts],
        }


class Teleop(PageServer):
    """A person's demos, start choices and questionnaire answers through the page at ``url`` (the
    scene live, the hand driven by keyboard or gamepad); the host calls these blocking methods from
    its own (training) thread."""

    def __init__(
        self, env, host: str = "127.0.0.1", port: int = 8765, token: str | None = None, rate: float = 25.0,
        max_attempts: int = 20, step_fn: Callable | None = None, reset_fn: Callable | None = None,
        valid_fn: Callable | None = None, log: Callable[[str], None] = print,
    ):
        if rate <= 0:
            raise TeleopError(f"rate must be > 0 control steps per second, got {rate}")
        self.env = env
        self.rate, self.max_attempts = float(rate), int(max_attempts)
        # Batch-1 vmapped functions (the same programs tests build, so the compilation cache is shared).
        self._step = step_fn or jax.jit(jax.vmap(env.step))
        self._reset = reset_fn or jax.jit(jax.vmap(env.reset_to))
        self._valid = valid_fn or jax.jit(env.is_valid_start)
        super().__init__(scene_of(env), host=host, port=port, token=token, log=log)

    def warmup(self) -> None:
        """Compiles the step, the reset and the start check (before the page is served)."""
        start = jnp.asarray(self.env.start_line(jnp.zeros(())))[None]
        s = self._reset(jnp.zeros((1, 2), jnp.uint32), start)
        jax.block_until_ready(self._step(s, jnp.zeros((1, 3))))
        bool(self._valid(start[0]))

    def _start_of(self, qpos: np.ndarray) -> np.ndarray:
        """The start vector of host joint positions (``env.start_of``), as a host array of its own."""
        return np.array(self.env.start_of(qpos))

    # ------------------------------------------------------------------ host-side calls
    def demonstrate(self, start, label: str = "", chosen: bool = False) -> DemoResult:
        """Asks the person for a demo from exactly ``start``; blocks until it succeeds or
        ``max_attempts`` attempts failed (the result's ``demo`` is then None). A touch or a
        time-out is retried from the same start; a disconnect discards the attempt."""
        start = np.asarray(start, np.float32)
        prompt = {"type": "prompt", "mode": "demo", "label": label, "start": start.tolist(), "chosen": chosen,
                  "max_attempts": self.max_attempts}
        self._send(prompt, remember=True)
        t_present = time.monotonic()
        attempts: list[Attempt] = []
        while sum(a.outcome != "disconnected" for a in attempts) < self.max_attempts:
            attempt, rec, qpos = self._attempt(start, attempts)
            attempts.append(attempt)
            failed = sum(a.outcome in ("touch", "timeout") for a in attempts)
            self._send({"type": "outcome", "outcome": attempt.outcome, "attempt": len(attempts), "failed": failed,
                        "steps": attempt.steps, "elapsed_s": round(time.monotonic() - t_present, 2)})
            if attempt.outcome == "success":
                rec["states"].append(self._start_of(np.asarray(qpos)))
                demo = _pad(rec, attempt.steps, self.env.spec.horizon)
                return DemoResult(start, demo, time.monotonic() - t_present, attempts)
            if attempt.outcome != "disconnected":
                time.sleep(0.3)  # let the person see what happened before the reset
        return DemoResult(start, None, time.monotonic() - t_present, attempts)

    def _attempt(self, start: np.ndarray, attempts: list[Attempt]) -> tuple[Attempt, dict[str, list], np.ndarray]:
        """One attempt from ``start`` once the person is connected and ready: the attempt, its
        recorded steps and the last joint positions."""
        self.wait_for_teacher()
        state = self._reset(jnp.zeros((1, 2), jnp.uint32), jnp.asarray(start)[None])
        qpos = np.asarray(state.pipeline_state.qpos[0])
        failed = sum(a.outcome in ("touch", "timeout") for a in attempts)
        base = {"attempt": len([a for a in attempts if a.outcome != "disconnected"]) + 1, "failed": failed}
        self._send({"type": "frame", "t": 0, "phase": "ready", **base, **self.env.page_view(qpos)})
        conn = self._first_input()
        outcome, rec, qpos, t0, t_last = self._drive(state, qpos, conn, base)
        n = len(rec["action"])
        rate = (n - 1) / (t_last - t0) if n > 1 and t_last > t0 else 0.0  # t0: just before the first step
        return Attempt(outcome, n, time.monotonic() - t0, rate), rec, qpos

    def _first_input(self):
        """Waits for the first non-zero input (the person is ready); returns its connection."""
        while True:
            axes, conn = self._input()
            if np.any(axes != 0) and self._connected.is_set():
                return conn
            self._raise_if_closed()
            time.sleep(0.01)

    def _drive(self, state, qpos: np.ndarray, conn, base: dict[str, int]):
        """Steps the env on the person's input at ``rate`` until success, a touch, the horizon or a
        change of connection; returns the outcome, the recorded steps, the last joint positions
        and the times just before the first step and after the last one."""
        dt = 1.0 / self.rate
        rec = {k: [] for k in ("obs", "action", "reward", "next_obs", "done", "states")}
        t0 = next_t = t_last = time.monotonic()
        for t in range(self.env.spec.horizon):
            axes, now_conn = self._input()
            if now_conn != conn:
                return "disconnected", rec, qpos, t0, t_last
            action = np.clip(axes, -1.0, 1.0).astype(np.float32)
            rec["obs"].append(np.asarray(state.obs[0]))
            rec["states"].append(self._start_of(qpos))
            state = self._step(state, jnp.asarray(action)[None])
            obs, reward, qpos, succ, touch = jax.device_get(
                (state.obs[0], state.reward[0], state.pipeline_state.qpos[0], state.metrics["success"][0],
                 state.metrics["touched"][0]))
            rec["action"].append(action)
            rec["reward"].append(np.float32(reward))
            rec["next_obs"].append(np.asarray(obs))
            rec["done"].append(np.float32(max(succ, touch)))
            self._send({"type": "frame", "t": t + 1, "phase": "run", **base, **self.env.page_view(np.asarray(qpos))})
            t_last = time.monotonic()
            if succ > 0 or touch > 0:
                return ("success" if succ > 0 else "touch"), rec, qpos, t0, t_last
            next_t += dt
            time.sleep(max(0.0, next_t - time.monotonic()))
        return "timeout", rec, qpos, t0, t_last

    def choose_start(self, label: str = "", default=None) -> np.ndarray:
        """The person picks a start (cube and hand positions) on the page; returns it once it
        is a valid start of the task (an invalid one is refused on the page, and asked again)."""
        default = np.asarray(self.env.start_line(jnp.zeros(())) if default is None else default, np.float32)
        size = self.env.start_size
        prompt = {"type": "prompt", "mode": "choose", "label": label, "default": default.tolist()}
        self._expect = "choose"
        self._send(prompt, remember=True)
        try:
            while True:
                msg = self._next_message()
                start = np.asarray(msg["start"], np.float32)
                if start.shape != (size,):
                    self._send({"type": "error", "message": f"a start of {self.env.spec.name} has {size} numbers"})
                    continue
                start = self.env.chosen_start(start)
                if not bool(self._valid(jnp.asarray(start))):
                    self._send({"type": "error", "message": "that start is not valid (inside an obstacle, off the "
                                "table or the hand overlaps the cube): choose another"})
                    continue
                return start
        finally:
            self._expect = None

    def ask(self, form: dict[str, Any]) -> dict[str, Any]:
        """Shows a questionnaire ``form`` and returns the validated answers."""
        prompt = {"type": "prompt", "mode": "form", "form": form}
        self._expect = form["id"]
        self._send(prompt, remember=True)
        try:
            while True:
                msg = self._next_message()
                try:
                    answers = validate_answers(form, msg["answers"])
                except ProtocolError as e:
                    self.rejected.append(str(e))
                    self._send({"type": "error", "message": str(e)})
                    continue
                self._send({"type": "prompt", "mode": "message", "text": "Thank you."}, remember=True)
                return answers
        finally:
            self._expect = None


def _pad(rec: dict[str, list], n: int, T: int) -> Trajectory:
    """Recorded steps -> a numpy ``Trajectory`` padded to the horizon (the shared format)."""

    def pad(xs, shape_tail, dtype):
        out = np.zeros((T, *shape_tail), dtype)
        out[:n] = np.stack(xs)
        return out

    obs_size = rec["obs"][0].shape[0]
    states = np.stack(rec["states"])  # n + 1 rows
    states = np.concatenate([states, np.repeat(states[-1:], T + 1 - len(states), axis=0)])
    return Trajectory(
        obs=pad(rec["obs"], (obs_size,), np.float32), action=pad(rec["action"], (3,), np.float32),
        reward=pad(rec["reward"], (), np.float32), next_obs=pad(rec["next_obs"], (obs_size,), np.float32),
        done=pad(rec["done"], (), np.float32), valid=np.arange(T) < n, states=states.astype(np.float32),
        length=np.int32(n), success=np.bool_(True),
    )
