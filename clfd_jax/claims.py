"""The paper's simulation claims (Section V-A, 10 seeds) as data, each checked against the
reproduction's records, and what each sweep of the reproduction cost.

``claims_table(records, axis)`` gives one Markdown row per claim: the claim, its task and methods,
the rule that decides it, the statistic (scipy.stats' one-sided Mann-Whitney U and p across seeds,
or the means), our numbers (mean ± std over seeds, n) and a verdict: ``reproduced``, ``not
reproduced``, or ``not yet run`` (a record it needs is missing). ``cost_table(records)`` gives one
row per sweep: wall time, env steps simulated per second, and that rate against the original
stack's. ``python -m clfd_jax.reproduce`` appends both to ``reproduction.md``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from scipy import stats

from clfd_jax.analysis.stats import TRAINING_AXIS
from clfd_jax import methods

# "100 %": the paper reads it off its figure's curves; a mean over seeds of >= 0.95 allows one
# evaluation episode in 20 missed per seed on average.
SOLVED = 0.95
# "fails" / "~0 %": a mean final success over seeds of at most 0.1 (2 of 20 evaluation episodes).
FAILS = 0.10
# "~X %": the paper gives these levels without a spread, read off curves of 10 seeds; a mean within
# ±15 percentage points of X counts as that level.
BAND = 0.15
# "only clfd solves it" (ReachV1): clfd's mean final success at least this, beside beating each baseline.
ONLY_SOLVES = 0.90
# Significance level of every one-sided Mann-Whitney U test across seeds.
ALPHA = 0.05
# The authors' original stack (PyTorch, panda-gym) measured on a 2-core CPU: its training loop
# runs ~14 env steps/s.
ORIGINAL_STACK_ENV_STEPS_PER_S = 14

REPRODUCED, NOT_REPRODUCED, NOT_RUN = "reproduced", "not reproduced", "not yet run"
# The methods the paper compares clfd with: those that declare themselves so (``Method.baseline``).
BASELINES = tuple(name for name, m in methods.REGISTRY.items() if m.baseline)


class Band(NamedTuple):
    """The interval [lo, hi] the mean final success over seeds must lie in, and how the table says it."""
    lo: float
    hi: float
    rule: str


def at_least(x: float) -> Band:
    return Band(x, 1.0, f"mean final success ≥ {x:.2f}")


def at_most(x: float) -> Band:
    return Band(0.0, x, f"mean final success ≤ {x:.2f}")


def near(x: float) -> Band:
    lo, hi = max(0.0, x - BAND), min(1.0, x + BAND)
    return Band(lo, hi, f"~{x:.0%}: mean final success in [{lo:.2f}, {hi:.2f}] (±{BAND * 100:.0f} points)")


def _finals(rec: dict) -> np.ndarray:
    return np.array([r["final_success"] for r in rec["seeds"].values()], float)


def _spread(label: str, x: np.ndarray, fmt: str = ".2f", note: str = "") -> str:
    return f"{label} {x.mean():{fmt}} ± {x.std():{fmt}} (n={len(x)}{note})"


def _mwu(x: np.ndarray, y: np.ndarray, alternative: str) -> tuple[float, float]:
    """U and p of scipy's Mann-Whitney U test of x against y; with every value of both equal, p is 1."""
    r = stats.mannwhitneyu(x, y, alternative=alternative)
    return float(r.statistic), float(r.pvalue)


def _budget(rec: dict) -> int:
    """The env-step budget the record's sweep ran to (``reproduce.task_grid``'s override, the last one winning)."""
    return [int(o.split("=", 1)[1]) for o in rec["overrides"] if o.startswith("run.total_env_steps=")][-1]


@dataclass(frozen=True)
class Level:
    """The mean final success over seeds of each of ``methods`` lies in ``band``."""
    text: str
    task: str
    methods: tuple[str, ...]
    band: Band
    quote: str = ""

    def needs(self, axis: str) -> tuple[str | None, ...]:
        return self.methods

    def rule(self) -> str:
        return self.band.rule

    def check(self, recs: list[dict]) -> tuple[str, str, bool]:
        finals = [_finals(r) for r in recs]
        stat = ", ".join(f"{m} mean {x.mean():.2f}" for m, x in zip(self.methods, finals))
        ours = "; ".join(_spread(m, x) for m, x in zip(self.methods, finals))
        return stat, ours, all(self.band.lo <= x.mean() <= self.band.hi for x in finals)


@dataclass(frozen=True)
class Better:
    """clfd outperforms each baseline: its final success is greater (one-sided Mann-Whitney U
    across seeds, p < ALPHA) or, where both solve the task (mean final success >= SOLVED), it
    converges in fewer env steps (``Faster``'s test: the paper's ReachV0 advantage over EARLY, which
    also converges to 100 %, is its speed); where ``min_mean`` is given, clfd's mean is at least that."""
    text: str
    task: str
    min_mean: float | None = None
    quote: str = ""

    def needs(self, axis: str) -> tuple[str | None, ...]:
        return ("clfd", *BASELINES)

    def rule(self) -> str:
        return (f"per baseline: one-sided MWU clfd > it on final success, p < {ALPHA}, or both ≥ {SOLVED:.2f} and "
                f"clfd converges faster (median and one-sided MWU, p < {ALPHA})"
                + (f"; clfd mean ≥ {self.min_mean:.2f}" if self.min_mean is not None else ""))

    def check(self, recs: list[dict]) -> tuple[str, str, bool]:
        clfd, *bases = [_finals(r) for r in recs]
        parts, oks = [], []
        for m, b, rec in zip(BASELINES, bases, recs[1:]):
            u, p = _mwu(clfd, b, "greater")
            text, ok = f"vs {m}: U = {u:g}, p = {p:.3g}", p < ALPHA
            if not ok and clfd.mean() >= SOLVED and b.mean() >= SOLVED:
                x, y, u, p = _convergence_test(recs[0], rec)
                mc, me = np.median(x), np.median(y)
                ok = bool(mc < me and p < ALPHA)
                text += f" (both solve it: convergence medians {mc:,.0f} vs {me:,.0f}, U = {u:g}, p = {p:.3g})"
            parts.append(text)
            oks.append(ok)
        ours = "; ".join(_spread(m, x) for m, x in zip(("clfd", *BASELINES), [clfd, *bases]))
        return "; ".join(parts), ours, all(oks) and (self.min_mean is None or clfd.mean() >= self.min_mean)


def _convergence_steps(rec: dict, ceiling: int) -> np.ndarray:
    """Each seed's convergence step, the ``ceiling`` for a seed that never converged."""
    return np.array([ceiling if r["convergence_step"] is None else r["convergence_step"] for r in rec["seeds"].values()],
                    float)


def _convergence_test(a: dict, b: dict) -> tuple[np.ndarray, np.ndarray, float, float]:
    """The seeds' convergence steps of records a and b and the one-sided MWU that a converges
    sooner: (steps a, steps b, U, p); an unconverged seed counts as the larger budget, after every
    converged one."""
    ceiling = max(_budget(a), _budget(b))
    x, y = _convergence_steps(a, ceiling), _convergence_steps(b, ceiling)
    return (x, y, *_mwu(x, y, "less"))


@dataclass(frozen=True)
class Faster:
    """clfd converges in fewer env steps than EARLY, with clfd's curve on the x-axis ``steps``
    (``all`` env steps or ``training`` steps only): its median convergence step is smaller and a
    one-sided Mann-Whitney U test across seeds says so at p < ALPHA. A seed that never converged
    counts as converging at the budget (the larger of the two sweeps'), after every seed that did."""
    text: str
    task: str
    steps: str
    quote: str = ""

    def needs(self, axis: str) -> tuple[str | None, ...]:
        """clfd's record on ``steps`` in a comparison whose budget counted ``axis`` (None: such a
        comparison has none, e.g. all env steps when the budget counted training steps only), and EARLY's."""
        if self.steps == axis:
            return "clfd", "early"
        return (TRAINING_AXIS if self.steps == "training" else None), "early"

    def rule(self) -> str:
        return (f"median convergence step clfd < EARLY and one-sided MWU clfd < EARLY, p < {ALPHA} "
                "(a seed that never converged counts as the budget)")

    def check(self, recs: list[dict]) -> tuple[str, str, bool]:
        steps = [[r["convergence_step"] for r in rec["seeds"].values()] for rec in recs]
        clfd, early, u, p = _convergence_test(*recs)
        mc, me = np.median(clfd), np.median(early)
        pace = f"{abs(1 - mc / me):.1%} {'faster' if mc <= me else 'slower'}"
        stat = f"medians {mc:,.0f} vs {me:,.0f} (clfd {pace}); U = {u:g}, p = {p:.3g}"
        ours = "; ".join(_spread(m, x, ",.0f", f", {sum(s is not None for s in ss)} converged")
                         for m, x, ss in zip(("clfd", "early"), (clfd, early), steps))
        return stat, ours, bool(mc < me and p < ALPHA)


# Section V-A of the paper, in its order, each with the sentence it tests; "outperforms all
# baselines in all 4 tasks" at the end, one row per task.
_REACH_V0_FASTER = "clfd converges ~68.6 % faster than EARLY (~22k vs ~70k env steps)"
_Q_REACH_V0_SPEED = ("our method only consumes around 22 x 10^3 environment steps for convergence, 68.6% faster than "
                     "EARLY that takes about 70 x 10^3 steps to converge")
_Q_REACH_V1 = ("only our method manages to converge to 100% success rate while all the baselines fail to solve the "
               "task")
_Q_PUSH_V0 = ("our method also manages to converge to 100% success rate. By contrast, EARLY only achieves a success "
              "rate around 40%, AWAC converges around 30%, and DDPGfD-BC achieves around 5% success rate")
_Q_PUSH_V1 = ("our method converges to over 90% success rate. By comparison, AWAC only converges around 70% success "
              "rate, EARLY achieves around 40% success rate, DDPGfD-BC fails to solve the task")
CLAIMS = (
    Level("clfd and EARLY converge to 100 %", "reach_v0", ("clfd", "early"), at_least(SOLVED),
          "both our method and EARLY converge to 100% success rate"),
    Faster(f"{_REACH_V0_FASTER}; clfd on all env steps", "reach_v0", "all", _Q_REACH_V0_SPEED),
    Faster(f"{_REACH_V0_FASTER}; clfd on training steps only", "reach_v0", "training", _Q_REACH_V0_SPEED),
    Level("AWAC only achieves ~40 %", "reach_v0", ("awac",), near(0.40), "AWAC only achieves 40% success rate"),
    Level("DDPGfD-BC fails", "reach_v0", ("ddpgfd_bc",), at_most(FAILS), "DDPGfD-BC fails to solve the task"),
    Better("only clfd converges to 100 %", "reach_v1", min_mean=ONLY_SOLVES, quote=_Q_REACH_V1),
    Level("all the baselines fail", "reach_v1", BASELINES, at_most(FAILS), _Q_REACH_V1),
    Level("clfd converges to 100 %", "push_v0", ("clfd",), at_least(SOLVED), _Q_PUSH_V0),
    Level("EARLY ~40 %", "push_v0", ("early",), near(0.40), _Q_PUSH_V0),
    Level("AWAC ~30 %", "push_v0", ("awac",), near(0.30), _Q_PUSH_V0),
    Level("DDPGfD-BC ~5 %", "push_v0", ("ddpgfd_bc",), near(0.05), _Q_PUSH_V0),
    Level("clfd converges to over 90 %", "push_v1", ("clfd",), at_least(0.90), _Q_PUSH_V1),
    Level("AWAC ~70 %", "push_v1", ("awac",), near(0.70), _Q_PUSH_V1),
    Level("EARLY ~40 %", "push_v1", ("early",), near(0.40), _Q_PUSH_V1),
    Level("DDPGfD-BC fails", "push_v1", ("ddpgfd_bc",), at_most(FAILS), _Q_PUSH_V1),
    *(Better("clfd outperforms all baselines", task, quote="our method outperforms all other baselines in all 4 tasks")
      for task in ("reach_v0", "reach_v1", "push_v0", "push_v1")),
)


def verdicts(records: dict[tuple[str, str], dict], axis: str = "all") -> list[dict]:
    """Each claim checked against ``records`` ((task, method) -> ``reproduce.seed_record``, with
    ``reproduce.with_training_axis``' rows), whose clfd budget counted ``axis`` (``all`` or ``training``)."""
    rows = []
    for c in CLAIMS:
        keys = c.needs(axis)
        missing = [k for k in keys if (c.task, k) not in records]
        row = {"claim": c.text, "quote": c.quote, "task": c.task,
               "methods": "; ".join(k or "clfd on all env steps" for k in keys), "rule": c.rule()}
        if missing:
            names = "; ".join(k or "clfd on all env steps (a --budget-axis all comparison)" for k in missing)
            row.update(statistic="", ours=f"no record of {names}", verdict=NOT_RUN)
        else:
            stat, ours, ok = c.check([records[(c.task, k)] for k in keys])
            row.update(statistic=stat, ours=ours, verdict=REPRODUCED if ok else NOT_REPRODUCED)
        rows.append(row)
    return rows


def claims_table(records: dict[tuple[str, str], dict], axis: str = "all") -> str:
    """``verdicts`` as Markdown: a count of the verdicts, the thresholds, one row per claim."""
    rows = verdicts(records, axis)
    counts = ", ".join(f"{sum(r['verdict'] == v for r in rows)} {v}" for v in (REPRODUCED, NOT_REPRODUCED, NOT_RUN))
    lines = [f"The paper's simulation claims (Section V-A, 10 seeds): {counts}, of {len(rows)}. Final success is the "
             f"mean over seeds; \"100 %\" reads as ≥ {SOLVED:.2f}, \"fails\" as ≤ {FAILS:.2f}, \"~X %\" as within "
             f"±{BAND * 100:.0f} percentage points of X; comparisons are one-sided Mann-Whitney U tests across seeds "
             f"(scipy.stats.mannwhitneyu), significant at p < {ALPHA}. Budget axis: {axis}.", "",
             "| claim | task | methods | rule | statistic | ours (mean ± std over seeds, n) | verdict | the paper's words |",
             "|---|---|---|---|---|---|---|---|"]
    lines += [f"| {r['claim']} | {r['task']} | {r['methods']} | {r['rule']} | {r['statistic']} | {r['ours']} | "
              f"{r['verdict']} | \"{r['quote']}\" |" for r in rows]
    return "\n".join(lines) + "\n"


def cost_table(records: dict[tuple[str, str], dict]) -> str:
    """One row per sweep (``records`` without ``reproduce.with_training_axis``' rows, which re-read a
    sweep): its device, compile and run wall time as the sweep recorded them, the env steps its seeds
    simulated (each seed's final env step, summed) per second of running, and that rate over
    ``ORIGINAL_STACK_ENV_STEPS_PER_S``; then the totals."""
    lines = ["| sweep | device | compile (s) | run (s) | env steps (all seeds) | env steps / s | "
             f"vs the original stack (~{ORIGINAL_STACK_ENV_STEPS_PER_S} env steps / s, 2-core CPU) |",
             "|---|---|---|---|---|---|---|"]
    total = np.zeros(3)
    for (task, method), rec in records.items():
        steps = sum(r["env_steps"] for r in rec["seeds"].values())
        row = np.array([rec["plan"]["compile_s"], rec["wall_s"], steps])
        total += row
        lines.append(f"| {task}_{method} | {rec['plan']['device']} | " + _cost_cells(row))
    lines.append("| all | | " + _cost_cells(total))
    return ("Time and cost per sweep (env steps as the budget counts them; evaluation-protocol roll-outs are not "
            "counted):\n\n" + "\n".join(lines) + "\n")


def _cost_cells(row: np.ndarray) -> str:
    compile_s, run_s, steps = row
    rate = steps / run_s
    return f"{compile_s:.0f} | {run_s:.0f} | {steps:,.0f} | {rate:,.0f} | {rate / ORIGINAL_STACK_ENV_STEPS_PER_S:,.1f}x |"
