"""The interface's safety rules and protocol, through real HTTP / WebSocket connections:
localhost by default, tokens, origin checks, only control input and answers accepted, and a
disconnect mid-demo discarding that attempt only."""

from __future__ import annotations

import concurrent.futures
import json
import time
import urllib.error
import urllib.request

import numpy as np
import pytest
from websockets.exceptions import InvalidStatus
from websockets.sync.client import connect

from clfd_jax.human.protocol import ProtocolError, parse_message, validate_answers
from clfd_jax.human.server import STALE_INPUT_S, TeleopError
from clfd_jax.human.teleop import Teleop
from clfd_jax.study import session as study

TASK = "PointReachV0"  # ReachWithObstacleV0 on the point hand: the protocol does not depend on the physics


def _teleop(fns, **kw) -> Teleop:
    f = fns(TASK)
    kw = {"port": 0, "step_fn": f.step, "reset_fn": f.reset_to, "log": lambda s: None, **kw}
    t = Teleop(f.env, **kw)
    t.start()
    return t


def _ws_url(t: Teleop, token: str | None = None) -> str:
    return f"ws://127.0.0.1:{t.port}/ws" + (f"?token={token}" if token else "")


def _recv_until(ws, pred, timeout=10.0):
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        m = json.loads(ws.recv(timeout=timeout))
        if pred(m):
            return m
    raise AssertionError("message not received")


def test_defaults_bind_localhost_and_other_hosts_get_a_token(fns):
    env = fns(TASK).env
    t = Teleop(env, log=lambda s: None)
    assert t.host == "127.0.0.1" and t.token is None
    remote = Teleop(env, host="0.0.0.0", log=lambda s: None)  # not started: no port is opened
    assert remote.token and len(remote.token) >= 16 and f"token={remote.token}" in remote.url
    assert Teleop(env, host="0.0.0.0", log=lambda s: None).token != remote.token  # per session


def test_token_is_required_on_every_request_and_the_websocket(fns):
    t = _teleop(fns, token="s3cret-token")
    try:
        base = f"http://127.0.0.1:{t.port}"
        for path in ("/", "/app.js", "/style.css", "/?token=wrong"):
            with pytest.raises(urllib.error.HTTPError) as e:
                urllib.request.urlopen(base + path, timeout=5)
            assert e.value.code == 403
        html = urllib.request.urlopen(f"{base}/?token=s3cret-token", timeout=5).read().decode()
        assert 'src="app.js?token=s3cret-token"' in html
        assert urllib.request.urlopen(f"{base}/app.js?token=s3cret-token", timeout=5).status == 200
        with pytest.raises(InvalidStatus):
            connect(_ws_url(t)).close()
        with pytest.raises(InvalidStatus):  # another site's page in the teacher's browser
            connect(_ws_url(t, "s3cret-token"), origin="http://evil.example").close()
        with connect(_ws_url(t, "s3cret-token")) as ws:
            assert json.loads(ws.recv(timeout=5))["type"] == "scene"
    finally:
        t.close()


def test_only_control_input_and_asked_answers_are_accepted(fns):
    t = _teleop(fns)
    try:
        with connect(_ws_url(t)) as ws:
            assert json.loads(ws.recv(timeout=5))["type"] == "scene"
            bad = ["not json", json.dumps([1, 2]), json.dumps({"type": "reset"}), json.dumps({"type": "step", "n": 5}),
                   json.dumps({"type": "control", "axes": [2, 0, 0]}), json.dumps({"type": "control", "axes": [0, 0]}),
                   json.dumps({"type": "control", "axes": [0, 0, "x"]}),
                   json.dumps({"type": "control", "axes": [0, 0, 0], "start": [0, 0, 0]}),
                   json.dumps({"type": "choose", "start": [0.1, 0.0, 0.02]}),  # nothing is being asked
                   json.dumps({"type": "answers", "form": "phase2", "answers": {}})]
            for text in bad:
                ws.send(text)
                assert json.loads(ws.recv(timeout=5))["type"] == "error", text
            ws.send(b"\x00binary")
            assert json.loads(ws.recv(timeout=5))["type"] == "error"
            assert len(t.rejected) == len(bad)
            ws.send(json.dumps({"type": "control", "axes": [0.5, -0.25, 1]}))
            ws.send("sync")  # answered with an error once the control before it is handled (in order)
            assert json.loads(ws.recv(timeout=5))["type"] == "error"
            np.testing.assert_allclose(t._input()[0], [0.5, -0.25, 1.0])
            time.sleep(STALE_INPUT_S + 0.1)  # stale input counts as zero (a frozen tab cannot keep pushing)
            np.testing.assert_allclose(t._input()[0], 0.0)
    finally:
        t.close()


def test_message_and_answer_validation():
    assert parse_message('{"type": "control", "axes": [1, -1, 0]}') == {"type": "control", "axes": [1.0, -1.0, 0.0]}
    for text in ('{"type": "control", "axes": [NaN, 0, 0]}', '{"type": "control", "axes": [true, 0, 0]}',
                 '{"axes": [0, 0, 0]}', "x" * 70000):
        with pytest.raises(ProtocolError):
            parse_message(text)
    form = {"id": "f", "questions": [{"id": "a", "kind": "scale", "range": [0, 20]}, {"id": "b", "kind": "text"}]}
    assert validate_answers(form, {"a": 3, "b": "ok"}) == {"a": 3, "b": "ok"}
    for answers in ({"a": 21, "b": "ok"}, {"a": 3}, {"a": 3, "b": "ok", "c": 1}, {"a": 2.5, "b": "ok"},
                    {"a": 3, "b": " "}):
        with pytest.raises(ProtocolError):
            validate_answers(form, answers)


def test_a_disconnect_mid_demo_discards_only_that_attempt(fns, host_call):
    env = fns(TASK).env
    t = _teleop(fns, max_attempts=1)
    start = np.asarray(env.start_line(np.float32(-0.1)))  # behind the wall: straight on is a touch
    try:
        with host_call(t, t.demonstrate, start, "q") as job:
            with connect(_ws_url(t)) as ws:
                _recv_until(ws, lambda m: m.get("type") == "frame" and m["phase"] == "ready")
                ws.send(json.dumps({"type": "control", "axes": [-1, 0, 0]}))
                _recv_until(ws, lambda m: m.get("type") == "frame" and m["t"] >= 3)
            # the page went away mid-attempt; a new one connects and gets the prompt again
            with connect(_ws_url(t)) as ws:
                _recv_until(ws, lambda m: m.get("type") == "prompt" and m["mode"] == "demo")
                _recv_until(ws, lambda m: m.get("type") == "frame" and m["phase"] == "ready")
                for _ in range(200):  # keep pushing into the wall, every 20 ms as the page does, until the attempt ends
                    ws.send(json.dumps({"type": "control", "axes": [-1, 0, 0]}))
                    if concurrent.futures.wait([job], timeout=0.02).done:
                        break
                res = job.result(timeout=20)
    finally:
        t.close()
    # the discarded attempt did not use up max_attempts = 1 and is not a failure
    assert [a.outcome for a in res.attempts] == ["disconnected", "touch"]
    assert res.failed_attempts == 1 and res.demo is None and not res.success


def test_close_releases_host_calls_waiting_for_the_teacher(fns, host_call):
    """A run stopped while it waits for a person (no page, or a page that never answers) gets a
    TeleopError from the waiting call, not a thread blocked for ever."""
    env = fns(TASK).env
    t = _teleop(fns)
    start = np.asarray(env.start_line(np.float32(0.0)))
    with host_call(t, t.demonstrate, start, "q") as demo, host_call(t, t.ask, study.form(1)) as asked:
        done, _ = concurrent.futures.wait([demo, asked], timeout=0.5)
        assert not done  # both wait: no page is connected
        t.close()
        for job in (demo, asked):
            with pytest.raises(TeleopError, match="closed while waiting"):
                job.result(timeout=5)
