"""Study analysis: the paper's per-participant metrics and the clfd-vs-EARLY comparison.

    python -m clfd_jax.study.analysis study/P* --out study/analysis

Per participant (one session folder each, ``clfd_jax.study.session``): human time, failed
attempts, NASA-TLX scales, the phases' success rates; per metric, Shapiro-Wilk in each group, then
a pooled-variance t-test (the paper's t(24)) if both pass, else Mann-Whitney U, two-sided. The
metrics' definitions and the files written: docs/HUMAN_STUDY.md, "Analysis".
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import pathlib
import sys
from typing import Any

import numpy as np
from scipy import stats

from clfd_jax.study.session import GROUPS, TLX

ALPHA = 0.05
METRICS = (
    ("human_time_min", "human time for the guided demos (min)"),
    ("session_time_min", "phase-2 time incl. training between queries (min)"),
    ("failed_attempts", "failed demonstration attempts"),
    *((f"tlx_{k}", f"NASA-TLX {k}") for k, *_ in TLX),
    ("pre_success", "pre-guidance success rate (phase 1)"),
    ("post_success", "post-guidance teaching efficacy (phase 3)"),
    ("success_increment", "success-rate increment (phase 3 - phase 1)"),
    ("transfer_success", "transfer success rate (phase 4)"),
)


class SessionError(ValueError):
    """A session folder that lacks what the analysis needs."""


def _json(path: pathlib.Path, what: str, fix: str) -> Any:
    if not path.exists():
        raise SessionError(f"{path.parent}: no {path.name} ({what}); {fix}")
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as e:
        raise SessionError(f"{path}: not valid JSON ({e})") from None


def participant(folder: str | pathlib.Path) -> dict[str, Any]:
    """The metrics of one session folder."""
    root = pathlib.Path(folder)
    if not root.is_dir():
        raise SessionError(f"{root} is not a folder")
    meta = _json(root / "session.json", "the session's metadata", "is this a session folder of clfd_jax.study.session?")
    if meta.get("group") not in GROUPS:
        raise SessionError(f"{root}/session.json: group {meta.get('group')!r} is not one of {GROUPS}")
    redo = f"finish the session: python -m clfd_jax.study.session run --participant {meta.get('participant')} " \
           f"--group {meta['group']} --out {root}"
    log = root / "phase2" / "run" / "human_queries.jsonl"
    if not log.exists():
        raise SessionError(f"{root}: no phase2/run/human_queries.jsonl (the guided demos); {redo}")
    rows = [json.loads(line) for line in log.read_text().splitlines() if line.strip()]
    n = meta["demos_per_phase"]
    done = sum(r["success"] for r in rows)
    if done < n:
        raise SessionError(f"{log}: {done} successful guided demos, the session needs {n}; {redo}")
    timing = _json(root / "phase2" / "timing.json", "phase-2 timing", redo)
    tlx = _json(root / "phase2" / "questionnaire.json", "the NASA-TLX answers", redo)
    results = _json(root / "results.json", "the per-phase policies' success rates",
                    f"train them: python -m clfd_jax.study.session train {root}")
    out: dict[str, Any] = {"participant": meta["participant"], "group": meta["group"]}
    out["human_time_min"] = sum(r["human_s"] for r in rows) / 60.0
    out["session_time_min"] = timing["session_s"] / 60.0
    out["failed_attempts"] = int(sum(r["failed_attempts"] for r in rows))
    for k, *_ in TLX:
        if f"tlx_{k}" not in tlx:
            raise SessionError(f"{root}/phase2/questionnaire.json lacks tlx_{k}")
        out[f"tlx_{k}"] = float(tlx[f"tlx_{k}"])
    for name, phase in (("pre_success", 1), ("post_success", 3), ("transfer_success", 4)):
        if f"phase{phase}" not in results:
            raise SessionError(f"{root}/results.json has no phase{phase} policy; train it: "
                               f"python -m clfd_jax.study.session train {root}")
        out[name] = float(results[f"phase{phase}"]["final_success"])
    out["success_increment"] = out["post_success"] - out["pre_success"]
    return out


def describe(x) -> dict[str, float]:
    x = np.asarray(x, float)
    q25, med, q75 = np.percentile(x, [25, 50, 75])
    return {"n": len(x), "median": med, "q25": q25, "q75": q75, "mean": x.mean(),
            "sd": x.std(ddof=1) if len(x) > 1 else math.nan}


def compare(a, b) -> dict[str, Any]:
    """Shapiro-Wilk per group, then a t-test (both normal) or Mann-Whitney U, two-sided."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    if len(a) < 3 or len(b) < 3:
        raise ValueError(f"each group needs >= 3 participants for Shapiro-Wilk, got {len(a)} and {len(b)}")

    def shapiro(x):
        if np.ptp(x) == 0:  # constant data: not normal (scipy warns and returns nan)
            return 0.0
        return float(stats.shapiro(x).pvalue)

    pa, pb = shapiro(a), shapiro(b)
    if pa > ALPHA and pb > ALPHA:
        r = stats.ttest_ind(a, b, equal_var=True)
        test, stat, p, df = "t-test", float(r.statistic), float(r.pvalue), len(a) + len(b) - 2
    else:
        r = stats.mannwhitneyu(a, b, alternative="two-sided")
        test, stat, p, df = "Mann-Whitney U", float(r.statistic), float(r.pvalue), None
    return {"shapiro_p": (pa, pb), "test": test, "statistic": stat, "p": p, "df": df}


def analyse(folders, out: str | pathlib.Path, groups=GROUPS) -> list[dict[str, Any]]:
    out = pathlib.Path(out)
    out.mkdir(parents=True, exist_ok=True)
    people = [participant(f) for f in folders]
    ids = [p["participant"] for p in people]
    dup = sorted({i for i in ids if ids.count(i) > 1})
    if dup:
        raise SessionError(f"participants appear twice: {dup}")
    with open(out / "participants.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(people[0]))
        w.writeheader()
        w.writerows(people)
    g1, g2 = groups
    rows = []
    for key, label in METRICS:
        a = [p[key] for p in people if p["group"] == g1]
        b = [p[key] for p in people if p["group"] == g2]
        c = compare(a, b)
        da, db = describe(a), describe(b)
        rows.append({"metric": key, "label": label, **{f"{g1}_{k}": v for k, v in da.items()},
                     **{f"{g2}_{k}": v for k, v in db.items()}, "shapiro_p_" + g1: c["shapiro_p"][0],
                     "shapiro_p_" + g2: c["shapiro_p"][1], "test": c["test"], "statistic": c["statistic"],
                     "df": c["df"], "p": c["p"]})
    with open(out / "comparison.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    (out / "comparison.md").write_text(markdown(rows, groups, len(people)))
    figures(people, out, groups)
    return rows


def _fmt(x) -> str:
    return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.3g}"


def markdown(rows, groups, n) -> str:
    g1, g2 = groups
    lines = [f"# User study: {g1} vs {g2} (N = {n})", "",
             "Median [IQR] per group; Shapiro-Wilk p per group; then a pooled t-test if both pass "
             f"(alpha {ALPHA}), else Mann-Whitney U; two-sided.", "",
             f"| metric | {g1} median [IQR] | {g2} median [IQR] | Shapiro p ({g1} / {g2}) | test | statistic | p |",
             "|---|---|---|---|---|---|---|"]
    for r in rows:
        stat = (f"t({r['df']}) = {r['statistic']:.2f}" if r["test"] == "t-test" else f"U = {r['statistic']:.1f}")
        lines.append(
            f"| {r['label']} | {_fmt(r[g1 + '_median'])} [{_fmt(r[g1 + '_q25'])}, {_fmt(r[g1 + '_q75'])}] "
            f"| {_fmt(r[g2 + '_median'])} [{_fmt(r[g2 + '_q25'])}, {_fmt(r[g2 + '_q75'])}] "
            f"| {_fmt(r['shapiro_p_' + g1])} / {_fmt(r['shapiro_p_' + g2])} | {r['test']} | {stat} | {r['p']:.3g} |")
    return "\n".join(lines) + "\n"


def figures(people, out: pathlib.Path, groups) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = {
        "fig_teaching.png": ["human_time_min", "failed_attempts"],
        "fig_workload.png": [f"tlx_{k}" for k, *_ in TLX],
        "fig_adaptivity_transfer.png": ["success_increment", "post_success", "transfer_success"],
    }
    labels = dict(METRICS)
    for name, keys in panels.items():
        fig, axes = plt.subplots(1, len(keys), figsize=(3.2 * len(keys), 3.4), squeeze=False)
        for ax, key in zip(axes[0], keys):
            data = [[p[key] for p in people if p["group"] == g] for g in groups]
            ax.boxplot(data)
            ax.set_xticks(range(1, len(groups) + 1), groups)
            for i, d in enumerate(data, 1):
                ax.scatter(np.full(len(d), i) + np.linspace(-0.08, 0.08, len(d)), d, s=10, alpha=0.6)
            ax.set_title(labels[key], fontsize=8)
        fig.tight_layout()
        fig.savefig(out / name, dpi=120)
        plt.close(fig)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("sessions", nargs="+", help="session folders (one per participant)")
    p.add_argument("--out", required=True, help="folder for the table and the figures")
    a = p.parse_args(argv)
    try:
        rows = analyse(a.sessions, a.out)
    except (SessionError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    print((pathlib.Path(a.out) / "comparison.md").read_text())
    del rows
    return 0


if __name__ == "__main__":
    sys.exit(main())
