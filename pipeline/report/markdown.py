"""report.md: the verdicts, findings, tables and figures assembled in one Markdown file, with
the runs' parameters and gains (their rules beside them), the errata of the paper followed, and
the metric definitions."""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from typing import Any

from stsmc.pipeline.analysis.claims import UNUSABLE_RULE, Verdict
from stsmc.pipeline.analysis.metrics import run_key
from stsmc.pipeline.interfaces import CONDITION_NAMES, PAPER_CONTROLLER_NAMES, RunLog
from stsmc.pipeline.report.common import MISSING, RunKey, escape_cell, provenance_line
from stsmc.pipeline.report.findings import findings_markdown
from stsmc.pipeline.report.tables import Table


def _flatten(value: Any, prefix: str = "") -> list[tuple[str, str]]:
    """Nested dict/list → [(dotted.path, `_compact` value)], lists of scalars on one line."""
    if isinstance(value, Mapping):
        rows: list[tuple[str, str]] = []
        for key in value:
            rows += _flatten(value[key], f"{prefix}.{key}" if prefix else str(key))
        return rows or [(prefix, "{}")]
    if isinstance(value, list | tuple) and any(
        isinstance(v, Mapping | list | tuple) for v in value
    ):
        rows = []
        for index, item in enumerate(value):
            rows += _flatten(item, f"{prefix}[{index}]")
        return rows or [(prefix, "[]")]
    return [(prefix, _compact(value))]


def _compact(value: Any) -> str:
    """A leaf for a parameter table: floats to 5 significant digits (exact values are in the
    logs and metrics.json), strings bare, anything else as JSON."""
    if isinstance(value, float):
        return f"{value:.5g}"
    if isinstance(value, str):
        return value
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_compact(item) for item in value) + "]"
    return json.dumps(value, ensure_ascii=False, default=str)


def _key_value_table(value: Any) -> str:
    rows = _flatten(value)
    if not rows:
        return "_(none)_"
    lines = ["| parameter | value |", "|---|---|"]
    lines += [f"| `{escape_cell(key)}` | {escape_cell(text)} |" for key, text in rows]
    return "\n".join(lines)


def _grouped_by_content(items: Sequence[tuple[str, Any]]) -> list[tuple[list[str], Any]]:
    """Group (label, value) pairs with identical values, keeping first-seen order."""
    groups: dict[str, tuple[list[str], Any]] = {}
    for label, value in items:
        key = json.dumps(value, sort_keys=True, default=str)
        groups.setdefault(key, ([], value))[0].append(label)
    return list(groups.values())


def _gains_table(gains: Any) -> str:
    """Gains as | gain | value | rule |; the rule text comes from a `rules` mapping inside the
    gains dict (keyed by the gain's dotted path, or by the path without its controller prefix),
    rules matching no gain are listed at the end."""
    if not isinstance(gains, Mapping):
        return _key_value_table(gains)
    rules = gains.get("rules")
    rules = dict(rules) if isinstance(rules, Mapping) else {}
    values = {key: value for key, value in gains.items() if key != "rules" or not rules}
    lines = ["| gain | value | rule |", "|---|---|---|"]
    used: set[str] = set()
    for path, text in _flatten(values):
        rule_key = next((k for k in (path, path.split(".", 1)[-1]) if k in rules), None)
        if rule_key is not None:
            used.add(rule_key)
        rule = str(rules[rule_key]) if rule_key is not None else ""
        lines.append(f"| `{escape_cell(path)}` | {escape_cell(text)} | {escape_cell(rule)} |")
    for key, rule in rules.items():
        if key not in used:
            lines.append(f"| `{escape_cell(str(key))}` | | {escape_cell(str(rule))} |")
    return "\n".join(lines)


def _run_label(log: RunLog) -> str:
    return "/".join(run_key(log))


def _parameters_section(logs: Sequence[RunLog]) -> list[str]:
    """The resolved parameters and gains from the logs' metadata, once if all runs agree."""
    lines = ["## Parameters", ""]
    groups = _grouped_by_content([(_run_label(log), log.metadata.get("params")) for log in logs])
    for labels, value in groups:
        if len(groups) > 1:
            lines += [f"Runs {', '.join(labels)}:", ""]
        lines += [_key_value_table(value), ""]
    lines += ["### Controller gains", ""]
    groups = _grouped_by_content([(_run_label(log), log.metadata.get("gains")) for log in logs])
    for labels, value in groups:
        if len(groups) > 1:
            lines += [f"Runs {', '.join(labels)}:", ""]
        lines += [_gains_table(value), ""]
    return lines


ERRATA = """\
## Errata followed (docs/method.md)

- **Eq. 8 vs eq. 13**: the brackets of U_eq are inconsistent between the two; implemented the
  consistent form U_eq = M₀(q)(q̈_d − α(x̂₂ − q̇_d)) + C₀(q, x̂₂)x̂₂ + g₀(q) (method §4).
- **Eq. 14–16 (observer)**: sgn(X̂₁ − X̂₂) subtracts a velocity from a position; implemented
  the 3rd-order super-twisting observer on the output error e₁ = q − ẑ₁ with the gains and form
  listed under the controller gains above (method §4).
- **Eq. 24/26 (super-twisting)**: the signs of Λ are printed inconsistently; implemented
  Ṡ = −K_C|S|^½ sgn S + Λ + (λ − λ̂), Λ̇ = −K sgn S (method §4).
- **Eq. 27 (HOSTSMC gains)**: a condition for a perturbation bounded by δ|S|^½ (eq. 30), which
  vanishes on the surface; λ − λ̂ does not, and eq. 27 then gives K below the perturbation's
  rate and a limit cycle. The gains follow method §4's rule K_C = 1.5√C, K = 1.1C unless
  `controllers.hostsmc.rule` says eq27 (see the controller gains above).
- **Eq. 33**: prints 0.4312 where eq. 32 and the arm (a₂ = d₄ = 0.4318 m) have 0.4318; the
  forward kinematics used for e_p use 0.4318.
- **Eq. 32–34, joint convention**: they are written for a mirror-image joint convention
  (q₁, q₂, q₃ of opposite sign to the toolbox's/Drake's), so they are evaluated at
  (−q₁, −q₂, −q₃, q₄, q₅, q₆); p is then the arm's wrist centre (rotated by Rx(π)) up to a
  constant 1.61 mm from the two parameter sets' lengths, and e_p the real wrist-centre error.
- **Abstract**: its "4.9 % and 2 %" improvements do not follow from Tables 1–2 (see the
  improvements table); the improvements the tables imply are reported instead.
"""

METRIC_DEFINITIONS = """\
## Metric definitions

- e_p(t) = ‖p_d(t) − p(t)‖ (eq. 35) with p the output position of the paper's FK (eq. 32–34 in
  its joint convention, see the errata) [m].
- RMS error = sqrt(mean_t e_p²) (Table 1); average error = mean_t e_p (Table 2); both over all
  logged samples of the run, reaching phase included.
- Torque total variation = Σ_k |τ_{k+1} − τ_k| / duration, mean over joints [N·m/s].
- Torque HF power share = power of the mean-removed, Hann-windowed torque above the cut-off /
  its total power, pooled over joints [0–1].
- Reaching time = first time after which |S_i| ≤ band for all joints and all later samples [s].
- Observer errors = RMS over samples and joints of ẑ₂ − q̇ [rad/s] and ẑ₃ − λ [rad/s²]
  (absent for TSMC). Non-finite values are `null` in metrics.json.
- "t ≥ T₀" (steady state, T₀ = `report.steady_state_from_s`): the same e_p errors, RMS joint
  error, torque total variation and HF share over the samples with t ≥ T₀ only (metrics
  `*_steady*`; absent if the run is shorter). Share before T₀ = Σ_{t<T₀} e_p² / Σ_t e_p².
- max |λ|/Γ = max over samples and joints of |λ_i|/Γ_i, with Γ the bound in the log's gains
  (computed along the reference); max |ẑ₃ − λ|/δ = max over t ≥ T₀ and joints of
  |ẑ₃,i − λ_i|/δ_i. Above 1, the rule's assumption did not hold in closed loop.
"""


def report_markdown(
    logs: Sequence[RunLog],
    metrics: Mapping[str, Any],
    tables: Sequence[Table],
    figures: Mapping[str, list[tuple[str, str]]],
    verdicts: Sequence[Verdict],
    unavailable: Mapping[RunKey, str],
    *,
    sweep_section: Sequence[str] | None = None,
    calibration_section: Sequence[str] | None = None,
    inference_section: Sequence[str] | None = None,
    tuned_section: Sequence[str] | None = None,
    baselines_section: Sequence[str] | None = None,
    evidence: Sequence[Any] | None = None,
    evidence_figure: str | None = None,
) -> str:
    """report.md's text; `figures` as write_figures returns them ({condition: [(caption, file
    name)]}), runs in `unavailable` flagged at the top; `sweep_section` (lines of
    `studies.markdown.sweep_section_markdown`) right after the single-run verdicts, then
    `calibration_section` (`calibrate.markdown.calibration_section_markdown`), then
    `inference_section` (`infer.markdown.inference_section_markdown`), then
    `tuned_section` (lines of `studies.tuned.tuned_section_markdown`), then `baselines_section`
    ("Against the textbook baselines", `report.baselines.baselines_section_markdown`);
    `evidence` (`report.verdicts.evidence_rows`) first, as the table of every claim across all
    the evidence, with `evidence_figure` (its forest plot) under it."""
    provenance = metrics["provenance"]
    lines = [
        "# stsmc: reproduction of HOSTSMC vs ESMC vs TSMC (PUMA 560)",
        "",
        provenance_line(provenance),
        "",
    ]
    for (controller, condition), why in unavailable.items():
        lines.append(f"> **⚠ {controller}/{condition} {why}** — excluded from the verdicts.")
    present = {(c, k) for c in PAPER_CONTROLLER_NAMES for k in metrics.get(c, {})}
    missing = [
        f"{c}/{k}" for k in CONDITION_NAMES for c in PAPER_CONTROLLER_NAMES if (c, k) not in present
    ]
    if missing:
        lines.append(f"> **Missing runs:** {', '.join(missing)} (shown as {MISSING}).")
    if unavailable or missing:
        lines.append("")
    if evidence is not None:
        from stsmc.pipeline.analysis.verdict_table import verdict_table_markdown

        lines += verdict_table_markdown(evidence, evidence_figure)

    lines += [
        "## Verdicts on the paper's claims",
        "",
        "| claim | verdict | numbers |",
        "|---|---|---|",
    ]
    for verdict in verdicts:
        cells = [verdict.claim, f"**{verdict.outcome}**", verdict.details]
        lines.append("| " + " | ".join(escape_cell(cell) for cell in cells) + " |")
    lines += ["", UNUSABLE_RULE, ""]
    if sweep_section:
        lines += [*sweep_section, ""]
    if calibration_section:
        lines += [*calibration_section, ""]
    if inference_section:
        lines += [*inference_section, ""]
    if tuned_section:
        lines += [*tuned_section, ""]
    if baselines_section:
        lines += [*baselines_section, ""]
    lines += findings_markdown(metrics, unavailable)

    for table in tables:
        files = (
            f"Files: [tables/{table.name}.md](tables/{table.name}.md), "
            f"[tables/{table.name}.csv](tables/{table.name}.csv)"
        )
        lines += [f"## {table.title}", "", table.markdown_body(), "", files, ""]

    lines += ["## Figures", ""]
    for condition, items in figures.items():
        lines += [f"### {condition.capitalize()} condition", ""]
        for caption, file_name in items:
            lines += [f"**{caption}**", "", f"![{caption}, {condition}](figures/{file_name})", ""]

    lines += ["## 3-D replays", "",
              "Open in a browser, no server needed (made by `stsmc reproduce` / `dvc repro` with "
              "`stsmc replay`; not in git):", ""]
    for condition in figures:
        lines.append(f"- [{condition.capitalize()}: TSMC, ESMC, HOSTSMC side by side]"
                     f"(replays/{condition}.html)")
    lines.append("")
    lines += _parameters_section(logs)
    lines += [ERRATA, METRIC_DEFINITIONS]
    return "\n".join(lines).rstrip() + "\n"

