"""How close to real time the teacher's page runs: control steps per second computed and shown.

    python -m bench teleop_rate [--rate 25] [--attempts 3]

Serves ``clfd_jax.human.teleop.Teleop`` (one jitted env step per control step, at ``--rate``
steps per second: 25 is real time) to headless Chromium (playwright, the system browser), asks
for a demo of ReachWithObstacleV0 from the centre of the start line and holds the key that drives
the hand away from the goal until the attempt times out (the task's horizon, 120 steps),
``--attempts`` times. Per attempt: the
control steps per second the server achieved (``Attempt.steps_per_s``) and the frames per second
the page showed (``window.clfd.shownRate()``). ``half_real_time`` says whether both kept at least
half the set rate, the level below which a teacher's control visibly lags; the rate depends on
the machine's load, so it is measured here rather than asserted by the tests.
"""

from __future__ import annotations

import shutil
import threading

import jax
import numpy as np

from bench import common

TASK = "ReachWithObstacleV0"


def main(argv: list[str]) -> dict:
    p = common.parser(__name__, __doc__)
    p.add_argument("--rate", type=float, default=25.0)
    p.add_argument("--attempts", type=int, default=3)
    a = p.parse_args(argv)
    if a.quick:
        a.attempts = 1
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        raise SystemExit("teleop_rate needs Chromium (apt-get install chromium) "
                         "and playwright (pip install -e '.[test]')")
    from playwright import sync_api

    import envs
    from clfd_jax.human.teleop import Teleop

    env = envs.make(TASK)
    rec = common.Record(__name__, argv, {"task": TASK, "rate": a.rate, "attempts": a.attempts}, a.out)
    t = Teleop(env, port=0, rate=a.rate, max_attempts=1, step_fn=jax.jit(jax.vmap(env.step)),
               reset_fn=jax.jit(jax.vmap(env.reset_to)), log=lambda s: None)
    t.start()
    rows = []
    try:
        with sync_api.sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=chromium, headless=True)
            page = browser.new_page()
            page.goto(t.url)
            page.wait_for_function("window.clfd && window.clfd.connected && window.clfd.scene !== null")
            start = np.asarray(env.start_line(np.float32(0.0)))
            for _ in range(a.attempts):
                result: list = []
                asked = threading.Thread(target=lambda: result.append(t.demonstrate(start, "benchmark")))
                asked.start()
                page.wait_for_function("window.clfd.frame && window.clfd.frame.phase === 'ready'", timeout=60_000)
                page.keyboard.down("ArrowUp")  # +x, away from the goal: no touch, no success
                asked.join(timeout=120)
                page.keyboard.up("ArrowUp")
                attempt = result[0].attempts[-1]
                rows.append({"outcome": attempt.outcome, "steps": attempt.steps,
                             "steps_per_s": round(attempt.steps_per_s, 2),
                             "shown_per_s": round(page.evaluate("window.clfd.shownRate()"), 2)})
                rec.save({"attempts": rows})
            browser.close()
    finally:
        t.close()
    half = a.rate / 2
    return rec.save({"attempts": rows, "steps_per_s_min": min(r["steps_per_s"] for r in rows),
                     "shown_per_s_min": min(r["shown_per_s"] for r in rows),
                     "half_real_time": all(r["steps_per_s"] >= half and r["shown_per_s"] >= half for r in rows)})
