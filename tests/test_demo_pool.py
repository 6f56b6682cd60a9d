"""Demo pool: the paper's two answer modes, and save/load with validation (on the point hand's
oracle demos: the pool's logic does not depend on the physics that made them)."""

from __future__ import annotations

import re

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from envs import demo_pool
from envs.demo_pool import DemoPoolError

NAME = "PointReachV0"


@pytest.fixture(scope="module")
def pool(fns):
    f = fns(NAME)
    keys = jax.random.split(jax.random.PRNGKey(0), 8)
    starts = jax.vmap(f.env.sample_start)(keys)
    tr = f.demos(starts, keys, 0.2, 0.5)  # reuses the session's compiled oracle
    assert bool(tr.success.all())
    return f.env, tr


def test_closest_start_returns_the_nearest_initial_state(pool):
    env, tr = pool
    query = tr.states[3, 0] + jnp.array([0.004, -0.003, 0.0])
    ans = demo_pool.closest_start(tr, query)
    d = np.linalg.norm(np.asarray(tr.states[:, 0, :3] - query[:3]), axis=1)
    np.testing.assert_array_equal(np.asarray(ans.action), np.asarray(tr.action[int(d.argmin())]))


def test_partial_demo_starts_at_the_closest_pool_state_and_runs_to_the_end(pool):
    env, tr = pool
    i, t0 = 5, int(tr.length[5]) // 2
    query = tr.states[i, t0] + jnp.array([0.001, 0.0, 0.0])
    ans = demo_pool.partial_from_closest_state(tr, query, env.time_index)
    assert int(ans.length) == int(tr.length[i]) - t0
    np.testing.assert_allclose(ans.states[0], tr.states[i, t0])
    np.testing.assert_allclose(ans.action[: int(ans.length)], tr.action[i, t0 : int(tr.length[i])])
    assert bool(ans.valid[int(ans.length) - 1]) and not bool(ans.valid[int(ans.length)])
    assert float(ans.obs[0, env.time_index]) == pytest.approx(1.0)  # relabelled: a fresh start
    assert float(ans.reward[int(ans.length) - 1]) == 1000.0  # it still ends in success
    assert float(jnp.abs(ans.action[int(ans.length) :]).sum()) == 0.0


def test_save_load_round_trip(pool, tmp_path):
    env, tr = pool
    path = tmp_path / "pool.npz"
    demo_pool.save(path, tr, NAME)
    back = demo_pool.load(path, env)
    for a, b in zip(jax.tree.leaves(tr), jax.tree.leaves(back)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


def _write(path, tr, **changes):
    arrays = {f: np.asarray(getattr(tr, f)) for f in demo_pool._FIELDS}
    arrays.update(format_version=demo_pool.FORMAT_VERSION, task=NAME)
    arrays.update(changes)
    arrays = {k: v for k, v in arrays.items() if v is not None}
    np.savez(path, **arrays)


@pytest.mark.parametrize(
    "changes, message",
    [
        ({"task": "PushWithObstacleV0"}, "is for task PushWithObstacleV0"),
        ({"action": None}, "lacks \\['action'\\]"),
        ({"format_version": 99}, "format_version 99"),
        ({"obs": np.zeros((8, 120, 7), np.float32)}, "obs has shape"),
        ({"success": np.zeros(8, bool)}, "not successful"),
    ],
)
def test_malformed_files_get_clear_errors(pool, tmp_path, changes, message):
    env, tr = pool
    path = tmp_path / "bad.npz"
    _write(path, tr, **changes)
    with pytest.raises(DemoPoolError, match=message):
        demo_pool.load(path, env)


def test_unreadable_and_missing_files(pool, tmp_path):
    env, _ = pool
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"not a zip")
    with pytest.raises(DemoPoolError, match="not a readable .npz"):
        demo_pool.load(junk, env)
    with pytest.raises(DemoPoolError, match="does not exist"):
        demo_pool.load(tmp_path / "nope.npz", env)


def test_a_pool_that_cannot_be_built_says_why_in_one_line(capsys):
    """At a pace no demo can reach the goal at within the horizon, the CLI names the pace, the
    noise and the success count, and exits without a traceback."""
    with pytest.raises(SystemExit) as e:
        demo_pool.main(["--task", "PointReachV0", "--out", "/tmp/never.npz", "--size", "2", "--speed", "0.01"])
    message = str(e.value)
    assert re.match(r"error: only [01] of 2 PointReachV0 demos reached the goal", message) and "pace 0.01" in message
    assert "noise 0.004" in message and "\n" not in message  # the human-like share (0.4) of the pace
