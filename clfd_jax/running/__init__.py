"""Drivers, persistence and logging around the run program (``clfd_jax.core``): ``runner`` (one
run's host loop, ``train.py``), ``sweep`` (a grid as one vmapped program, ``train.py sweep``),
``curves`` (several seeds of one config), ``policy_io`` (a run's policy, ``train.py eval``),
``checkpoint``, ``metrics_log``, ``compile_cache``, ``cli``."""
