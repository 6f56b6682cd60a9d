"""The teacher's interface through its real input path: headless Chromium opens the page the
trainer serves and a scripted teacher presses keys (and moves a gamepad stick, through the
page's Gamepad API polling) while the host waits in ``Teleop.demonstrate`` / ``LiveQueries``."""

from __future__ import annotations

import json
import shutil
import time

import jax
import numpy as np
import pytest

from clfd_jax.config import load_config, paper_setting
from clfd_jax.core.trainer import Trainer
from clfd_jax.human.live import LiveQueries
from clfd_jax.human.teleop import Teleop
from clfd_jax.study import free
from clfd_jax.study.session import form
from envs import demo_pool
from conftest import POINT

sync_api = pytest.importorskip("playwright.sync_api", reason="pip install -e '.[test]' installs playwright")
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="needs Chromium (apt-get install chromium; .ci/run does)")

TASK = "PointReachV0"  # ReachWithObstacleV0 on the point hand (conftest.POINT): the page does not depend on the physics
# A fake gamepad the page finds through navigator.getGamepads(); the test moves its sticks.
FAKE_PAD = """
window.__pad = {id: "fake pad", index: 0, connected: true, axes: [0, 0, 0, 0],
                buttons: Array.from({length: 16}, () => ({pressed: false, value: 0}))};
navigator.getGamepads = () => [window.__pad];
"""


@pytest.fixture(scope="module")
def teleop(fns):
    f = fns(TASK)
    t = Teleop(f.env, port=0, rate=25.0, max_attempts=5, step_fn=f.step, reset_fn=f.reset_to, log=lambda s: None)
    t.start()
    yield t
    t.close()


@pytest.fixture(scope="module")
def page(teleop):
    with sync_api.sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=CHROMIUM, headless=True)
        pg = browser.new_page()
        pg.add_init_script(FAKE_PAD)
        pg.goto(teleop.url)
        pg.wait_for_function("window.clfd && window.clfd.connected && window.clfd.scene !== null")
        yield pg
        browser.close()


def _ee(page):
    return page.evaluate("window.clfd.frame ? window.clfd.frame.ee : null")


def _wait(page, js: str, timeout: float = 60.0):
    page.wait_for_function(js, timeout=timeout * 1000)


def _hold(page, key: str, until: str = "false", timeout: float = 15.0) -> None:
    """Holds ``key`` until the JavaScript condition ``until`` on the streamed hand position ``ee``
    holds (or the attempt ends), waiting in the page for each frame."""
    n_out = page.evaluate("window.clfd.outcomes.length")
    page.keyboard.down(key)
    try:
        page.wait_for_function(f"window.clfd.outcomes.length > {n_out} || "
                               f"(window.clfd.frame !== null && (ee => {until})(window.clfd.frame.ee))",
                               polling=10, timeout=timeout * 1000)
    except sync_api.TimeoutError:
        raise AssertionError(f"{key}: {until} not reached in {timeout} s (hand at {_ee(page)})") from None
    finally:
        page.keyboard.up(key)


def _detour(page) -> None:
    """Scripted teacher for ReachWithObstacleV0: around the wall's open end (y > 0) to the goal."""
    _hold(page, "ArrowLeft", "ee[1] > 0.09")  # +y, away from the wall
    _hold(page, "ArrowDown", "ee[0] < -0.13")  # -x, past the wall
    _hold(page, "ArrowRight", "ee[1] < 0.03")  # -y, into the goal


def _after_the_page_s_messages(page) -> None:
    """Returns once the server has handled every message the page sent so far: it answers a
    message it does not accept with an error, in order on the page's one connection."""
    n = page.evaluate("window.clfd.errors.length")
    page.evaluate("send({type: 'sync'})")
    _wait(page, f"window.clfd.errors.length > {n}")


def _ready(page, attempt: int):
    _wait(page, f"window.clfd.frame && window.clfd.frame.phase === 'ready' && window.clfd.frame.attempt === {attempt}")


def test_a_query_with_a_failed_attempt_reaches_the_demo_buffer(fns, teleop, page, tmp_path, host_call, tiny):
    env = fns(TASK).env
    cfg = load_config(None, [*paper_setting("reach_v0", "clfd"),
                             *tiny("clfd", "demonstrator=human", POINT, f"run.out_dir={tmp_path}")])
    trainer = Trainer(cfg)
    starts = jax.vmap(env.start_line)(np.linspace(-0.1, 0.1, 4).astype(np.float32))
    pool = fns(TASK).demos(starts, jax.random.split(jax.random.PRNGKey(0), 4), 0.0, 0.5)
    assert bool(np.all(pool.success))
    state = trainer.init(jax.random.PRNGKey(1), pool)
    live = LiveQueries(cfg, trainer, tmp_path, teacher=teleop, log=lambda s: None)
    start = np.asarray(env.start_line(np.float32(-0.1)))  # behind the wall
    m = {"human_query": np.bool_(True), "human_query_start": start, "queried": False, "n_queried": 0}
    d_before, n_out = int(state.demo_buffer.size), page.evaluate("window.clfd.outcomes.length")
    with host_call(teleop, live.answer, state, m) as job:
        _wait(page, "window.clfd.prompt && window.clfd.prompt.mode === 'demo'")
        np.testing.assert_allclose(page.evaluate("window.clfd.prompt.start"), start, atol=1e-6)  # the marker
        _ready(page, 1)
        _hold(page, "ArrowDown")  # straight into the wall: a touch
        _wait(page, f"window.clfd.outcomes.length > {n_out}")
        assert page.evaluate("window.clfd.outcomes.at(-1).outcome") == "touch"
        _ready(page, 2)  # reset to the same start, try again
        np.testing.assert_allclose(_ee(page), start, atol=2e-3)
        _detour(page)
        new, m, asked = job.result(timeout=30)
    assert page.evaluate("window.clfd.outcomes.at(-1).outcome") == "success"
    shown = page.evaluate("window.clfd.shownRate()")
    assert asked == 1 and m["human_failed"] == 1 and m["human_s"] > 0
    (row,) = [json.loads(line) for line in (tmp_path / "human_queries.jsonl").read_text().splitlines()]
    assert [a["outcome"] for a in row["attempts"]] == ["touch", "success"]
    assert row["success"] and row["failed_attempts"] == 1
    assert row["human_s"] >= sum(a["seconds"] for a in row["attempts"])  # from presenting to the end
    # the demo went to D, the curriculum and the query trace; its steps count
    assert int(new.strategy.n_queried) == 1 and int(new.demo_buffer.size) == d_before + row["demo_length"]
    assert int(new.env_steps) == int(state.env_steps) + row["demo_length"]
    assert int(new.strategy.query_stage) > int(state.strategy.query_stage)
    np.testing.assert_allclose(new.strategy.query_starts[0], start, atol=1e-6)
    demo = demo_pool.load(tmp_path / row["demo_file"], env)  # the demo-pool format
    np.testing.assert_allclose(demo.states[0, 0], start, atol=2e-3)
    assert bool(demo.success[0]) and float(np.linalg.norm(demo.states[0, row["demo_length"]] - env.goal)) < 0.05
    # Both rates are measured (how close to real time depends on the machine's load: `python -m bench
    # teleop_rate` records it); here they only have to exist.
    print(f"control steps/s: host {row['steps_per_s']}, shown in the page {shown:.1f}")
    assert row["steps_per_s"] > 0 and shown > 0


def test_free_demo_choose_start_then_demonstrate(fns, teleop, page, tmp_path, host_call):
    env = fns(TASK).env
    out = tmp_path / "free.npz"
    with host_call(teleop, free.collect, teleop, env, 1, out, "free demo", lambda s: None) as job:
        _wait(page, "window.clfd.prompt && window.clfd.prompt.mode === 'choose'")
        page.keyboard.down("ArrowLeft")  # nudges the marker to +y while choosing
        time.sleep(0.25)  # how long the key is held: the marker moves while it is down
        page.keyboard.up("ArrowLeft")
        page.keyboard.press("Enter")
        _wait(page, "window.clfd.prompt.mode === 'demo'")
        start = np.asarray(page.evaluate("window.clfd.prompt.start"))
        assert start[1] > 0.0  # the nudge moved it to +y
        _ready(page, 1)
        _detour(page)
        pool = job.result(timeout=30)
    loaded = demo_pool.load(out, env)
    assert loaded.length.shape == (1,) and int(loaded.length[0]) == int(pool.length[0])
    np.testing.assert_allclose(loaded.states[0, 0], start, atol=2e-3)
    (row,) = [json.loads(line) for line in free.log_path(out).read_text().splitlines()]
    assert row["success"] and row["failed_attempts"] == 0


def test_gamepad_stick_and_questionnaire(teleop, page, host_call):
    page.evaluate("window.__pad.axes = [0, -1, 0, 0.5]")  # left stick up (+x), right stick down (-z)
    _wait(page, "window.clfd.axes[0] === 1 && window.clfd.axes[2] === -0.5")  # the page read and sent the stick
    _after_the_page_s_messages(page)
    axes, _ = teleop._input()
    np.testing.assert_allclose(axes, [1.0, 0.0, -0.5], atol=1e-6)
    page.evaluate("window.__pad.axes = [0, 0, 0, 0]")
    f = form(2)  # NASA-TLX + an open question
    with host_call(teleop, teleop.ask, f) as job:
        _wait(page, "window.clfd.prompt && window.clfd.prompt.mode === 'form'")
        page.evaluate("document.getElementById('q_tlx_mental').value = 7")
        page.fill("#q_strategy", "it asked from near the goal first")
        page.click("#submit")
        answers = job.result(timeout=10)
    assert answers["tlx_mental"] == 7 and answers["strategy"] == "it asked from near the goal first"
    assert set(answers) == {q["id"] for q in f["questions"]} and all(0 <= answers[f"tlx_{k}"] <= 20 for k in
                                                                      ("physical", "temporal", "effort"))
