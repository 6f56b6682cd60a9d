"""Run checkpoints with orbax: the complete ``TrainState`` plus the host loop's bookkeeping.

Orbax writes each checkpoint to a temporary folder and renames it when complete, so a run
killed at any moment (also mid-save) leaves its last complete checkpoint readable; ``latest``
only ever sees complete ones. The resolved config is stored beside the checkpoints
(``config.yaml`` in the run folder) and a resume with a different one is refused.
"""

from __future__ import annotations

import pathlib
from typing import Any

import orbax.checkpoint as ocp


class ResumeError(RuntimeError):
    """A resume that cannot continue the run it names."""


KEEP = 2  # the newest two: one can be mid-write while the other is complete


class RunCheckpoints:
    """``save(step, state, meta)`` / ``latest(template) -> (state, meta) | None`` under ``<run>/checkpoints``."""

    def __init__(self, run_dir: pathlib.Path):
        options = ocp.CheckpointManagerOptions(max_to_keep=KEEP, create=True)
        self.manager = ocp.CheckpointManager((run_dir / "checkpoints").absolute(), options=options)

    def save(self, step: int, state: Any, meta: dict) -> None:
        """Saves ``state`` as the checkpoint of env step ``step``; a step already saved holds the
        same state (a run's state is a function of its env step), so it is kept, not rewritten."""
        if step in self.manager.all_steps():
            return
        self.manager.save(step, args=ocp.args.Composite(state=ocp.args.StandardSave(state), meta=ocp.args.JsonSave(meta)))
        self.manager.wait_until_finished()

    def latest(self, template: Any) -> tuple[Any, dict] | None:
        """The newest complete checkpoint restored into the structure/dtypes of ``template``."""
        step = self.manager.latest_step()
        if step is None:
            return None
        try:
            restored = self.manager.restore(
                step, args=ocp.args.Composite(state=ocp.args.StandardRestore(template), meta=ocp.args.JsonRestore())
            )
        except ValueError as e:
            if "structures do not match" not in str(e):
                raise
            # orbax's tree diff, without its hint to restore partially (a partial state cannot continue a run)
            diff = " ".join(str(e).split("If this mismatch")[0].split("\n", 1)[-1].split())
            raise ResumeError(f"the checkpoint of env step {step} in {self.manager.directory} holds another state "
                              f"structure than this version of clfd-jax ({diff}); resume it with the "
                              "version that wrote it, or start the run anew in an empty folder") from None
        return restored.state, restored.meta

    def close(self) -> None:
        self.manager.close()
