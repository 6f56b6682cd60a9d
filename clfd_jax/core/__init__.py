"""The run program: ``trainer.Trainer`` (one training iteration and the evaluation protocol, built
once per compiled program), ``whole_run.WholeRun`` (a whole run as one compiled program, vmapped
by sweeps) and ``grid`` (the traced keys, what a compiled program depends on, sweep grids expanded
into point configs). Built on ``clfd_jax.methods`` and ``clfd_jax.agents``; drivers in
``clfd_jax.running`` call it."""
