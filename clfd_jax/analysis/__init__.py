"""Statistics, tables and figures over records (numpy, scipy, matplotlib; nothing of training):
``stats`` (convergence step, success on a common step grid), ``plots`` (the query trace, learning
curves), ``report`` (learning-curve records -> figure + Markdown table), ``sweep_report`` (a
sweep's points -> tables and per-knob plots). The lowest layer above ``config_keys``: a method
draws its end-of-run figure with it, the drivers their curves and reports."""
