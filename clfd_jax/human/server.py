"""The teacher's web page server: serving, access checks, the connection, the control input.

``PageServer`` runs aiohttp on its own asyncio loop in a daemon thread and serves the page
(``static/``) and one WebSocket; ``teleop.Teleop`` builds the host-side calls (demos, start
choice, questionnaires) on it. One teacher at a time: the newest page takes over. The page's
control input is kept with its arrival time (input older than ``STALE_INPUT_S`` counts as zero);
its other accepted messages (a chosen start, a questionnaire's answers, each only while asked for)
queue up for the host.

Safety: the server binds to localhost unless told otherwise; any other host requires a token
(generated per session when none is given, printed in the URL) that every request and the
WebSocket must carry. WebSocket connections from another origin are refused (a page on some
other site cannot drive the robot through the teacher's browser). A message the protocol does
not allow (``protocol.parse_message``) is rejected with an error message and ignored.
"""

from __future__ import annotations

import asyncio
import hmac
import pathlib
import queue
import secrets
import threading
import time
from typing import Callable

import numpy as np

from clfd_jax.human.protocol import MAX_MESSAGE_BYTES, ProtocolError, parse_message

STATIC_DIR = pathlib.Path(__file__).with_name("static")
LOCAL_HOSTS = ("127.0.0.1", "localhost", "::1")
STALE_INPUT_S = 0.5  # control input older than this counts as zero (a frozen tab cannot keep pushing)
POLL_S = 0.1  # how often a host-side wait looks whether close() was called


class TeleopError(RuntimeError):
    """The interface cannot serve (bad settings, closed server)."""


class PageServer:
    """The page and its WebSocket for one teacher; ``scene`` is what a newly connected page is sent first."""

    def __init__(self, scene: dict, host: str = "127.0.0.1", port: int = 8765, token: str | None = None,
                 log: Callable[[str], None] = print):
        self.host, self.port = host, int(port)
        if host not in LOCAL_HOSTS and not token:
            token = secrets.token_urlsafe(16)  # off localhost a token is mandatory
        self.token = token
        self._log = log
        self._scene = scene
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
        """Readies what serving needs (``warmup``: ``Teleop`` compiles its step), starts serving,
        returns the URL (also printed)."""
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
        """What must be ready before the page is served (``start`` calls it first); nothing here."""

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
        await ws.send_json(self._scene)
        if self._prompt is not None:
            await ws.send_json(self._prompt)
        self._connected.set()  # only now: the host's next frame must come after the page's scene and prompt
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
