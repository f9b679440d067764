"""Every claim across all the evidence, on report.md's first screen: one table and one forest
plot (`results/figures/verdicts.png`); README.md's results block is the same table
(`readme_block`).

The rows come from `analysis.verdicts.evidence_rows`; each cell's text and the verdict from
`analysis.evidence`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from stsmc.pipeline.analysis.evidence import (
    HALF,
    STUDIES,
    STUDY_TITLES,
    TESTS,
    VERDICT_RULE,
    Evidence,
    Tuned,
    tests_caption,
)
from stsmc.pipeline.report.common import escape_cell


def verdict_table_markdown(rows: Sequence[Evidence], figure: str | None) -> list[str]:
    """The table (and the forest plot under it) as report.md's first section."""
    from stsmc.pipeline.studies.tune.decisions import POOL_RULE

    header = ["claim", "single run (default)", *(STUDY_TITLES[s] for s in STUDIES), "verdict"]
    lines = ["## Every claim across all the evidence", "",
             "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    moving = []
    for row in rows:
        single = ("—" if row.single is None else
                  f"[{row.single}]({row.single_link})" + tests_caption(TESTS["single"]))
        cells = [escape_cell(row.claim), single,
                 *(row.shares[s].text() for s in STUDIES), f"**{row.verdict}**"]
        lines.append("| " + " | ".join(cells) + " |")
        tuned = row.shares["tuned"]
        if isinstance(tuned, Tuned) and tuned.entry is not None and tuned.entry.get("still_moves"):
            moving.append(f"{row.claim} ({_moved(tuned.entry)})")
    lines += ["", f"Verdict: {VERDICT_RULE} Shares are k/n of the scenarios (sweep) or setups "
              "(tuned: the sampled setups only; near the paper: every evaluated setup within the "
              "calibration's distance) where the claim holds, with the exact (Clopper–Pearson) "
              f"95 % interval. Tuned budgets: {POOL_RULE}; a setup where a controller reaches no "
              "trial within the budget is counted apart, and k/n is among the setups where all "
              "reach it. The posterior's P is the weighted share of the inference's posterior "
              "setups (its particles, all within ε of Tables 1–2) where the claim holds, among "
              "those where it is decided, with the Wilson 95 % interval at their effective sample "
              "size n_eff. *Fixed by the tables*: the claim's outcome is a function of the 12 "
              "cells the distance to the paper reads, so near the paper and given the tables its "
              "share measures the distance, not the claim (method §13).", ""]
    if moving:
        lines += ["Convergence in trials: from the first 48 to all 64 trials of every search, the "
                  "tuned share still moves by more than 0.1 at some budget decided on ≥ 10 setups "
                  "for " + "; ".join(moving) + ". A shorter search's matched trial off the full "
                  "search's front has no certain re-run, so its n is smaller (k/n with 16, 32, "
                  "48, 64 trials: [Tuned with the same budget](#tuned-with-the-same-budget)).", ""]
    if figure is not None:
        lines += [f"![Every claim across all the evidence: shares and posterior probabilities "
                  f"with 95 % intervals]({figure})",
                  ""]
    return lines


def _moved(entry: Mapping[str, Any]) -> str:
    """The budget whose share moved most from the last but one trial count to the last."""
    counts = sorted(entry["convergence"], key=int)
    before, after = entry["convergence"][counts[-2]], entry["convergence"][counts[-1]]
    pairs = [(b, a) for b, a in zip(before, after) if b["n"] >= 10 and a["n"] >= 10]
    if not pairs:
        return "—"
    b, a = max(pairs, key=lambda p: abs(p[0]["k"] / p[0]["n"] - p[1]["k"] / p[1]["n"]))
    return (f"p{a['percentile']}: {b['k']}/{b['n']} with {counts[-2]} trials, {a['k']}/{a['n']} "
            f"with {counts[-1]}")


README_START = "<!-- verdicts:start -->"
README_END = "<!-- verdicts:end -->"


def readme_block(report_text: str, report_path: str = "results/report.md",
                 results: str = "results") -> str:
    """README.md's results block: report.md's first section (the table, its note and figure)
    with its links made relative to the repository's top (`report_path`, `results`)."""
    import re

    lines = report_text.splitlines()
    start = lines.index("## Every claim across all the evidence")
    end = next((i for i in range(start + 1, len(lines)) if lines[i].startswith("## ")), len(lines))
    body = "\n".join(lines[start + 1:end]).strip("\n")
    body = re.sub(r"\]\(#", f"]({report_path}#", body)
    body = re.sub(r"\]\((figures|tune|sweep|calibration|inference)/", rf"]({results}/\1/", body)
    return f"{README_START}\n{body}\n{README_END}"


def write_readme_block(readme: Path, report_text: str) -> bool:
    """Replace the block between README_START and README_END in `readme` by `readme_block`
    (atomically); False if unchanged. ValueError (one line) when the markers are missing."""
    from stsmc.pipeline.analysis.metrics import atomic_write_text

    text = readme.read_text(encoding="utf-8")
    if README_START not in text or README_END not in text:
        raise ValueError(f"{readme}: no {README_START} … {README_END} block to write the table into")
    before, rest = text.split(README_START, 1)
    _, after = rest.split(README_END, 1)
    new = before + readme_block(report_text) + after
    if new == text:
        return False
    atomic_write_text(readme, new)
    return True


def forest_plot(rows: Sequence[Evidence], path: Path) -> None:
    """Each claim a row, each kind of evidence a marker at its share (the posterior: its
    probability) with its interval, the single run at 1 (holds) or 0 (fails), a line at ½; the
    row's verdict on the right."""
    import textwrap

    from matplotlib.figure import Figure

    from stsmc.pipeline.report.figures import save_figure

    markers = {"sweep": ("o", "tab:blue"), "tuned": ("s", "tab:orange"), "near": ("D", "tab:green"),
               "posterior": ("^", "tab:purple")}
    height = 0.62 * len(rows) + 2.1
    figure = Figure(figsize=(11, height))
    axis = figure.subplots()
    offsets = {"single": -0.3, "sweep": -0.15, "tuned": 0.0, "near": 0.15, "posterior": 0.3}
    labelled: set[str] = set()
    for i, row in enumerate(rows):
        y = len(rows) - 1 - i
        if row.single in ("reproduced", "not reproduced"):
            x = 1.0 if row.single == "reproduced" else 0.0
            axis.plot([x], [y + offsets["single"]], "x", color="k", ms=7,
                      label=None if "single" in labelled else "single run (holds: 1, fails: 0)")
            labelled.add("single")
        for study in STUDIES:
            share = row.shares[study]
            if isinstance(share, Tuned) and share.curve:
                decided = [p for p in share.curve if p.get("n")]
                if not decided:
                    continue
                marker, colour = markers[study]
                values = [p["share"] for p in decided]
                y0 = y + offsets[study]
                axis.plot([min(values), max(values)], [y0, y0], "-", color=colour, lw=2.5,
                          alpha=0.6)
                axis.plot([decided[0]["share"]], [y0], "<", color=colour, ms=5)
                axis.plot([decided[-1]["share"]], [y0], ">", color=colour, ms=5,
                          label=None if study in labelled else
                          "tuned: share from the lowest (◀) to the highest (▶) budget")
                labelled.add(study)
                continue
            if share.ci95 is None:
                continue
            marker, colour = markers[study]
            low, high = share.ci95
            axis.errorbar([share.share], [y + offsets[study]],
                          xerr=[[max(0.0, share.share - low)], [max(0.0, high - share.share)]],
                          fmt=marker,
                          color=colour, ms=5, capsize=2, lw=1,
                          label=None if study in labelled else STUDY_TITLES[study])
            labelled.add(study)
        short = row.verdict.split(":")[0].split(";")[0].split(" (")[0]
        axis.text(1.02, y, textwrap.fill(short, 20),
                  transform=axis.get_yaxis_transform(), va="center",
                  fontsize=9, fontweight="bold")
    axis.axvline(HALF, color="grey", ls="--", lw=1)
    axis.set_yticks(range(len(rows)),
                    [textwrap.fill(r.claim, 44) for r in reversed(rows)], fontsize=8)
    axis.set_xlim(-0.05, 1.05)
    axis.set_ylim(-0.6, len(rows) - 0.4)
    axis.set_xlabel("share of scenarios / setups where the claim holds (posterior: its "
                    "probability), with its 95 % interval")
    axis.grid(True, axis="x", alpha=0.3)
    if labelled:  # no study and no single-run verdict: an empty plot says so in its rows
        axis.legend(loc="lower center", bbox_to_anchor=(0.5, 1.0), ncol=3, fontsize=8,
                    frameon=False)
    figure.suptitle("Every claim across all the evidence (verdict on the right)")
    # the legend's two rows (five kinds of evidence) and the title above the axes
    figure.subplots_adjust(left=0.3, right=0.83, top=1 - 1.05 / height, bottom=0.75 / height)
    save_figure(figure, path)
