"""Report folder: files, tables against the paper, verdicts, atomicity (hand-built RunLogs)."""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from stsmc.pipeline.analysis import paper
from stsmc.pipeline.analysis.claims import (
    CHATTERING_RANKING,
    ERROR_RANKING,
    HOSTSMC_INSENSITIVITY,
    OUTCOMES,
    decide_claim,
    evaluate_claims,
)
from stsmc.pipeline.interfaces import CONDITION_NAMES, CONTROLLER_NAMES, RunLog
from stsmc.pipeline.report.common import steady_state_start
from stsmc.pipeline.report.figures import write_figures
from stsmc.pipeline.report.findings import findings_markdown
from stsmc.pipeline.report.install import OWNED_ENTRIES, write_report
from stsmc.pipeline.report.tables import paper_comparison_table

TS = 1e-3  # s
NUM_SAMPLES = 501  # 0.5 s: enough for every metric, keeps the 14 figures fast
CUTOFF_HZ = 50.0
BAND = 0.01  # rad/s
# relative: the committed text numbers (the tables' CSV, metrics.json) carry 6 significant
# digits (metrics.TEXT_SIGNIFICANT_DIGITS), so a value read back is within half a unit of the
# 6th digit: ≤ 5e-6 relative
ROUND_OFF = 5e-6
# Error scale [m] and chattering amplitude [N·m] per controller: HOSTSMC < ESMC < TSMC.
ERROR_SCALE = {"tsmc": 0.08, "esmc": 0.04, "hostsmc": 0.03}
CHATTER = {"tsmc": 5.0, "esmc": 2.0, "hostsmc": 0.5}
UNCERTAIN_FACTOR = {"tsmc": 1.3, "esmc": 1.2, "hostsmc": 1.01}  # HOSTSMC +1 %: "nearly" holds
T0 = 0.25  # s, steady-state start: samples 0…249 before it, 250…500 (251) from it on
STEADY_FACTOR = 0.1  # e_p from T₀ on = 0.1 × e_p before it, for every run
# Whole-run RMS of an e_p that is s before T₀ and 0.1·s after: s·sqrt((250 + 251·0.01)/501).
WHOLE_RUN_RMS_FACTOR = np.sqrt((250 + 251 * STEADY_FACTOR**2) / NUM_SAMPLES)
# Designed bounds in the logs' gains: Γ, δ [rad/s²] per joint.
GAMMA = [10.0] * 6
RESIDUAL = [1.0] * 6

FIGURE_STEMS = (
    "joint_positions", "joint1_position", "torques", "joint1_torque", "position_error",
    "position_error_log", "torque_spectrum", "sliding_joint1",
)  # fmt: skip


def make_log(controller: str, condition: str, *, num_samples: int = NUM_SAMPLES) -> RunLog:
    t = np.arange(num_samples) * TS
    q_d = np.sin(np.pi * t / 3)[:, None] + np.arange(6) * 0.1
    scale = ERROR_SCALE[controller] * (
        UNCERTAIN_FACTOR[controller] if condition == "uncertain" else 1
    )
    q = q_d + scale * np.exp(-t)[:, None]
    p_d = np.column_stack([np.cos(q_d[:, 0]), np.sin(q_d[:, 0]), np.zeros(num_samples)])
    # e_p = scale before T₀ and STEADY_FACTOR·scale from T₀ on, exactly
    p = p_d + np.where(t < T0, scale, STEADY_FACTOR * scale)[:, None] * np.array([1.0, 0.0, 0.0])
    chatter = CHATTER[controller] * np.where(np.arange(num_samples) % 2 == 0, 1.0, -1.0)
    tau = 10.0 * q + chatter[:, None]
    observer = None if controller == "tsmc" else np.zeros((num_samples, 6))
    # λ: none when certain; Γ/2 when uncertain, and for TSMC 2Γ on joint 3 once (λ/Γ = 2).
    lambda_true = np.zeros_like(q)
    if condition == "uncertain":
        lambda_true += 5.0
        if controller == "tsmc":
            lambda_true[400, 2] = 20.0
    # Observer residual ẑ₃ − λ: δ/2 (ESMC), and HOSTSMC 3δ on joint 2 once after T₀.
    z3 = None
    if observer is not None:
        z3 = lambda_true + 0.5
        if controller == "hostsmc":
            z3[300, 1] = lambda_true[300, 1] + 3.0
    return RunLog(
        t=t, q=q, q_d=q_d, qdot=np.zeros_like(q), qdot_d=np.zeros_like(q), tau=tau,
        sliding=(q - q_d) * np.exp(-5 * t)[:, None], velocity_estimate=np.zeros_like(q),
        lambda_true=lambda_true, p=p, p_d=p_d, z1=observer, z2=observer, z3=z3,
        metadata={
            "controller": controller, "condition": condition,
            "params": {"simulation": {"duration": 0.5, "control_period": TS},
                       "uncertainty": {"payload_mass": 2.0, "friction": [5.8, 9.5]}},
            "gains": {"bounds": {"gamma": GAMMA, "residual": RESIDUAL},
                      "tsmc": {"switching_gain": [1.0, 2.0]},
                      "rules": {"tsmc.switching_gain": "K_ω = 1.2·Γ (eq. 8/11)"}},
            "package_version": "0.1.0", "git_revision": "abc123", "params_hash": "feedbeef",
            "status": "ok", "message": "",
        },
    )  # fmt: skip


def all_logs() -> list[RunLog]:
    return [make_log(c, k) for c in CONTROLLER_NAMES for k in CONDITION_NAMES]


def snapshot(folder: Path) -> dict[str, str]:
    """Relative path → sha256 of every file under `folder`."""
    return {
        str(path.relative_to(folder)): hashlib.sha256(path.read_bytes()).hexdigest()
        for path in sorted(folder.rglob("*"))
        if path.is_file()
    }


@pytest.fixture(scope="module")
def full_report(tmp_path_factory) -> tuple[Path, dict]:
    out_dir = tmp_path_factory.mktemp("results") / "report"
    messages: list[str] = []
    metrics = write_report(
        all_logs(), out_dir, chattering_cutoff_hz=CUTOFF_HZ, reaching_band=BAND,
        steady_state_from_s=T0, progress=messages.append,
    )  # fmt: skip
    assert messages[0] == "metrics" and any("figure" in m for m in messages)
    return out_dir, metrics


def test_report_writes_every_file(full_report):
    out_dir, _ = full_report
    tables = {
        f"tables/{name}.{ext}"
        for name in (
            "table1_rms_error", "table2_average_error", "table3_improvements",
            "table4_beyond_paper",
        )
        for ext in ("md", "csv")
    }  # fmt: skip
    figures = {f"figures/{stem}_{k}.png" for stem in FIGURE_STEMS for k in CONDITION_NAMES}
    figures.add("figures/verdicts.png")  # every claim across the evidence (report.verdicts)
    assert set(snapshot(out_dir)) == {"metrics.json", "report.md"} | tables | figures
    assert not [p for p in out_dir.parent.iterdir() if p.name.startswith(".")]  # no temp left


def test_without_figures_the_other_files_are_the_same_and_figures_stay(full_report, tmp_path):
    """`write_report(figures=False)` (`stsmc report --no-figures`): metrics.json, tables/ and
    report.md byte for byte those drawn with figures (report.md links the same figures), no
    figures/; into a folder that has figures/, they are left as they are."""
    import shutil

    out_dir, _ = full_report
    drawn = snapshot(out_dir)
    bare = tmp_path / "bare"
    write_report(all_logs(), bare, chattering_cutoff_hz=CUTOFF_HZ, reaching_band=BAND,
                 steady_state_from_s=T0, figures=False)
    assert snapshot(bare) == {k: v for k, v in drawn.items() if not k.startswith("figures/")}
    again = tmp_path / "again"
    shutil.copytree(out_dir, again)
    (again / "figures" / "torques_certain.png").write_bytes(b"not redrawn")
    before = snapshot(again)
    write_report(all_logs(), again, chattering_cutoff_hz=CUTOFF_HZ, reaching_band=BAND,
                 steady_state_from_s=T0, figures=False)
    assert snapshot(again) == before


def test_table1_has_paper_values_ours_and_ratio(full_report):
    out_dir, metrics = full_report
    table = pd.read_csv(out_dir / "tables/table1_rms_error.csv", comment="#").set_index(
        "controller"
    )
    for controller in CONTROLLER_NAMES:
        for condition in CONDITION_NAMES:
            published = paper.PAPER_RMS_ERROR_M[controller][condition]
            ours = metrics[controller][condition]["rms_error_m"]
            row = table.loc[controller]
            assert row[f"{condition}_paper_m"] == published  # exact: repr round trip
            assert row[f"{condition}_ours_m"] == pytest.approx(ours, rel=ROUND_OFF)
            assert row[f"{condition}_ratio"] == pytest.approx(ours / published, rel=ROUND_OFF)
            steady = metrics[controller][condition]["rms_error_steady_m"]
            assert row[f"{condition}_ours_steady_m"] == pytest.approx(steady, rel=ROUND_OFF)
    assert table.loc["hostsmc", "paper_name"] == "STSMC"
    # e_p is known in these logs: TSMC certain 0.08 m before T₀, 0.008 m after.
    assert table.loc["tsmc", "certain_ours_m"] == pytest.approx(
        0.08 * WHOLE_RUN_RMS_FACTOR, rel=ROUND_OFF
    )
    assert table.loc["tsmc", "certain_ours_steady_m"] == pytest.approx(0.008, rel=ROUND_OFF)
    # The ratio stays on the whole-run value (what the paper reports), not the steady one.
    assert table.loc["tsmc", "certain_ratio"] == pytest.approx(
        0.08 * WHOLE_RUN_RMS_FACTOR / 0.07653, rel=ROUND_OFF
    )
    assert list(table.columns[1:5]) == [
        "certain_paper_m", "certain_ours_m", "certain_ours_steady_m", "certain_ratio",
    ]  # fmt: skip
    markdown = (out_dir / "tables/table1_rms_error.md").read_text()
    for value in ("0.07653", "0.09834", "0.04143", "0.04915", "0.02912", "0.02926"):
        assert value in markdown
    assert "params_hash `feedbeef`" in markdown and "git_revision `abc123`" in markdown
    assert "| certain: ours (whole run) [m] | certain: ours, t ≥ 0.25 s [m] |" in markdown
    csv_text = (out_dir / "tables/table1_rms_error.csv").read_text()
    assert "# package_version: 0.1.0\n" in csv_text and "# params_hash: feedbeef\n" in csv_text
    table2 = (out_dir / "tables/table2_average_error.md").read_text()
    for value in ("0.05967", "0.07340", "0.03901", "0.04415", "0.02701", "0.02734"):
        assert value in table2


def test_paper_implied_improvements():
    implied = paper.paper_implied_improvements()
    # Printed as −61.95 %: 100·(0.02912 − 0.07653)/0.07653 = −61.9496 %; round-off only.
    assert implied["rms_error_m"]["tsmc"]["certain"] == pytest.approx(-61.9496, abs=1e-4)
    assert implied["rms_error_m"]["esmc"]["uncertain"] == pytest.approx(
        100 * (0.02926 - 0.04915) / 0.04915, rel=ROUND_OFF
    )
    assert implied["average_error_m"]["tsmc"]["uncertain"] == pytest.approx(-62.752, abs=1e-3)
    # None of the implied changes is anywhere near the abstract's 4.9 % or 2 %.
    changes = [v for by_b in implied.values() for by_c in by_b.values() for v in by_c.values()]
    assert min(abs(v) for v in changes) > 25.0
    sensitivity = paper.paper_uncertainty_sensitivity_percent()
    assert sensitivity["rms_error_m"]["hostsmc"] == pytest.approx(0.4808, abs=1e-4)


def test_improvements_table_has_paper_and_ours(full_report):
    out_dir, _ = full_report
    table = pd.read_csv(out_dir / "tables/table3_improvements.csv", comment="#")
    row = table[(table.metric == "rms_error_m") & (table.condition == "certain")].iloc[0]
    assert row.vs_tsmc_paper_pct == pytest.approx(-61.9496, abs=1e-4)
    # Ours: (0.03 − 0.08)/0.08 = −62.5 % by construction of the logs.
    assert row.vs_tsmc_ours_pct == pytest.approx(-62.5, rel=1e-9)
    markdown = (out_dir / "tables/table3_improvements.md").read_text()
    assert "-61.95 %" in markdown and "4.9 %" in markdown and "do not follow" in markdown


def test_report_md_verdicts_links_parameters(full_report):
    out_dir, _ = full_report
    text = (out_dir / "report.md").read_text()
    # the single run's own section (the table of every claim across the evidence comes first)
    section = text.split("## Verdicts on the paper's claims")[1].split("\n## ")[0]
    verdict_rows = [line for line in section.splitlines() if line.startswith("| (")]
    assert len(verdict_rows) == 6  # (a), (b), (c), each on the whole run, then t ≥ T₀
    assert all("**reproduced**" in row for row in verdict_rows), verdict_rows
    assert [row[5:].startswith(" t ≥ 0.25 s only:") for row in verdict_rows] == [
        False, True, False, True, False, True,
    ]  # fmt: skip
    assert [row[:4] for row in verdict_rows] == ["| (a", "| (a", "| (b", "| (b", "| (c", "| (c"]
    for stem in FIGURE_STEMS:
        assert f"(figures/{stem}_uncertain.png)" in text
    assert "| `uncertainty.payload_mass` | 2 |" in text
    assert "K_ω = 1.2·Γ (eq. 8/11)" in text  # gain shown with its rule
    assert "0.4318" in text and "Eq. 14–16" in text  # errata
    assert "⚠" not in text.split("## Verdicts")[0]  # nothing diverged, nothing missing
    assert text.index("## Verdicts") < text.index("## Findings") < text.index("## Table 1")


def test_report_findings_from_the_logs(full_report):
    out_dir, metrics = full_report
    findings = (out_dir / "report.md").read_text().split("## Findings")[1].split("\n## ")[0]
    # Share before T₀ = 250·s² / (250·s² + 251·(0.1·s)²) = 0.990060 for every run → "99.0 %".
    share = 250 / (250 + 251 * STEADY_FACTOR**2)
    assert metrics["tsmc"]["certain"]["error_mean_square_share_before_steady"] == pytest.approx(
        share, rel=ROUND_OFF
    )
    assert "TSMC 99.0 % / 99.0 %; ESMC 99.0 % / 99.0 %; HOSTSMC 99.0 % / 99.0 %" in findings
    # TSMC uncertain: λ₃ = 2Γ₃ once (t = 0.4 s); λ = Γ/2 otherwise.
    assert "certain λ ≡ 0 (nominal plant); uncertain 2 — **violated** (> 1 on j3)" in findings
    assert "ESMC certain 0.5 — held, uncertain 0.5 — held" in findings
    assert "HOSTSMC certain 3 — **violated** (> 1 on j2), uncertain 3 — **violated**" in findings


def test_beyond_paper_table_has_steady_chattering_and_bounds(full_report):
    out_dir, metrics = full_report
    table = pd.read_csv(out_dir / "tables/table4_beyond_paper.csv", comment="#")
    table = table.set_index(["controller", "condition"])
    for column in (
        "torque_total_variation_steady_nm_per_s", "torque_hf_power_share_steady",
        "lambda_over_gamma_max", "lambda_error_over_delta_max_steady",
    ):  # fmt: skip
        assert column in table.columns
    # TSMC chatters ±5 N·m every sample: TV = 2·5/Ts = 1e4 N·m/s over t ≥ T₀; the smooth
    # 10·q part moves τ by ≤ 10·1.2e-3 N·m per step (0.12 % of a 10 N·m jump), hence rtol 2e-3.
    assert table.loc[("tsmc", "certain"), "torque_total_variation_steady_nm_per_s"] == (
        pytest.approx(1e4, rel=2e-3)
    )
    assert table.loc[("tsmc", "certain"), "torque_total_variation_steady_nm_per_s"] == (
        pytest.approx(metrics["tsmc"]["certain"]["torque_total_variation_steady_nm_per_s"])
    )  # the CSV carries the metric
    assert table.loc[("tsmc", "uncertain"), "lambda_over_gamma_max"] == pytest.approx(
        2.0, rel=ROUND_OFF
    )
    assert np.isnan(table.loc[("tsmc", "certain"), "lambda_over_gamma_max"])  # λ ≡ 0: empty
    assert table.loc[("hostsmc", "certain"), "lambda_error_over_delta_max_steady"] == (
        pytest.approx(3.0, rel=ROUND_OFF)
    )
    markdown = (out_dir / "tables/table4_beyond_paper.md").read_text()
    assert "max \\|λ\\|/Γ [–]" in markdown  # pipes escaped inside the Markdown table
    assert "τ power share > 50 Hz, t ≥ 0.25 s [–]" in markdown
    tsmc_certain = next(
        line for line in markdown.splitlines() if line.startswith("| TSMC | certain")
    )
    assert tsmc_certain.endswith("| n/a | n/a | n/a | n/a |")  # observer ×2, λ ≡ 0, no observer


def _metric_set(rms=None, tv=None, hf=None, steady_rms=None, t0=None) -> dict:
    """Hand-made all_metrics() dict; defaults satisfy every claim. With `t0` [s] it records
    a steady-state start and carries `_steady` metrics (errors `steady_rms`, default 0.1 ×
    the whole-run ones; chattering as the whole run's)."""
    rms = rms or {"tsmc": (0.08, 0.10), "esmc": (0.04, 0.05), "hostsmc": (0.030, 0.0301)}
    tv = tv or {"tsmc": (900.0, 950.0), "esmc": (300.0, 320.0), "hostsmc": (20.0, 21.0)}
    hf = hf or {"tsmc": (0.3, 0.4), "esmc": (0.1, 0.12), "hostsmc": (0.001, 0.002)}
    steady_rms = steady_rms or {c: tuple(0.1 * v for v in rms[c]) for c in rms}
    result: dict = {"provenance": {"chattering_cutoff_hz": 50.0}}
    if t0 is not None:
        result["provenance"]["steady_state_from_s"] = t0
    for controller in CONTROLLER_NAMES:
        result[controller] = {}
        for index, condition in enumerate(CONDITION_NAMES):
            values = {
                "rms_error_m": rms[controller][index],
                "average_error_m": 0.8 * rms[controller][index],
                "torque_total_variation_nm_per_s": tv[controller][index],
                "torque_hf_power_share": hf[controller][index],
            }
            if t0 is not None:
                values |= {
                    "rms_error_steady_m": steady_rms[controller][index],
                    "average_error_steady_m": 0.8 * steady_rms[controller][index],
                    "torque_total_variation_steady_nm_per_s": tv[controller][index],
                    "torque_hf_power_share_steady": hf[controller][index],
                }
            result[controller][condition] = values
    return result


def outcomes(metrics, **kwargs) -> list[str]:
    return [verdict.outcome for verdict in evaluate_claims(metrics, **kwargs)]


def test_verdicts_in_both_directions():
    assert outcomes(_metric_set()) == ["reproduced"] * 3
    # (a) ESMC beats HOSTSMC in the uncertain condition.
    swapped = _metric_set(rms={"tsmc": (0.08, 0.10), "esmc": (0.04, 0.02), "hostsmc": (0.03, 0.03)})
    assert outcomes(swapped)[0] == "not reproduced"
    # (b) HOSTSMC +10 % under uncertainty: beyond the 5 % threshold; fine with a 20 % one.
    sensitive = _metric_set(
        rms={"tsmc": (0.08, 0.10), "esmc": (0.04, 0.05), "hostsmc": (0.03, 0.033)}
    )
    assert outcomes(sensitive) == ["reproduced", "not reproduced", "reproduced"]
    assert outcomes(sensitive, insensitivity_threshold_pct=20.0)[1] == "reproduced"
    # (c) TSMC chatters least in total variation.
    smooth_tsmc = _metric_set(
        tv={"tsmc": (10.0, 10.0), "esmc": (300.0, 320.0), "hostsmc": (20.0, 21.0)}
    )
    assert outcomes(smooth_tsmc)[2] == "not reproduced"
    details = evaluate_claims(smooth_tsmc)[2].details
    assert "torque total variation, certain: HOSTSMC 20, ESMC 300, TSMC 10 — fails" in details


def test_steady_state_verdict_lines_in_both_directions():
    steady = evaluate_claims(_metric_set(t0=1.0))
    assert [v.outcome for v in steady] == ["reproduced"] * 6
    assert [v.steady_state for v in steady] == [False, True] * 3
    assert all(v.claim.startswith(f"({x}) t ≥ 1 s only") for v, x in zip(steady[1::2], "abc"))
    # After the reaching phase ESMC tracks best and HOSTSMC's error grows 50 % when uncertain:
    # the steady lines fail, the paper's whole-run lines (unchanged numbers) still hold.
    swapped = _metric_set(
        t0=1.0,
        steady_rms={"tsmc": (3e-4, 4e-4), "esmc": (4e-5, 4e-5), "hostsmc": (2e-4, 3e-4)},
    )
    result = evaluate_claims(swapped)
    assert [v.outcome for v in result] == [
        "reproduced", "not reproduced", "reproduced", "not reproduced", "reproduced", "reproduced",
    ]  # fmt: skip
    assert "RMS error, certain: HOSTSMC 0.0002, ESMC 4e-05, TSMC 0.0003 — fails" in (
        result[1].details
    )
    assert "RMS error: HOSTSMC 0.0002 → 0.0003 m = +50.00 % — fails" in result[3].details
    # Steady metrics absent (run shorter than T₀): the second lines are not evaluated.
    short = _metric_set(t0=1.0)
    for name in ("rms_error_steady_m", "average_error_steady_m"):
        del short["esmc"]["uncertain"][name]
    result = evaluate_claims(short)
    assert [v.outcome for v in result][:4] == [
        "reproduced", "not evaluated", "reproduced", "reproduced",
    ]  # fmt: skip
    assert "esmc/uncertain rms_error_steady_m absent" in result[1].details
    # No T₀ in the provenance (metrics from before the window existed): whole-run lines only.
    assert len(evaluate_claims(_metric_set())) == 3


def _with_bounds(metrics: dict, run: tuple[str, str], **values: float) -> dict:
    metrics[run[0]][run[1]].update(values)
    return metrics


def test_findings_state_held_and_violated_from_the_numbers():
    metrics = _metric_set(t0=1.0)
    for controller in CONTROLLER_NAMES:
        for condition in CONDITION_NAMES:
            metrics[controller][condition]["error_mean_square_share_before_steady"] = 0.99412
    metrics["hostsmc"]["uncertain"]["error_mean_square_share_before_steady"] = 0.99987
    _with_bounds(
        metrics, ("tsmc", "uncertain"), lambda_over_gamma_max=0.93,
        lambda_over_gamma_max_j1=0.93, lambda_over_gamma_max_steady=0.5,
    )  # fmt: skip
    _with_bounds(metrics, ("esmc", "certain"), lambda_error_over_delta_max_steady=0.37)
    _with_bounds(
        metrics, ("esmc", "uncertain"), lambda_error_over_delta_max_steady=2.11,
        lambda_error_over_delta_max_steady_j2=1.2, lambda_error_over_delta_max_steady_j5=2.11,
        lambda_error_over_delta_max_steady_j1=0.8,
    )  # fmt: skip
    text = "\n".join(findings_markdown(metrics))
    # 99.987 % is not rounded up to 100 %: enough decimals to show it is below.
    assert "HOSTSMC 99.4 % / 99.99 %" in text and "TSMC 99.4 % / 99.4 %" in text
    assert "uncertain 0.93 — held; t ≥ 1 s: 0.5" in text
    assert "ESMC certain 0.37 — held, uncertain 2.11 — **violated** (> 1 on j2, j5)" in text
    assert "HOSTSMC certain not measured (no δ in log)" in text
    # The other direction: TSMC's λ/Γ above 1; a diverged run is flagged; a missing run said.
    _with_bounds(metrics, ("tsmc", "uncertain"), lambda_over_gamma_max=1.44)
    del metrics["hostsmc"]["certain"]
    text = "\n".join(findings_markdown(metrics, {("tsmc", "uncertain"): "status 'diverged'"}))
    assert "uncertain 1.44 ⚠ — **violated** (> 1); t ≥ 1 s: 0.5" in text
    assert "HOSTSMC certain — (no run)" in text
    assert "HOSTSMC — / 99.99 %" in text
    assert findings_markdown(_metric_set()) == []  # no T₀ recorded: no findings


def test_verdicts_with_missing_runs_are_not_evaluated_and_a_diverged_run_ranks_last():
    missing_esmc = _metric_set()
    del missing_esmc["esmc"]
    assert outcomes(missing_esmc) == ["not evaluated", "reproduced", "not evaluated"]
    # one rule: a diverged run is +∞ on every metric (worse than any finished run)
    diverged = {("hostsmc", "uncertain"): "status 'diverged', stopped at t = 1.000 s"}
    result = evaluate_claims(_metric_set(), unavailable=diverged)
    assert [v.outcome for v in result] == ["not reproduced"] * 3
    # A failing sub-check refutes the claim even when another one cannot be evaluated.
    partly = _metric_set(rms={"tsmc": (0.08, 0.10), "esmc": (0.04, 0.05), "hostsmc": (0.05, 0.03)})
    assert outcomes(partly, unavailable={("tsmc", "uncertain"): "diverged"})[0] == "not reproduced"


def test_missing_runs_show_dash_in_tables():
    metrics = _metric_set()
    del metrics["esmc"]["uncertain"]
    table = paper_comparison_table(metrics, "rms_error_m", "t1", "Table 1", {})
    esmc_row = table.rows[CONTROLLER_NAMES.index("esmc")]
    assert esmc_row[5] == "—" and esmc_row[6] == "—"  # uncertain: ours, ratio
    assert esmc_row[4] == "0.04915"  # the paper's value is still shown
    assert table.csv_rows[CONTROLLER_NAMES.index("esmc")][6] == ""
    # With T₀ recorded: paper, ours (whole run), ours t ≥ T₀, ratio per condition.
    metrics = _metric_set(t0=1.0)
    del metrics["esmc"]["uncertain"]["rms_error_steady_m"]  # e.g. a run shorter than T₀
    table = paper_comparison_table(metrics, "rms_error_m", "t1", "Table 1", {})
    assert table.header[5:9] == [
        "uncertain: paper [m]", "uncertain: ours (whole run) [m]",
        "uncertain: ours, t ≥ 1 s [m]", "uncertain: ours (whole run)/paper",
    ]  # fmt: skip
    esmc_row = table.rows[CONTROLLER_NAMES.index("esmc")]
    assert esmc_row[1:5] == ["0.04143", "0.04", "0.004", "0.965"]  # 0.04/0.04143 = 0.9655
    assert esmc_row[6:9] == ["0.05", "—", "1.02"]


@pytest.mark.slow  # three whole reports, every figure
def test_failure_midway_leaves_previous_results_intact(tmp_path):
    out_dir = tmp_path / "results"
    logs = [make_log("tsmc", "certain"), make_log("hostsmc", "certain")]
    logs[0].metadata.update(status="diverged", message="|q| exceeded 10 rad")
    write_report(logs, out_dir, chattering_cutoff_hz=CUTOFF_HZ, reaching_band=BAND)
    report = (out_dir / "report.md").read_text()
    assert "⚠ tsmc/certain status 'diverged'" in report and "exceeded 10 rad" in report
    assert "**Missing runs:** esmc/certain" in report
    assert "—" in (out_dir / "tables/table1_rms_error.md").read_text()
    (out_dir / "notes.txt").write_text("not ours")  # someone else's file in the folder
    before = snapshot(out_dir)

    # Mismatched shapes: rejected before anything is written.
    bad_shapes = make_log("esmc", "certain")
    bad_shapes.tau = bad_shapes.tau[:-1]
    with pytest.raises(ValueError, match="tau"):
        write_report(
            [*logs, bad_shapes], out_dir, chattering_cutoff_hz=CUTOFF_HZ, reaching_band=BAND
        )
    assert snapshot(out_dir) == before

    # Fails mid-way: metrics.json and tables are already staged when the figure path breaks.
    bad_name = make_log("esmc", "certain")
    bad_name.metadata["condition"] = "no/such"
    with pytest.raises(OSError):
        write_report([*logs, bad_name], out_dir, chattering_cutoff_hz=CUTOFF_HZ, reaching_band=BAND)
    assert snapshot(out_dir) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["results"]  # no staging left behind

    # A successful rewrite replaces our entries as a whole and keeps the foreign file.
    (out_dir / "figures/stale.png").write_bytes(b"old")
    write_report(logs[1:], out_dir, chattering_cutoff_hz=CUTOFF_HZ, reaching_band=BAND)
    assert not (out_dir / "figures/stale.png").exists()
    assert (out_dir / "notes.txt").read_text() == "not ours"
    assert all((out_dir / name).exists() for name in OWNED_ENTRIES)


@pytest.mark.slow  # every report figure rendered twice
def test_figures_are_byte_deterministic(tmp_path):
    runs = {"certain": {"hostsmc": make_log("hostsmc", "certain")}}
    first, second = tmp_path / "a", tmp_path / "b"
    for folder in (first, second):
        write_figures(runs, folder, chattering_cutoff_hz=CUTOFF_HZ, reaching_band=BAND)
    assert snapshot(first) == snapshot(second)
    assert len(snapshot(first)) == len(FIGURE_STEMS)
    assert b"Software" not in (first / "torques_certain.png").read_bytes()  # no version tag


def test_decide_claim_agrees_with_the_verdicts():
    # The sweep's reuse of the claims: one scenario's metrics → True / False / None.
    claims = (ERROR_RANKING, HOSTSMC_INSENSITIVITY, CHATTERING_RANKING)
    swapped = _metric_set(rms={"tsmc": (0.08, 0.10), "esmc": (0.04, 0.02), "hostsmc": (0.03, 0.03)})
    missing_esmc = _metric_set()
    del missing_esmc["esmc"]["uncertain"]
    for metrics in (_metric_set(t0=1.0), swapped, missing_esmc):
        verdicts = iter(evaluate_claims(metrics))
        for claim in claims:
            whole_run = decide_claim(claim, metrics)
            assert next(verdicts).outcome == OUTCOMES[whole_run]
            if steady_state_start(metrics) is not None:
                steady = decide_claim(claim.over_steady_state(), metrics)
                assert next(verdicts).outcome == OUTCOMES[steady]
    assert [decide_claim(claim, swapped) for claim in claims] == [False, True, True]
    assert decide_claim(ERROR_RANKING, missing_esmc) is None
    diverged = {("esmc", "certain"): "diverged"}
    assert decide_claim(CHATTERING_RANKING, _metric_set(), unavailable=diverged) is None
