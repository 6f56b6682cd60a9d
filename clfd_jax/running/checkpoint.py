"""Run checkpoints with orbax: the complete ``TrainState`` plus the host loop's bookkeeping.

Orbax writes each checkpoint to a temporary folder and renames it when complete, so a run
killed at any moment (also mid-save) leaves its last complete checkpoint readable; ``latest``
only ever sees complete ones. In several processes (a multi-host sweep, ``running/distributed.py``)
every process writes its own shards of the state into that folder and process 0 writes the rest
(host arrays, metadata) and renames it once every process has finished: the commit is atomic
across processes, on a filesystem they all see. A complete checkpoint that was damaged afterwards (a truncated
array file, an emptied metadata file: a full disk, a copy cut short) is moved aside to
``<run>/checkpoints_damaged/`` with a message naming it, and ``latest`` restores the next older
one (the run then redoes the steps in between, with the same results). The resolved config is
stored beside the checkpoints (``config.yaml`` in the run folder) and a resume with a different
one is refused.
"""

from __future__ import annotations

import contextlib
import logging
import os
import pathlib
import signal
import sys
import threading
from collections.abc import Callable
from typing import Any

import orbax.checkpoint as ocp


class ResumeError(RuntimeError):
    """A resume that cannot continue the run it names."""


KEEP = 2  # the newest two: one can be mid-write while the other is complete
DAMAGED = "checkpoints_damaged"  # beside ``checkpoints``: where a checkpoint that does not restore is kept


class _NoSaveWaitNotice(logging.Filter):
    """Drops orbax's "Waiting for previous save to complete took N seconds" warning: a run saves
    at most once an iteration, and the wait is the previous asynchronous save still writing on
    busy cores (a clfd Push iteration spans ~13k env steps, past ``run.checkpoint_every``); there
    is nothing to act on, and the save is complete and correct either way."""

    def filter(self, record: logging.LogRecord) -> bool:
        return "Waiting for previous save to complete" not in record.getMessage()


logging.getLogger("absl").addFilter(_NoSaveWaitNotice())


def _stderr(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


def _reason(error: BaseException) -> str:
    """The first line of the innermost error (orbax wraps tensorstore's, which names the file)."""
    for _ in range(10):
        inner = error.__cause__
        if inner is None:
            break
        error = inner
    text = " ".join(str(error).split("\n", 1)[0].split()) or type(error).__name__
    return text if len(text) <= 200 else text[:200] + "..."


@contextlib.contextmanager
def signals_held():
    """Holds SIGINT and SIGTERM back until the block ends, then delivers them: an interrupt raised
    inside orbax's wait for its finalize thread fails that save (orbax logs a traceback) and the
    interrupted run's own save then writes it again."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    pending: list[int] = []
    held = (signal.SIGINT, signal.SIGTERM)
    before = {s: signal.signal(s, lambda signum, frame: pending.append(signum)) for s in held}
    try:
        yield
    finally:
        for s, handler in before.items():
            signal.signal(s, handler)
        for s in dict.fromkeys(pending):
            os.kill(os.getpid(), s)  # to the handler now back in place


class RunCheckpoints:
    """``save(step, state, meta)`` / ``latest(template) -> (state, meta) | None`` under ``<run>/checkpoints``."""

    def __init__(self, run_dir: pathlib.Path, log: Callable[[str], None] = _stderr):
        options = ocp.CheckpointManagerOptions(max_to_keep=KEEP, create=True)
        self.run_dir = pathlib.Path(run_dir)
        self.manager = ocp.CheckpointManager((self.run_dir / "checkpoints").absolute(), options=options)
        self.log = log
        self.damaged: list[pathlib.Path] = []  # checkpoints ``latest`` moved aside

    def save(self, step: int, state: Any, meta: dict, replace: bool = False) -> None:
        """Saves ``state`` as the checkpoint of env step ``step``; a step already saved holds the
        same state (a run's state is a function of its env step), so it is kept, not rewritten,
        unless ``replace`` (its ``meta`` is newer: e.g. a run's final checkpoint with the final
        evaluation, after an in-loop one of the same step)."""
        if step in self.manager.all_steps():
            if not replace:
                return
            self.manager.delete(step)
        with signals_held():
            self.manager.save(step, args=ocp.args.Composite(state=ocp.args.StandardSave(state),
                                                            meta=ocp.args.JsonSave(meta)))
            self.manager.wait_until_finished()

    def latest(self, template: Any) -> tuple[Any, dict] | None:
        """The newest checkpoint that restores, into the structure/dtypes of ``template``; None
        when there is none. A damaged one is moved aside (``DAMAGED``) and the next older tried;
        ``ResumeError`` when none restores, or when one holds another state structure."""
        steps = sorted(self.manager.all_steps(), reverse=True)
        if not steps:
            return None
        for step in steps:
            try:
                restored = self.manager.restore(
                    step, args=ocp.args.Composite(state=ocp.args.StandardRestore(template), meta=ocp.args.JsonRestore())
                )
            except ValueError as e:
                if "structures do not match" not in str(e):
                    self._set_aside(step, e)
                    continue
                # orbax's tree diff, without its hint to restore partially (a partial state cannot continue a run)
                diff = " ".join(str(e).split("If this mismatch")[0].split("\n", 1)[-1].split())
                raise ResumeError(f"the checkpoint of env step {step} in {self.manager.directory} holds another state "
                                  f"structure than this version of clfd-jax ({diff}); resume it with the "
                                  "version that wrote it, or start the run anew in an empty folder") from None
            except Exception as e:  # noqa: BLE001  (tensorstore raises plain Exceptions for unreadable data)
                self._set_aside(step, e)
                continue
            if self.damaged:
                self.log(f"resuming from the checkpoint of env step {step} instead")
            return restored.state, restored.meta
        raise ResumeError(f"no checkpoint in {self.manager.directory} restores (all damaged, kept in "
                          f"{self.run_dir / DAMAGED}); start the run anew in an empty folder")

    def _set_aside(self, step: int, error: BaseException) -> None:
        """Moves the checkpoint of ``step`` out of the manager's folder, so the run can write that
        step again, and says so. In several processes (a multi-host sweep) a process sees only its
        own shards fail, and moving a folder the others read would part them: refused instead."""
        import jax

        src = pathlib.Path(str(self.manager.directory)) / str(step)
        if jax.process_count() > 1:
            raise ResumeError(f"process {jax.process_index()}: the checkpoint of step {step} does not restore "
                              f"({_reason(error)}); move {src} out of {src.parent} (to {self.run_dir / DAMAGED}) "
                              "and resume again: every process then restores the one before it")
        dest_root = self.run_dir / DAMAGED
        dest_root.mkdir(parents=True, exist_ok=True)
        dest, n = dest_root / str(step), 1
        while dest.exists():
            dest, n = dest_root / f"{step}.{n}", n + 1
        src.rename(dest)
        self.manager.reload()
        self.damaged.append(dest)
        self.log(f"warning: the checkpoint of env step {step} does not restore ({_reason(error)}); "
                 f"moved it to {dest}")

    def close(self) -> None:
        self.manager.close()
