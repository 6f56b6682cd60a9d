"""The paper's simulation claims (Section V-A, 10 seeds) as data, each checked against the
reproduction's records, and what each sweep of the reproduction cost.

``claims_table(records, axis)``: a tally and one Markdown row per claim (rule, statistic, our
numbers, verdict and its reason); ``cost_table(records)``: one row per sweep (wall time, env steps
/ s, against the original stack's); ``python -m clfd_jax.reproduce`` appends both to
``reproduction.md``. One rule per kind of sentence (``Converges``, ``OnlyConverges``, ``Level``,
``Better``, ``Faster``; docs/ARCHITECTURE.md, ``claims.py``). Where the seed counts (``smallest_p``)
or a budget below what the claim needs (``Converges.needs``) cannot decide a claim, its verdict is
``undecidable here``, never ``not reproduced``; what a short budget can decide still decides. A
claim whose records are not all there is ``not yet run``, unless the records present already
contradict it: then it is ``not reproduced``.
"""

from __future__ import annotations

import functools
import itertools
import math
from dataclasses import dataclass, field
from typing import Mapping, NamedTuple

import numpy as np
from scipy import stats as sps

from clfd_jax import methods
from clfd_jax.analysis import stats
from clfd_jax.analysis.stats import TRAINING_AXIS
from envs import tasks as task_records

# "100 %": the level a curve converges to, at least 0.95 (one evaluation episode in 20 missed);
# one threshold for every claim that says 100 %.
SOLVED = 0.95
# "fails" / "~0 %": a mean final success over seeds of at most 0.1 (2 of 20 evaluation episodes),
# the level below which a curve has not converged to anything (``stats.FAILED_LEVEL``).
FAILS = stats.FAILED_LEVEL
# "~X %": the paper gives these levels without a spread, read off curves of 10 seeds; a mean within
# ±15 percentage points of X counts as that level.
BAND = 0.15
# Significance level of every one-sided test across seeds.
ALPHA = 0.05
# The grid the seeds' curves are read on for their mean curve (the evaluation cadence, run.eval_every).
MEAN_CURVE_EVERY = 1_000
# Splits of the pooled seeds enumerated exactly up to this many; above it, random ones (seeded).
EXACT_SPLITS = 2_000_000
# The authors' original stack (PyTorch, panda-gym) measured on a 2-core CPU: its training loop
# runs ~14 env steps/s.
ORIGINAL_STACK_ENV_STEPS_PER_S = 14

REPRODUCED, NOT_REPRODUCED, UNDECIDABLE, NOT_RUN = "reproduced", "not reproduced", "undecidable here", "not yet run"
VERDICTS = (REPRODUCED, NOT_REPRODUCED, UNDECIDABLE, NOT_RUN)
# The methods the paper compares clfd with: those that declare themselves so (``Method.baseline``).
BASELINES = tuple(name for name, m in methods.REGISTRY.items() if m.baseline)
W = stats.CONVERGENCE_WINDOW


class Part(NamedTuple):
    """One decided piece of a claim: its verdict and, unless reproduced, why."""
    verdict: str
    reason: str = ""


def combine(parts: list[Part]) -> Part:
    """A claim of several parts: not reproduced if any part is (those parts' reasons), else
    undecidable if any part is (theirs), else reproduced; of no part (none had its records), not yet run."""
    if not parts:
        return Part(NOT_RUN)
    for v in (NOT_REPRODUCED, UNDECIDABLE):
        reasons = [p.reason for p in parts if p.verdict == v]
        if reasons:
            return Part(v, "; ".join(dict.fromkeys(r for r in reasons if r)))
    return Part(REPRODUCED)


def _present(names, recs: list[dict | None]) -> list[tuple[str, dict]]:
    """The (name, record) pairs whose record is there (a missing one is None)."""
    return [(m, r) for m, r in zip(names, recs) if r is not None]


@functools.lru_cache(maxsize=16)
def _splits(n: int, m: int) -> np.ndarray:
    """Every choice of n of n + m pooled positions, one row each."""
    return np.array(list(itertools.combinations(range(n + m), n)), dtype=np.int16)


def smallest_p(n: int, m: int) -> float:
    """The smallest one-sided p a permutation test of n seeds against m can give: one split of
    the C(n + m, n) is the most extreme (with ties in the data it is larger still)."""
    return 1.0 / math.comb(n + m, n)


def exact_u_test(x, y, alternative: str) -> tuple[float, float]:
    """Mann-Whitney U of x against y (ties count half) and its one-sided p (``greater``: x larger,
    ``less``: x smaller) over every split of the pooled values into groups of these sizes, ties
    at mid-ranks: exact with ties, where scipy's exact method assumes none and its normal
    approximation gave p = 0.038 at 3 seeds against 3, below the 0.05 no split attains. Above
    ``EXACT_SPLITS`` splits, ``scipy.stats.permutation_test`` on 99,999 random ones."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    n, m = len(x), len(y)
    ranks = sps.rankdata(np.concatenate([x, y]))
    u = ranks[:n].sum() - n * (n + 1) / 2
    if math.comb(n + m, n) <= EXACT_SPLITS:
        us = ranks[_splits(n, m)].sum(axis=1) - n * (n + 1) / 2
        p = np.mean(us >= u - 1e-9) if alternative == "greater" else np.mean(us <= u + 1e-9)
    else:
        p = sps.permutation_test((ranks[:n], ranks[n:]), lambda a, b, axis: a.sum(axis), vectorized=True,
                                 permutation_type="independent", alternative=alternative, n_resamples=99_999,
                                 rng=np.random.default_rng(0)).pvalue
    return float(u), float(p)


def _seeds_undecided(n: int, m: int) -> Part | None:
    """Undecidable by the seed counts alone: no split of n against m reaches p < ALPHA."""
    p = smallest_p(n, m)
    if p >= ALPHA:
        return Part(UNDECIDABLE, f"{n} vs {m} seeds: the smallest attainable one-sided p is {p:.3g}, not < {ALPHA}")
    return None


def _finals(rec: dict) -> np.ndarray:
    return np.array([r["final_success"] for r in rec["seeds"].values()], float)


def _spread(label: str, x: np.ndarray, fmt: str = ".2f", note: str = "") -> str:
    return f"{label} {x.mean():{fmt}} ± {x.std():{fmt}} (n={len(x)}{note})"


def budget(rec: dict) -> int:
    """The env-step budget the record's sweep ran to (``reproduce.task_grid``'s override, the last one winning)."""
    return [int(o.split("=", 1)[1]) for o in rec["overrides"] if o.startswith("run.total_env_steps=")][-1]


def mean_curve(rec: dict) -> tuple[np.ndarray, np.ndarray]:
    """The seeds' mean success on a grid every ``MEAN_CURVE_EVERY`` env steps, up to the shortest
    seed's last evaluation (each seed's last evaluation at or before each grid step)."""
    seeds = list(rec["seeds"].values())
    end = min(r["env_steps_curve"][-1] for r in seeds)
    grid = np.arange(0, end + 1, MEAN_CURVE_EVERY, dtype=float)
    curves = np.stack([stats.success_at(r["env_steps_curve"], r["success_curve"], grid) for r in seeds])
    keep = ~np.isnan(curves).all(axis=0)
    return grid[keep], np.nanmean(curves[:, keep], axis=0)


def _seeds_converged(rec: dict) -> int:
    return sum(r["convergence_step"] is not None for r in rec["seeds"].values())


def _converged_spreads(have: list[tuple[str, dict]]) -> str:
    return "; ".join(_spread(m, _finals(r), note=f", {_seeds_converged(r)} seeds converged") for m, r in have)


def convergence(rec: dict, level: float) -> tuple[bool, str]:
    """Whether the record's mean curve converges at ``level`` or above, and the statistic's words."""
    grid, curve = mean_curve(rec)
    t, got = stats.convergence_step(grid, curve), stats.converged_level(grid, curve)
    if t is None:
        return False, "mean curve not converged"
    return bool(stats.at_least(got, level)), f"mean curve converged at {t:,} to {got:.2f}"


def _need_text(need: int, why: str) -> str:
    return f"{need:,} needed ({why})" if why else f"{need:,} needed"


def _short(rec: dict, need: int) -> bool:
    return budget(rec) < need


@dataclass(frozen=True)
class Level:
    """The mean final success over seeds of each of ``methods`` lies in ``band`` (at the sweep's budget)."""
    text: str
    task: str
    methods: tuple[str, ...]
    band: Band
    quote: str = ""

    def needs(self, axis: str) -> tuple[str | None, ...]:
        return self.methods

    def rule(self) -> str:
        return self.band.rule

    def check(self, recs: list[dict | None]) -> tuple[str, str, Part]:
        """The statistic, our numbers and the verdict of the methods whose record is there (None: missing)."""
        have = [(m, r, _finals(r)) for m, r in _present(self.methods, recs)]
        stat = ", ".join(f"{m} mean {x.mean():.2f}" for m, _, x in have)
        ours = "; ".join(_spread(m, x) for m, _, x in have)
        parts = [Part(REPRODUCED) if self.band.holds(x.mean()) else
                 Part(NOT_REPRODUCED, f"{m} mean {x.mean():.2f} outside [{self.band.lo:.2f}, {self.band.hi:.2f}] "
                                      f"at {budget(r):,} env steps")
                 for m, r, x in have]
        return stat, ours, combine(parts)


class Band(NamedTuple):
    """The interval [lo, hi] the mean final success over seeds must lie in, and how the table says it."""
    lo: float
    hi: float
    rule: str

    def holds(self, x: float) -> bool:
        return bool(stats.at_least(x, self.lo) and stats.at_most(x, self.hi))


def at_most(x: float) -> Band:
    return Band(0.0, x, f"mean final success ≤ {x:.2f}")


def near(x: float) -> Band:
    lo, hi = max(0.0, x - BAND), min(1.0, x + BAND)
    return Band(lo, hi, f"~{x:.0%}: mean final success in [{lo:.2f}, {hi:.2f}] (±{BAND * 100:.0f} points)")


def _task_need(task: str) -> tuple[int, str]:
    return task_records.TASKS[task].budget, "the paper states no step: the task's reproduction budget"


@dataclass(frozen=True)
class Converges:
    """Each of ``methods`` converges to ``level`` or above: its mean curve over seeds converges
    (``stats.convergence_step``) and the level it holds from there is at least ``level``. A method
    whose curve did not get there, with its sweep's budget below ``steps[method]`` (env steps: the
    paper's convergence step plus the window; absent: the task's reproduction budget), is
    undecidable."""
    text: str
    task: str
    methods: tuple[str, ...]
    level: float = SOLVED
    quote: str = ""
    steps: Mapping[str, tuple[int, str]] = field(default_factory=dict)

    def needs(self, axis: str) -> tuple[str | None, ...]:
        return self.methods

    def need(self, method: str) -> tuple[int, str]:
        return self.steps.get(method) or _task_need(self.task)

    def rule(self) -> str:
        return f"mean curve over seeds converges (within 5 % over 10k env steps, to the end) at ≥ {self.level:.2f}"

    def part(self, method: str, rec: dict) -> tuple[str, Part]:
        """One method's statistic and verdict."""
        ok, words = convergence(rec, self.level)
        stat = f"{method}: {words}"
        if ok:
            return stat, Part(REPRODUCED)
        need, why = self.need(method)
        if _short(rec, need):  # (a curve converged below the level may still rise in a longer run)
            return stat, Part(UNDECIDABLE, f"{method} not converged at ≥ {self.level:.2f} in a budget of "
                                           f"{budget(rec):,} < {_need_text(need, why)}")
        return stat, Part(NOT_REPRODUCED, f"{method} not converged at ≥ {self.level:.2f} by {budget(rec):,} env steps")

    def check(self, recs: list[dict | None]) -> tuple[str, str, Part]:
        """The statistic, our numbers and the verdict of the methods whose record is there (None: missing)."""
        have = _present(self.methods, recs)
        decided = [self.part(m, r) for m, r in have]
        return "; ".join(w for w, _ in decided), _converged_spreads(have), combine([p for _, p in decided])


@dataclass(frozen=True)
class OnlyConverges:
    """clfd converges to ``SOLVED`` (``Converges``' rule) and no baseline does. A baseline that did
    not converge decides only with its sweep at the budget the claim needs (the task's reproduction
    budget: the paper states no step); one that converged decides at any budget."""
    text: str
    task: str
    quote: str = ""

    def needs(self, axis: str) -> tuple[str | None, ...]:
        return ("clfd", *BASELINES)

    def rule(self) -> str:
        return f"clfd's mean curve converges at ≥ {SOLVED:.2f} and no baseline's does"

    def check(self, recs: list[dict | None]) -> tuple[str, str, Part]:
        """The statistic, our numbers and the verdict of clfd's part and each baseline's whose
        record is there (None: missing)."""
        stat, parts = [], []
        if recs[0] is not None:
            words, clfd = Converges(self.text, self.task, ("clfd",)).part("clfd", recs[0])
            stat, parts = [words], [clfd]
        need, why = _task_need(self.task)
        for m, rec in _present(BASELINES, recs[1:]):
            ok, w = convergence(rec, SOLVED)
            stat.append(f"{m}: {w}")
            if ok:
                parts.append(Part(NOT_REPRODUCED, f"{m} converges too ({w})"))
            elif _short(rec, need):
                parts.append(Part(UNDECIDABLE,
                                  f"{m} not converged in a budget of {budget(rec):,} < {_need_text(need, why)}"))
            else:
                parts.append(Part(REPRODUCED))
        return "; ".join(stat), _converged_spreads(_present(("clfd", *BASELINES), recs)), combine(parts)


def _convergence_steps(rec: dict, ceiling: float) -> np.ndarray:
    """Each seed's convergence step, the ``ceiling`` for a seed that never converged."""
    return np.array([ceiling if r["convergence_step"] is None else r["convergence_step"]
                     for r in rec["seeds"].values()],
                    float)


def faster_test(a: dict, b: dict, need_b: tuple[int, str] | None = None,
                name_b: str = "the other") -> tuple[str, Part, np.ndarray, np.ndarray]:
    """Whether record a's seeds converge sooner than b's: medians and a one-sided exact U test,
    an unconverged seed counting as the larger budget, after every converged one. Where b's budget
    is below ``need_b`` (env steps, why) and the test fails, it is run again with b's unconverged
    seeds after every seed of a (the best case that budget leaves open): failing there too, it is
    not reproduced; else undecidable. ``name_b`` names b in the reason. Returns (statistic, part,
    steps a, steps b)."""
    ceiling = max(budget(a), budget(b))
    x, y = _convergence_steps(a, ceiling), _convergence_steps(b, ceiling)
    mx, my = np.median(x), np.median(y)
    u, p = exact_u_test(x, y, "less")
    stat = f"medians {mx:,.0f} vs {my:,.0f}, U = {u:g}, p = {p:.3g}"
    open_b = np.array([r["convergence_step"] is None for r in b["seeds"].values()])
    short = need_b is not None and _short(b, need_b[0]) and open_b.any()
    budget_reason = (f"{open_b.sum()} of {len(y)} {name_b} seeds not converged in a budget of "
                     f"{budget(b):,} < {_need_text(*need_b)}" if short else "")
    if (seeds := _seeds_undecided(len(x), len(y))) is not None:
        return stat, Part(UNDECIDABLE, "; ".join(r for r in (seeds.reason, budget_reason) if r)), x, y
    if mx < my and p < ALPHA:
        return stat, Part(REPRODUCED), x, y
    if short:
        best = np.where(open_b, ceiling + 1, y)  # b's open seeds converging after every seed of a
        if mx < np.median(best) and exact_u_test(x, best, "less")[1] < ALPHA:
            return stat, Part(UNDECIDABLE, budget_reason), x, y
    return stat, Part(NOT_REPRODUCED, f"not sooner: {stat}"), x, y


@dataclass(frozen=True)
class Better:
    """clfd outperforms each baseline: its final success is greater (one-sided exact U test across
    seeds, p < ALPHA) or, where both converge to 100 % (``Converges``' rule), it converges in fewer
    env steps (``Faster``'s test: the paper's ReachV0 advantage over EARLY, which also converges to
    100 %, is its speed). ``steps``: env steps a baseline's convergence needs (``Converges.steps``)."""
    text: str
    task: str
    quote: str = ""
    steps: Mapping[str, tuple[int, str]] = field(default_factory=dict)

    def needs(self, axis: str) -> tuple[str | None, ...]:
        return ("clfd", *BASELINES)

    def rule(self) -> str:
        return (f"per baseline: one-sided exact U test clfd > it on final success, p < {ALPHA}, or both converge at "
                f"≥ {SOLVED:.2f} and clfd converges sooner (median and one-sided exact U test, p < {ALPHA})")

    def check(self, recs: list[dict | None]) -> tuple[str, str, Part]:
        """The statistic, our numbers and the verdict of each baseline whose record is there
        (None: missing), none without clfd's."""
        if recs[0] is None:
            return "", "", combine([])
        texts, parts = [], []
        clfd = _finals(recs[0])
        for m, rec in _present(BASELINES, recs[1:]):
            b = _finals(rec)
            u, p = exact_u_test(clfd, b, "greater")
            text = f"vs {m}: U = {u:g}, p = {p:.3g}"
            if (seeds := _seeds_undecided(len(clfd), len(b))) is not None:
                part = seeds
            elif p < ALPHA:
                part = Part(REPRODUCED)
            elif convergence(recs[0], SOLVED)[0] and convergence(rec, SOLVED)[0]:
                stat, part, _, _ = faster_test(recs[0], rec, self.steps.get(m), m)
                text += f" (both converge: convergence {stat})"
                part = part if part.verdict != NOT_REPRODUCED else Part(NOT_REPRODUCED, f"not above {m}: p = {p:.3g}, "
                                                                                       f"and {part.reason}")
            else:
                part = Part(NOT_REPRODUCED, f"not above {m}: p = {p:.3g}")
            texts.append(text)
            parts.append(part)
        ours = "; ".join(_spread(m, _finals(r)) for m, r in _present(("clfd", *BASELINES), recs))
        return "; ".join(texts), ours, combine(parts)


@dataclass(frozen=True)
class Faster:
    """clfd converges in fewer env steps than EARLY, with clfd's curve on the x-axis ``steps``
    (``all`` env steps or ``training`` steps only): its median convergence step is smaller and a
    one-sided exact U test across seeds says so at p < ALPHA. A seed that never converged counts
    as converging at the budget (the larger of the two sweeps'), after every seed that did;
    ``early_needs``: the env steps EARLY's convergence needs (``faster_test``)."""
    text: str
    task: str
    steps: str
    quote: str = ""
    early_needs: tuple[int, str] | None = None

    def needs(self, axis: str) -> tuple[str | None, ...]:
        """clfd's record on ``steps`` in a comparison whose budget counted ``axis`` (None: such a
        comparison has none, e.g. all env steps when the budget counted training steps only), and EARLY's."""
        if self.steps == axis:
            return "clfd", "early"
        return (TRAINING_AXIS if self.steps == "training" else None), "early"

    def rule(self) -> str:
        return (f"median convergence step clfd < EARLY and one-sided exact U test clfd < EARLY, p < {ALPHA} "
                "(a seed that never converged counts as the budget)")

    def check(self, recs: list[dict | None]) -> tuple[str, str, Part]:
        """The statistic, our numbers and the verdict; with either record missing (None), no part."""
        if None in recs:
            return "", "", combine([])
        steps = [[r["convergence_step"] for r in rec["seeds"].values()] for rec in recs]
        stat, part, clfd, early = faster_test(*recs, self.early_needs, "early")
        mc, me = np.median(clfd), np.median(early)
        pace = f"clfd {abs(1 - mc / me):.1%} {'faster' if mc <= me else 'slower'}"
        means = "; ".join(f"{m} {convergence(r, 0.0)[1]}" for m, r in zip(("clfd", "early"), recs))
        ours = "; ".join(_spread(m, x, ",.0f", f", {sum(s is not None for s in ss)} converged")
                         for m, x, ss in zip(("clfd", "early"), (clfd, early), steps))
        return f"{stat} ({pace}); {means}", ours, part


# Section V-A of the paper, in its order, each with the sentence it tests; "outperforms all
# baselines in all 4 tasks" at the end, one row per task. The env steps a convergence needs where
# the paper gives its step: that step plus the 10k-step window.
_REACH_V0_STEPS = {"clfd": (22_000 + W, "the paper's ~22k convergence plus the 10k window"),
                   "early": (70_000 + W, "EARLY's ~70k convergence in the paper plus the 10k window")}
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
    Converges("clfd and EARLY converge to 100 %", "reach_v0", ("clfd", "early"), SOLVED,
              "both our method and EARLY converge to 100% success rate", _REACH_V0_STEPS),
    Faster(f"{_REACH_V0_FASTER}; clfd on all env steps", "reach_v0", "all", _Q_REACH_V0_SPEED,
           _REACH_V0_STEPS["early"]),
    Faster(f"{_REACH_V0_FASTER}; clfd on training steps only", "reach_v0", "training", _Q_REACH_V0_SPEED,
           _REACH_V0_STEPS["early"]),
    Level("AWAC only achieves ~40 %", "reach_v0", ("awac",), near(0.40), "AWAC only achieves 40% success rate"),
    Level("DDPGfD-BC fails", "reach_v0", ("ddpgfd_bc",), at_most(FAILS), "DDPGfD-BC fails to solve the task"),
    OnlyConverges("only clfd converges to 100 %", "reach_v1", _Q_REACH_V1),
    Level("all the baselines fail", "reach_v1", BASELINES, at_most(FAILS), _Q_REACH_V1),
    Converges("clfd converges to 100 %", "push_v0", ("clfd",), SOLVED, _Q_PUSH_V0),
    Level("EARLY ~40 %", "push_v0", ("early",), near(0.40), _Q_PUSH_V0),
    Level("AWAC ~30 %", "push_v0", ("awac",), near(0.30), _Q_PUSH_V0),
    Level("DDPGfD-BC ~5 %", "push_v0", ("ddpgfd_bc",), near(0.05), _Q_PUSH_V0),
    Converges("clfd converges to over 90 %", "push_v1", ("clfd",), 0.90, _Q_PUSH_V1),
    Level("AWAC ~70 %", "push_v1", ("awac",), near(0.70), _Q_PUSH_V1),
    Level("EARLY ~40 %", "push_v1", ("early",), near(0.40), _Q_PUSH_V1),
    Level("DDPGfD-BC fails", "push_v1", ("ddpgfd_bc",), at_most(FAILS), _Q_PUSH_V1),
    *(Better("clfd outperforms all baselines", task, "our method outperforms all other baselines in all 4 tasks",
             _REACH_V0_STEPS if task == "reach_v0" else {})
      for task in ("reach_v0", "reach_v1", "push_v0", "push_v1")),
)


def verdicts(records: dict[tuple[str, str], dict], axis: str = "all") -> list[dict]:
    """Each claim checked against ``records`` ((task, method) -> ``reproduce.seed_record``, with
    ``reproduce.with_training_axis``' rows), whose clfd budget counted ``axis`` (``all`` or ``training``).
    A claim with a record missing is not yet run, unless the parts its records present decide are
    not reproduced: then it is not reproduced, its reason saying what it was decided without."""
    rows = []
    for c in CLAIMS:
        keys = c.needs(axis)
        recs = [records.get((c.task, k)) for k in keys]
        missing = [k or "clfd on all env steps (a --budget-axis all comparison)" for k, r in zip(keys, recs)
                   if r is None]
        row = {"claim": c.text, "quote": c.quote, "task": c.task,
               "methods": "; ".join(k or "clfd on all env steps" for k in keys), "rule": c.rule()}
        stat, ours, part = c.check(recs)
        if missing and part.verdict != NOT_REPRODUCED:
            names = "; ".join(missing)
            row.update(statistic="", ours=f"no record of {names}", verdict=NOT_RUN, reason=f"no record of {names}")
        else:
            note = f"; decided without {', '.join(missing)}" if missing else ""
            row.update(statistic=stat, ours=ours, verdict=part.verdict, reason=part.reason + note)
        rows.append(row)
    return rows


def tally(rows: list[dict]) -> str:
    """The count of each verdict: "1 reproduced, 4 not reproduced, 2 undecidable here, 12 not yet run, of 19"."""
    return ", ".join(f"{sum(r['verdict'] == v for r in rows)} {v}" for v in VERDICTS) + f", of {len(rows)}"


def claims_table(records: dict[tuple[str, str], dict], axis: str = "all") -> str:
    """``verdicts`` as Markdown: a count of the verdicts, the thresholds, one row per claim."""
    rows = verdicts(records, axis)
    lines = [f"The paper's simulation claims (Section V-A, 10 seeds): {tally(rows)}. \"Converges to X\": the mean "
             f"curve over seeds converges (within 5 % over 10k env steps, held to the end) at ≥ X, \"100 %\" "
             f"reading as {SOLVED:.2f}; \"fails\": mean final success ≤ {FAILS:.2f}; \"~X %\": within "
             f"±{BAND * 100:.0f} percentage points of X; comparisons: one-sided exact permutation tests of the "
             f"Mann-Whitney U statistic across seeds (ties at mid-ranks), significant at p < {ALPHA}. \"Undecidable "
             f"here\": the seed counts cannot reach p < {ALPHA}, or a convergence did not come within a budget below "
             f"what the claim needs. Budget axis: {axis}.", "",
             "| claim | task | methods | rule | statistic | ours (mean ± std over seeds, n) | verdict | why "
             "| the paper's words |",
             "|---|---|---|---|---|---|---|---|---|"]
    lines += [f"| {r['claim']} | {r['task']} | {r['methods']} | {r['rule']} | {r['statistic']} | {r['ours']} | "
              f"{r['verdict']} | {r['reason']} | \"{r['quote']}\" |" for r in rows]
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
    return (f"{compile_s:.0f} | {run_s:.0f} | {steps:,.0f} | {rate:,.0f} | "
            f"{rate / ORIGINAL_STACK_ENV_STEPS_PER_S:,.1f}x |")
