"""The teleoperation demonstrator: a local web page served by the trainer's process.

A person opens the page (``Teleop.url``) in a browser, sees the task scene live (top view and
side view: hand, cube, obstacles, goal, a marker of the queried start) and drives the hand with
the keyboard or a gamepad (the browser's Gamepad API). The host side calls blocking methods
from its own (training) thread:

    t = Teleop(env, host="127.0.0.1", port=8765); t.start(); print(t.url)
    result = t.demonstrate(start, label="query 3 of 10")     # a DemoResult
    start = t.choose_start(label="free demo 1 of 10")         # the person picks cube / hand
    answers = t.ask(form)                                     # questionnaire (NASA-TLX, ...)
    t.close()

Attempt logic (``demonstrate``): the scene is reset exactly to ``start``; the attempt begins
with the person's first non-zero input and is stepped at ``rate`` control steps per second
(0.04 s of simulated time per step: 25 is real time) with one jitted single-env step compiled
once; each step is streamed to the page. It ends in success (the demo is returned), a touch
or a time-out (the task horizon): both count as failed attempts, the scene is reset to the
same start and the person tries again, up to ``max_attempts``. Human time is wall-clock from
presenting the query until the successful attempt ends. If the page disconnects mid-attempt,
that attempt is discarded (not counted as a failure) and restarts once a page is connected
again; finished demos are already in the caller's hands.

Safety: the server binds to localhost unless told otherwise; any other host requires a token
(generated per session when none is given, printed in the URL) that every request and the
WebSocket must carry. WebSocket connections from another origin are refused (a page on some
other site cannot drive the robot through the teacher's browser). The client may send only
``control`` (three axes in [-1, 1]), ``choose`` (a start, while one is asked for) and
``answers`` (a questionnaire form, while one is asked for); anything else is rejected with an
error message and ignored. The server runs aiohttp on its own asyncio loop in a daemon thread;
the hand-written part is only this small protocol and the attempt loop.
"""

from __future__ import annotations

import asyncio
import dataclasses
import hmac
import json
import math
import pathlib
import queue
import secrets
import threading
import time
from typing import Any, Callable

import jax
import jax.numpy as jnp
import numpy as np

from envs.trajectory import Trajectory

STATIC_DIR = pathlib.Path(__file__).with_name("static")
LOCAL_HOSTS = ("127.0.0.1", "localhost", "::1")
MAX_MESSAGE_BYTES = 64 * 1024  # a questionnaire with long free-text answers fits
STALE_INPUT_S = 0.5  # control input older than this counts as zero (a frozen tab cannot keep pushing)
POLL_S = 0.1  # how often a host-side wait looks whether close() was called
MAX_TEXT = 5000


class TeleopError(RuntimeError):
    """The interface cannot serve (bad settings, closed server)."""


class ProtocolError(ValueError):
    """A client message that is not allowed (its text is sent back to the client)."""


@dataclasses.dataclass
class Attempt:
    outcome: str  # success | touch | timeout | disconnected
    steps: int
    seconds: float  # first input -> end of the attempt
    steps_per_s: float = 0.0  # control steps per second achieved (first to last step)


@dataclasses.dataclass
class DemoResult:
    """One query's answer: the successful demo (numpy ``Trajectory`` padded to the horizon;
    None if the person gave up after ``max_attempts``) and what it cost."""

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


# --------------------------------------------------------------------------- message checks
def _number(x, where: str, lo: float = -math.inf, hi: float = math.inf) -> float:
    if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x) or not lo <= x <= hi:
        raise ProtocolError(f"{where} must be a finite number in [{lo}, {hi}], got {x!r}")
    return float(x)


def parse_message(text: str) -> dict[str, Any]:
    """Validates one client message; returns it normalised or raises ``ProtocolError``."""
    if len(text) > MAX_MESSAGE_BYTES:
        raise ProtocolError(f"message of {len(text)} bytes exceeds {MAX_MESSAGE_BYTES}")
    try:
        msg = json.loads(text)
    except json.JSONDecodeError as e:
        raise ProtocolError(f"not JSON ({e})") from None
    if not isinstance(msg, dict) or "type" not in msg:
        raise ProtocolError("a message must be a JSON object with a 'type'")
    kind = msg["type"]
    allowed = {"control": {"type", "axes"}, "choose": {"type", "start"}, "answers": {"type", "form", "answers"}}
    if kind not in allowed:
        raise ProtocolError(f"message type {kind!r} is not accepted; allowed: {', '.join(allowed)}")
    extra = set(msg) - allowed[kind]
    if extra:
        raise ProtocolError(f"{kind} message has unknown fields {sorted(extra)}")
    if kind == "control":
        axes = msg.get("axes")
        if not isinstance(axes, list) or len(axes) != 3:
            raise ProtocolError("control.axes must be a list of 3 numbers in [-1, 1]")
        return {"type": kind, "axes": [_number(a, f"control.axes[{i}]", -1.0, 1.0) for i, a in enumerate(axes)]}
    if kind == "choose":
        start = msg.get("start")
        if not isinstance(start, list) or not 1 <= len(start) <= 16:
            raise ProtocolError("choose.start must be a list of numbers")
        return {"type": kind, "start": [_number(a, f"choose.start[{i}]", -10.0, 10.0) for i, a in enumerate(start)]}
    form, answers = msg.get("form"), msg.get("answers")
    if not isinstance(form, str) or not isinstance(answers, dict):
        raise ProtocolError("answers needs 'form' (a string) and 'answers' (an object)")
    return {"type": kind, "form": form, "answers": answers}


def validate_answers(form: dict[str, Any], answers: dict[str, Any]) -> dict[str, Any]:
    """Checks answers against a form ``{"id", "questions": [{"id", "kind": text|scale|choice, ...}]}``."""
    questions = {q["id"]: q for q in form["questions"]}
    extra = set(answers) - set(questions)
    if extra:
        raise ProtocolError(f"answers for unknown questions {sorted(extra)}")
    out = {}
    for qid, q in questions.items():
        if qid not in answers:
            raise ProtocolError(f"question {qid!r} is not answered")
        a = answers[qid]
        if q["kind"] == "text":
            if not isinstance(a, str) or len(a) > MAX_TEXT:
                raise ProtocolError(f"{qid!r} must be text of at most {MAX_TEXT} characters")
            if q.get("required", True) and not a.strip():
                raise ProtocolError(f"{qid!r} needs an answer")
        elif q["kind"] == "scale":
            lo, hi = q["range"]
            if isinstance(a, bool) or not isinstance(a, int) or not lo <= a <= hi:
                raise ProtocolError(f"{qid!r} must be an integer in [{lo}, {hi}], got {a!r}")
        elif q["kind"] == "choice":
            if a not in q["options"]:
                raise ProtocolError(f"{qid!r} must be one of {q['options']}, got {a!r}")
        out[qid] = a
    return out


# --------------------------------------------------------------------------- scene description
def scene_of(env) -> dict[str, Any]:
    """The static scene the page draws (geometry from the task spec)."""
    s = env.spec
    return {
        "type": "scene", "task": s.name, "kind": s.kind, "goal": list(s.goal),
        "obstacles": [{"center": list(b.center), "half": list(b.half)} for b in s.obstacles],
        "success_radius": s.success_radius, "start_area_half": s.start_area_half,
        "ee_low": list(s.ee_low), "ee_high": list(s.ee_high), "cube_half": s.cube_half, "horizon": s.horizon,
        "hand_offsets": np.asarray(env.hand_offsets).tolist(), "hand_halves": np.asarray(env.hand_halves).tolist(),
        "start_line": {"x": s.start_x, "half_width": s.start_half_width, "z": s.start_z},
        "ee_neutral": list(s.ee_neutral),
    }


def view_of(kind: str, qpos: np.ndarray) -> dict[str, list[float]]:
    """Hand (and cube) poses for one frame from the joint positions (layouts: envs/reach.py, push.py)."""
    v = {"ee": qpos[:3].round(4).tolist()}
    if kind == "push":
        v["cube"], v["quat"] = qpos[3:6].round(4).tolist(), qpos[6:10].round(4).tolist()
    return v


def start_vector(kind: str, qpos: np.ndarray) -> np.ndarray:
    """``env.state_of`` on host arrays."""
    return qpos[:3].copy() if kind == "reach" else np.concatenate([qpos[3:6], qpos[:3]])


# --------------------------------------------------------------------------- the server
class Teleop:
    def __init__(
        self, env, host: str = "127.0.0.1", port: int = 8765, token: str | None = None, rate: float = 25.0,
        max_attempts: int = 20, step_fn: Callable | None = None, reset_fn: Callable | None = None,
        valid_fn: Callable | None = None, log: Callable[[str], None] = print,
    ):
        if rate <= 0:
            raise TeleopError(f"rate must be > 0 control steps per second, got {rate}")
        self.env, self.kind = env, env.spec.kind
        self.host, self.port, self.rate, self.max_attempts = host, int(port), float(rate), int(max_attempts)
        if host not in LOCAL_HOSTS and not token:
            token = secrets.token_urlsafe(16)  # off localhost a token is mandatory
        self.token = token
        # Batch-1 vmapped functions (the same programs tests build, so the compilation cache is shared).
        self._step = step_fn or jax.jit(jax.vmap(env.step))
        self._reset = reset_fn or jax.jit(jax.vmap(env.reset_to))
        self._valid = valid_fn or jax.jit(env.is_valid_start)
        self._log = log
        self._scene = scene_of(env)
        self._axes, self._axes_t = np.zeros(3), 0.0
        self._lock = threading.Lock()
        self._inbox: queue.Queue = queue.Queue()
        self._ws = None
        self._conn = 0  # increments on every connect and disconnect
        self._connected = threading.Event()
        self._prompt: dict | None = None
        self._expect: str | None = None  # the answer type currently asked for ("choose" / form id)
        self._loop: asyncio.AbstractEventLoop | None = None
        self._thread: threading.Thread | None = None
        self._runner = None
        self.rejected: list[str] = []  # protocol errors seen (for logs and tests)

    # ------------------------------------------------------------------ lifecycle
    @property
    def url(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"http://{host}:{self.port}/" + (f"?token={self.token}" if self.token else "")

    def start(self) -> str:
        """Compiles the step, starts serving, returns the URL (also printed)."""
        self.warmup()
        started, err = threading.Event(), []

        def serve():
            self._loop = asyncio.new_event_loop()
            asyncio.set_event_loop(self._loop)
            try:
                self._loop.run_until_complete(self._serve())
            except Exception as e:  # noqa: BLE001 - reported to the caller
                err.append(e)
                started.set()
                return
            started.set()
            self._loop.run_forever()

        self._thread = threading.Thread(target=serve, name="teleop", daemon=True)
        self._thread.start()
        started.wait(30)
        if err:
            raise TeleopError(f"cannot serve on {self.host}:{self.port}: {err[0]}")
        self._log(f"[teacher] open {self.url}")
        if self.host in LOCAL_HOSTS:
            self._log(f"[teacher] from a laptop: ssh -L {self.port}:localhost:{self.port} <this server>, then the URL")
        return self.url

    def warmup(self) -> None:
        start = jnp.asarray(self.env.start_line(jnp.zeros(())))[None]
        s = self._reset(jnp.zeros((1, 2), jnp.uint32), start)
        jax.block_until_ready(self._step(s, jnp.zeros((1, 3))))
        bool(self._valid(start[0]))

    async def _serve(self):
        from aiohttp import web

        app = web.Application(client_max_size=MAX_MESSAGE_BYTES)
        app.router.add_get("/", self._index)
        app.router.add_get("/app.js", self._static("app.js", "application/javascript"))
        app.router.add_get("/style.css", self._static("style.css", "text/css"))
        app.router.add_get("/ws", self._websocket)
        self._runner = web.AppRunner(app, access_log=None)
        await self._runner.setup()
        site = web.TCPSite(self._runner, self.host, self.port)
        await site.start()
        if self.port == 0:
            self.port = site._server.sockets[0].getsockname()[1]

    def close(self) -> None:
        """Stops serving; a host-side call still waiting for the teacher raises TeleopError."""
        if self._loop is None:
            return
        loop = self._loop

        async def stop():
            if self._ws is not None:
                await self._ws.close()
            await self._runner.cleanup()

        try:
            asyncio.run_coroutine_threadsafe(stop(), loop).result(10)
        finally:
            loop.call_soon_threadsafe(loop.stop)
            self._thread.join(10)
            self._loop = None

    def __enter__(self):
        self.start()
        return self

    def __exit__(self, *exc):
        self.close()

    # ------------------------------------------------------------------ HTTP / WebSocket
    def _authorised(self, request) -> bool:
        if not self.token:
            return True
        given = request.query.get("token", "")
        return hmac.compare_digest(given.encode(), self.token.encode())

    async def _index(self, request):
        from aiohttp import web

        if not self._authorised(request):
            raise web.HTTPForbidden(text="missing or wrong token: use the URL the trainer printed")
        html = (STATIC_DIR / "index.html").read_text()
        if self.token:  # the page's own files need the token too (it is URL-safe: no escaping)
            html = html.replace('href="style.css"', f'href="style.css?token={self.token}"')
            html = html.replace('src="app.js"', f'src="app.js?token={self.token}"')
        return web.Response(text=html, content_type="text/html", headers={"Cache-Control": "no-store"})

    def _static(self, name: str, ctype: str):
        from aiohttp import web

        async def handler(request):
            if not self._authorised(request):
                raise web.HTTPForbidden(text="missing or wrong token")
            return web.FileResponse(STATIC_DIR / name, headers={"Content-Type": ctype, "Cache-Control": "no-store"})

        return handler

    async def _websocket(self, request):
        from aiohttp import WSMsgType, web

        if not self._authorised(request):
            raise web.HTTPForbidden(text="missing or wrong token")
        origin = request.headers.get("Origin")
        if origin is not None and origin.split("://", 1)[-1] != request.host:
            raise web.HTTPForbidden(text=f"cross-origin connection from {origin} refused")
        ws = web.WebSocketResponse(max_msg_size=MAX_MESSAGE_BYTES, heartbeat=5.0)
        await ws.prepare(request)
        old, self._ws = self._ws, ws
        if old is not None:  # one teacher at a time: the newest page takes over
            await old.close(message=b"another page took over")
        with self._lock:
            self._conn += 1
            self._axes[:] = 0
        self._connected.set()
        await ws.send_json(self._scene)
        if self._prompt is not None:
            await ws.send_json(self._prompt)
        try:
            async for m in ws:
                if m.type != WSMsgType.TEXT:
                    await ws.send_json({"type": "error", "message": "only JSON text messages are accepted"})
                    continue
                try:
                    msg = parse_message(m.data)
                    self._accept(msg)
                except ProtocolError as e:
                    self.rejected.append(str(e))
                    await ws.send_json({"type": "error", "message": str(e)})
        finally:
            if self._ws is ws:
                self._ws = None
                self._connected.clear()
                with self._lock:
                    self._conn += 1
                    self._axes[:] = 0
        return ws

    def _accept(self, msg: dict) -> None:
        if msg["type"] == "control":
            with self._lock:
                self._axes[:] = msg["axes"]
                self._axes_t = time.monotonic()
            return
        asked = self._expect
        if msg["type"] == "choose" and asked != "choose":
            raise ProtocolError("no start is being asked for now")
        if msg["type"] == "answers" and asked != msg["form"]:
            raise ProtocolError(f"form {msg['form']!r} is not being asked for now")
        self._inbox.put(msg)

    def _send(self, msg: dict, remember: bool = False) -> None:
        if remember:
            self._prompt = msg
        loop, ws = self._loop, self._ws
        if loop is None:
            raise TeleopError("the interface is not running (call start())")
        if ws is None or ws.closed:
            return

        async def send():
            try:
                await ws.send_json(msg)
            except (ConnectionError, RuntimeError):
                pass  # the disconnect is handled by the reader

        asyncio.run_coroutine_threadsafe(send(), loop)

    # ------------------------------------------------------------------ host-side calls
    def wait_for_teacher(self, timeout: float | None = None) -> bool:
        """True once a page is connected; False after ``timeout`` seconds (None: no limit)."""
        t_end = None if timeout is None else time.monotonic() + timeout
        while not self._connected.wait(POLL_S):
            self._raise_if_closed()
            if t_end is not None and time.monotonic() >= t_end:
                return False
        return True

    def _raise_if_closed(self) -> None:
        if self._loop is None:  # close() ran (or start() never did)
            raise TeleopError("the teacher interface was closed while waiting for the teacher")

    def _next_message(self) -> dict:
        """The next accepted answer from the page (blocks until one comes or close())."""
        while True:
            try:
                return self._inbox.get(timeout=POLL_S)
            except queue.Empty:
                self._raise_if_closed()

    def _input(self) -> tuple[np.ndarray, int]:
        with self._lock:
            fresh = time.monotonic() - self._axes_t < STALE_INPUT_S
            return (self._axes.copy() if fresh else np.zeros(3)), self._conn

    def message(self, text: str) -> None:
        """Shows a line of text (between tasks)."""
        self._send({"type": "prompt", "mode": "message", "text": text}, remember=True)

    def demonstrate(self, start, label: str = "", chosen: bool = False) -> DemoResult:
        """Asks the person for a demo from exactly ``start``; blocks until it succeeds or
        ``max_attempts`` attempts failed (the result's ``demo`` is then None)."""
        start = np.asarray(start, np.float32)
        T, dt = self.env.spec.horizon, 1.0 / self.rate
        prompt = {"type": "prompt", "mode": "demo", "label": label, "start": start.tolist(), "chosen": chosen,
                  "max_attempts": self.max_attempts}
        self._send(prompt, remember=True)
        t_present = time.monotonic()
        attempts: list[Attempt] = []
        while sum(a.outcome != "disconnected" for a in attempts) < self.max_attempts:
            self.wait_for_teacher()
            state = self._reset(jnp.zeros((1, 2), jnp.uint32), jnp.asarray(start)[None])
            qpos = np.asarray(state.pipeline_state.qpos[0])
            failed = sum(a.outcome in ("touch", "timeout") for a in attempts)
            base = {"attempt": len([a for a in attempts if a.outcome != "disconnected"]) + 1, "failed": failed}
            self._send({"type": "frame", "t": 0, "phase": "ready", **base, **view_of(self.kind, qpos)})
            # The attempt starts with the first non-zero input (the person is ready).
            while True:
                axes, conn = self._input()
                if np.any(axes != 0) and self._connected.is_set():
                    break
                self._raise_if_closed()
                time.sleep(0.01)
            rec = {k: [] for k in ("obs", "action", "reward", "next_obs", "done", "states")}
            t0 = next_t = t_last = time.monotonic()
            outcome = None
            for t in range(T):
                axes, now_conn = self._input()
                if now_conn != conn:
                    outcome = "disconnected"
                    break
                action = np.clip(axes, -1.0, 1.0).astype(np.float32)
                rec["obs"].append(np.asarray(state.obs[0]))
                rec["states"].append(start_vector(self.kind, qpos))
                state = self._step(state, jnp.asarray(action)[None])
                obs, reward, qpos, succ, touch = jax.device_get(
                    (state.obs[0], state.reward[0], state.pipeline_state.qpos[0], state.metrics["success"][0],
                     state.metrics["touched"][0]))
                rec["action"].append(action)
                rec["reward"].append(np.float32(reward))
                rec["next_obs"].append(np.asarray(obs))
                rec["done"].append(np.float32(max(succ, touch)))
                self._send({"type": "frame", "t": t + 1, "phase": "run", **base, **view_of(self.kind, np.asarray(qpos))})
                t_last = time.monotonic()
                if succ > 0 or touch > 0:
                    outcome = "success" if succ > 0 else "touch"
                    break
                next_t += dt
                time.sleep(max(0.0, next_t - time.monotonic()))
            else:
                outcome = "timeout"
            n = len(rec["action"])
            rate = (n - 1) / (t_last - t0) if n > 1 and t_last > t0 else 0.0  # t0: just before the first step
            attempts.append(Attempt(outcome, n, time.monotonic() - t0, rate))
            failed = sum(a.outcome in ("touch", "timeout") for a in attempts)
            self._send({"type": "outcome", "outcome": outcome, "attempt": len(attempts), "failed": failed,
                        "steps": n, "elapsed_s": round(time.monotonic() - t_present, 2)})
            if outcome == "success":
                rec["states"].append(start_vector(self.kind, np.asarray(qpos)))
                return DemoResult(start, _pad(rec, n, T), time.monotonic() - t_present, attempts)
            if outcome != "disconnected":
                time.sleep(0.3)  # let the person see what happened before the reset
        return DemoResult(start, None, time.monotonic() - t_present, attempts)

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
                if self.kind == "push":
                    start[2] = self.env.spec.cube_half  # the cube rests on the table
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
