"""Writes a viewable roll-out of a task: an interactive HTML page (Brax viewer) or a GIF/MP4.

    python -m envs.view --task ReachWithObstacleV0 --out runs/view/reach.html
    python -m envs.view --task PushWithObstacleV1 --format gif --seed 3 --start=-0.15,0.05,0.02,0.038,0,0.197
"""

from __future__ import annotations

import argparse
import base64
import functools
import html
import importlib.util
import json
import os
import pathlib
import subprocess
import sys
import tempfile
from typing import Any

import jax
import mujoco
import numpy as np

import envs
from envs import oracle
from envs.base import ObstacleEnv
from envs.rollout import Policy

FORMATS = ("html", "gif", "mp4")
_SUFFIXES = {".html": "html", ".htm": "html", ".gif": "gif", ".mp4": "mp4"}
GL_BACKENDS = ("egl", "osmesa")


class RenderUnavailable(RuntimeError):
    """No offscreen OpenGL context (or no video writer): only HTML output is possible."""


def replay(env: ObstacleEnv, policy: Policy, carry0: Any, start, key: jax.Array) -> tuple[list, dict]:
    """Runs one episode like ``rollout.run_episode`` (the same key use) but on the host, keeping
    every pipeline state: a ``Trajectory`` keeps only start vectors, the viewers need MJX states.

    Returns the ``length + 1`` pipeline states (initial one included) and a summary dict.
    """
    reset_key, step_key = jax.random.split(key)
    keys = jax.random.split(step_key, env.spec.horizon)
    state = jax.jit(env.reset_to)(reset_key, np.asarray(start, dtype=np.float32))

    @jax.jit
    def act_and_step(env_state, carry, k):
        action, carry = policy(carry, env_state, k)
        return env.step(env_state, action), carry

    pipeline_states = [state.pipeline_state]
    carry, ret = carry0, 0.0
    for t in range(env.spec.horizon):
        state, carry = act_and_step(state, carry, keys[t])
        pipeline_states.append(state.pipeline_state)
        reward, done = jax.device_get((state.reward, state.done))
        ret += float(reward)
        if done > 0:
            break
    metrics = jax.device_get(state.metrics)
    summary = {
        "success": bool(metrics["success"] > 0),
        "touched": bool(metrics["touched"] > 0),
        "truncated": bool(metrics["truncated"] > 0),
        "length": len(pipeline_states) - 1,
        "return": ret,
        "states": np.stack([np.asarray(env.state_of(ps)) for ps in pipeline_states]),
    }
    return pipeline_states, summary


VIEWER_ASSETS = pathlib.Path(__file__).parent / "assets" / "viewer"
# The page's modules: three.js and lil-gui as shipped here (their licences beside them), Brax's
# viewer from the installed brax package; each becomes a data: URL in the page's import map.
_SHIPPED_MODULES = {
    "three": "three.module.js",
    "three/addons/controls/OrbitControls.js": "OrbitControls.js",
    "lilgui": "lil-gui.esm.min.js",
}
_BRAX_MODULES = ("viewer.js", "animator.js", "selector.js", "system.js")

_PAGE = """<!DOCTYPE html>
<html>
<head>
<meta charset="utf-8">
<title>TITLE</title>
<style>
  body { margin: 0; padding: 0; }
  #brax-viewer { height: 100vh; width: 100vw; overflow: hidden; }
</style>
<script type="importmap">IMPORTS</script>
<script type="application/json" id="brax-system">SYSTEM</script>
</head>
<body>
<div id="brax-viewer"></div>
<script type="module">
  import {Viewer} from 'brax/viewer.js';
  const system = JSON.parse(document.getElementById('brax-system').textContent);
  const viewer = new Viewer(document.getElementById('brax-viewer'), system);
  // Brax's defaults frame a metre-sized robot from 10 m: these tasks fit in a 0.8 m square.
  viewer.camera.position.set(0.6, 0.9, 0.5);
  viewer.camera.followDistance = 1.0;
  window.viewer = viewer;
</script>
</body>
</html>
"""


def _data_url(source: str) -> str:
    return "data:text/javascript;base64," + base64.b64encode(source.encode()).decode("ascii")


@functools.cache
def _import_map() -> str:
    """The import map of the page: every module inline, so the page needs no network."""
    import brax

    imports = {name: _data_url((VIEWER_ASSETS / file).read_text()) for name, file in _SHIPPED_MODULES.items()}
    brax_js = pathlib.Path(brax.__file__).parent / "visualizer" / "js"
    for file in _BRAX_MODULES:
        source = (brax_js / file).read_text()
        for other in _BRAX_MODULES:  # relative imports do not resolve inside a data: URL: name them
            source = source.replace(f"'./{other}'", f"'brax/{other}'")
        imports[f"brax/{file}"] = _data_url(source)
    return json.dumps({"imports": imports})


def html_page(env: ObstacleEnv, pipeline_states: list, title: str | None = None) -> str:
    """A self-contained page of Brax's viewer showing ``pipeline_states``: its scripts are inline,
    so it opens from a file with no network (e.g. on an offline lab machine); it needs a browser
    with WebGL. It shows geoms only, so the goal marker (a site) appears in GIF/MP4 but not here."""
    from brax.io import json as brax_json

    system = brax_json.dumps(env.sys, pipeline_states).replace("</", "<\\/")  # no early </script>
    head, rest = _PAGE.split("TITLE")
    middle, rest = rest.split("IMPORTS")
    between, tail = rest.split("SYSTEM")
    return "".join([head, html.escape(title or f"{env.spec.name} episode"), middle, _import_map(),
                    between, system, tail])


def write_html(env: ObstacleEnv, pipeline_states: list, out: pathlib.Path) -> None:
    out.write_text(html_page(env, pipeline_states))


# Rendering runs in fresh interpreters: MuJoCo picks its OpenGL backend from MUJOCO_GL at import
# time, and this process has imported mujoco already.
_PROBE_CHILD = r"""
import mujoco
m = mujoco.MjModel.from_xml_string("<mujoco><worldbody><geom size='0.1'/></worldbody></mujoco>")
r = mujoco.Renderer(m, 16, 16)
r.update_scene(mujoco.MjData(m))
r.render()  # some backends only fail at the first draw
"""

# The camera of the GIF/MP4 frames (and of the Gymnasium view's ``rgb_array``): the table from the
# start-line side, above.
CAMERA = {"lookat": (0.0, 0.0, 0.05), "distance": 0.85, "azimuth": 150.0, "elevation": -35.0}


def camera() -> mujoco.MjvCamera:
    """A free ``MjvCamera`` set to ``CAMERA``."""
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.lookat[:] = CAMERA["lookat"]
    cam.distance, cam.azimuth, cam.elevation = CAMERA["distance"], CAMERA["azimuth"], CAMERA["elevation"]
    return cam


_RENDER_CHILD = r"""
import sys
import imageio
import mujoco
import numpy as np
model_path, qpos_path, out, fmt, fps, width, height = sys.argv[1:8]
m = mujoco.MjModel.from_binary_path(model_path)
d = mujoco.MjData(m)
renderer = mujoco.Renderer(m, int(height), int(width))
cam = mujoco.MjvCamera()
cam.type = mujoco.mjtCamera.mjCAMERA_FREE
settings = CAMERA_SETTINGS
cam.lookat[:] = settings["lookat"]
cam.distance, cam.azimuth, cam.elevation = settings["distance"], settings["azimuth"], settings["elevation"]
frames = []
for q in np.load(qpos_path):
    d.qpos[:] = q
    mujoco.mj_forward(m, d)
    renderer.update_scene(d, camera=cam)
    frames.append(renderer.render().copy())
if fmt == "gif":
    imageio.v2.mimsave(out, frames, duration=1000.0 / float(fps), loop=0)
else:
    imageio.v2.mimwrite(out, frames, fps=float(fps), macro_block_size=1)
"""
_RENDER_CHILD = _RENDER_CHILD.replace("CAMERA_SETTINGS", repr(CAMERA))


def _gl_env(gl: str) -> dict:
    return dict(os.environ, MUJOCO_GL=gl, PYOPENGL_PLATFORM=gl)


@functools.cache
def gl_backend() -> str:
    """The first MUJOCO_GL backend that renders offscreen here (only MUJOCO_GL itself if it is set)."""
    user_gl = os.environ.get("MUJOCO_GL")
    errors = []
    for gl in (user_gl,) if user_gl else GL_BACKENDS:
        proc = subprocess.run([sys.executable, "-c", _PROBE_CHILD], env=_gl_env(gl), capture_output=True, text=True)
        if proc.returncode == 0:
            return gl
        errors.append(f"MUJOCO_GL={gl}: " + (proc.stderr.strip().splitlines() or ["failed"])[-1])
    raise RenderUnavailable(f"offscreen rendering is unavailable ({'; '.join(errors)}). Use --format html instead.")


def check_video(fmt: str) -> str:
    """Fails fast (``RenderUnavailable``) if ``fmt`` cannot be written here; returns the GL backend."""
    if fmt == "mp4" and importlib.util.find_spec("imageio_ffmpeg") is None:
        raise RenderUnavailable("--format mp4 needs imageio-ffmpeg (pip install imageio-ffmpeg); or use gif or html")
    return gl_backend()


def write_video(
    env: ObstacleEnv, pipeline_states: list, out: pathlib.Path, fmt: str, width: int = 640, height: int = 480
) -> None:
    """Renders the states with ``mujoco.Renderer`` (one frame per control step) to GIF or MP4: an
    offscreen OpenGL context (EGL, else OSMesa) and, for MP4, imageio-ffmpeg (``check_video``)."""
    gl = check_video(fmt)
    fps = 1.0 / float(env.dt)
    with tempfile.TemporaryDirectory() as tmp:
        model_path, qpos_path = os.path.join(tmp, "model.mjb"), os.path.join(tmp, "qpos.npy")
        mujoco.mj_saveModel(env.mj_model, model_path)
        np.save(qpos_path, np.stack([np.asarray(ps.qpos) for ps in pipeline_states]))
        args = [model_path, qpos_path, str(out), fmt, str(fps), str(width), str(height)]
        cmd = [sys.executable, "-c", _RENDER_CHILD, *args]
        proc = subprocess.run(cmd, env=_gl_env(gl), capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"rendering {fmt} with MUJOCO_GL={gl} failed:\n{proc.stderr}")


def infer_format(out: str | os.PathLike, fmt: str | None = None) -> str:
    """``fmt`` if given, else from the file suffix (``.html``, ``.gif``, ``.mp4``), else html."""
    if fmt is not None:
        if fmt not in FORMATS:
            raise ValueError(f"unknown format {fmt!r}; choose from {', '.join(FORMATS)}")
        return fmt
    return _SUFFIXES.get(pathlib.Path(out).suffix.lower(), "html")


def write_rollout(
    env: ObstacleEnv,
    policy: Policy,
    carry0: Any,
    start,
    key: jax.Array,
    out: str | os.PathLike,
    fmt: str | None = None,
) -> dict:
    """Rolls ``policy`` (any ``rollout.Policy``: the oracle's, a learned one's) out from ``start``
    and writes it to ``out`` as html, gif or mp4.

    Returns the episode summary (``replay``'s) plus ``path`` and ``format``.
    """
    fmt = infer_format(out, fmt)
    out = pathlib.Path(out)
    if fmt != "html":
        check_video(fmt)  # fail before the roll-out, not after
    pipeline_states, summary = replay(env, policy, carry0, start, key)
    out.parent.mkdir(parents=True, exist_ok=True)
    if fmt == "html":
        write_html(env, pipeline_states, out)
    else:
        write_video(env, pipeline_states, out, fmt)
    return {**summary, "path": out, "format": fmt}


def oracle_rollout_args(env: ObstacleEnv, key: jax.Array, noise: float, speed: float) -> tuple[Policy, Any, jax.Array]:
    """(policy, carry0, run key) such that ``write_rollout`` replays ``oracle.demonstrate(env, start, key, ...)``."""
    init_key, run_key = jax.random.split(key)
    noise0 = noise * jax.random.normal(init_key, (3,))
    return oracle.make_policy(env, noise, speed), noise0, run_key


def _parse_start(text: str, size: int) -> np.ndarray:
    try:
        start = np.asarray([float(v) for v in text.split(",")], dtype=np.float32)
    except ValueError:
        raise ValueError(f"--start must be {size} comma-separated numbers, got {text!r}") from None
    if start.shape != (size,):
        raise ValueError(f"--start needs {size} numbers for this task, got {start.size}")
    return start


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m envs.view", description=__doc__.split("\n\n")[0])
    p.add_argument("--task", required=True, help=f"one of: {', '.join(envs.names())}")
    p.add_argument("--out", help="output file (default: runs/view/<task>.<format>)")
    p.add_argument(
        "--start",
        help="start vector, comma-separated (Reach: ee xyz; Push: cube xyz, ee xyz); write --start=-0.15,... "
        "for a leading minus. Default: the centre of the task's start line",
    )
    p.add_argument("--noise", type=float,
                   help="oracle noise (default: the task kind's human-like share of the pace, its human_noise_share)")
    p.add_argument("--speed", type=float,
                   help="oracle speed cap (default: the task kind's human-like pace, its human_speed)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--format", choices=FORMATS, help="default: from --out's suffix, else html")
    args = p.parse_args(argv)

    try:
        env = envs.make(args.task)
        start = env.start_line(0.0) if args.start is None else _parse_start(args.start, env.start_size)
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    start = np.asarray(start, dtype=np.float32)
    noise, speed = oracle.human_like(env, args.noise, args.speed)
    if not bool(env.is_valid_start(start)):
        shown = [round(float(v), 4) for v in start]
        print(f"warning: start {shown} is outside the task's valid start set", file=sys.stderr)
    fmt = args.format or (infer_format(args.out) if args.out else "html")
    out = args.out or f"runs/view/{args.task}.{fmt}"

    if fmt != "html":
        try:
            check_video(fmt)  # before the (slow) roll-out
        except RenderUnavailable as e:
            print(f"error: {e}", file=sys.stderr)
            return 1
    key = jax.random.PRNGKey(args.seed)
    demo = jax.jit(lambda s, k: oracle.demonstrate(env, s, k, noise, speed))(start, key)
    policy, carry0, run_key = oracle_rollout_args(env, key, noise, speed)
    result = write_rollout(env, policy, carry0, start, run_key, out, fmt)
    length = int(demo.length)
    if result["length"] != length or bool(demo.success) != result["success"]:
        print(
            f"warning: the step-by-step replay ({result['length']} steps, success={result['success']}) "
            f"differs from the jitted demo ({length} steps, success={bool(demo.success)})",
            file=sys.stderr,
        )
    print(f"wrote {result['path']} ({fmt})")
    shown = [round(float(v), 4) for v in start]
    print(f"{args.task}: success={bool(demo.success)} length={length} steps, start={shown}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
