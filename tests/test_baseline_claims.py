"""HOSTSMC against the controllers beside the paper's three (method §11), on hand-made numbers:
the single run's verdicts, the sweep's k/n, the tuned fronts' claims and report.md's section."""

from __future__ import annotations

import pandas as pd
import pytest

from stsmc.pipeline.analysis.claims import versus_verdicts
from stsmc.pipeline.report.baselines import baselines_section_markdown
from stsmc.pipeline.studies.sweep.claims import (
    added_controllers,
    claim_catalogue,
    decide_over_sweep,
    versus_claims,
)
from stsmc.pipeline.studies.sweep.table import ScenarioRuns

METRICS = ("rms_error_m", "average_error_m", "torque_total_variation_nm_per_s",
           "torque_hf_power_share")


def run(value: float, chatter: float) -> dict[str, float]:
    return {"rms_error_m": value, "average_error_m": 0.8 * value,
            "torque_total_variation_nm_per_s": chatter, "torque_hf_power_share": chatter / 1e4}


def test_added_controllers_are_those_beside_the_papers_three_in_registry_order():
    assert added_controllers(["hostsmc", "boundary_layer", "tsmc", "computed_torque"]) == [
        "computed_torque", "boundary_layer"]
    assert added_controllers(["tsmc", "esmc", "hostsmc"]) == []
    # the paper's catalogue is unchanged without them (the committed sweep's claims.json)
    assert claim_catalogue() == claim_catalogue(added_controllers(["tsmc", "esmc", "hostsmc"]))


def test_single_run_verdicts_against_a_baseline():
    """HOSTSMC has the smaller errors in both conditions but chatters more than computed torque:
    the error claim holds, the chattering claim fails; a diverged baseline run is +∞ (HOSTSMC
    beats it), a missing one leaves the claim not evaluated."""
    metrics = {
        "hostsmc": {"certain": run(0.01, 500.0), "uncertain": run(0.011, 600.0)},
        "computed_torque": {"certain": run(0.02, 10.0), "uncertain": run(0.05, 12.0)},
        "boundary_layer": {"certain": run(0.02, 10.0)},
        "provenance": {},
    }
    verdicts = versus_verdicts(metrics, unavailable={
        ("boundary_layer", "certain"): "status 'diverged', stopped at t = 0.5 s"})
    outcome = {v.claim: v.outcome for v in verdicts}
    assert outcome["HOSTSMC < computed torque: RMS and average error, both conditions"] == "reproduced"
    assert outcome["HOSTSMC < computed torque: torque total variation and HF power share, both "
                   "conditions"] == "not reproduced"
    # boundary layer: certain diverged (+∞: holds), uncertain missing → not evaluated
    assert outcome["HOSTSMC < boundary layer: RMS and average error, both conditions"] == (
        "not evaluated")
    assert len(verdicts) == 4  # no T₀ recorded: whole run only


def test_sweep_shares_against_a_baseline():
    """Three scenarios: HOSTSMC beats the baseline on RMS (certain) in two, loses in one."""
    runs = {}
    for index, baseline in enumerate((0.02, 0.03, 0.005)):
        metrics = {"hostsmc": {"certain": run(0.01, 1.0), "uncertain": run(0.01, 1.0)},
                   "boundary_layer": {"certain": run(baseline, 2.0),
                                      "uncertain": run(baseline, 2.0)}}
        status = {(c, k): "ok" for c in metrics for k in metrics[c]}
        runs[index] = ScenarioRuns(metrics, {}, status)
    claims = versus_claims(["boundary_layer"])
    assert all(c.name.startswith("versus/boundary_layer/") for c in claims)
    results = {r.claim.name: r.share for r in decide_over_sweep(runs, claims)}
    share = results["versus/boundary_layer/rms_error_m/certain"]
    assert (share.k, share.n) == (2, 3)
    assert share.ci95 == pytest.approx((0.0943, 0.9916), abs=1e-4)  # Clopper–Pearson of 2/3
    assert (results["versus/boundary_layer/chattering"].k,
            results["versus/boundary_layer/chattering"].n) == (3, 3)
    # a steady-state metric absent from the rows: not decided, counted as not usable
    steady = results["versus/boundary_layer/errors/steady"]
    assert steady.n == 0 and steady.excluded["no_finite_value"] == 3


def test_tuned_claims_against_a_baseline():
    """One sampled setup: HOSTSMC's trials dominate the baseline's (lower RMS at the same τ TV
    everywhere); at every budget of their pool HOSTSMC's matched trial has the lower RMS and
    average error in both conditions; the paper's three's pair dominances do not take it in."""
    from stsmc.pipeline.studies.tune.analysis import analyse

    rows = []
    for c, scale in (("tsmc", 3.0), ("esmc", 2.0), ("hostsmc", 1.0), ("computed_torque", 1.5)):
        for trial in range(4):
            for condition in ("uncertain", "certain"):
                rows.append({"setup": "0", "controller": c, "trial": trial,
                             "condition": condition, "status": "ok", "on_front": True,
                             "rms_error_m": scale * (1 + trial), "average_error_m": scale,
                             "torque_hf_power_share": 0.5,
                             "torque_total_variation_nm_per_s": 100.0 * (4 - trial)})
    analysis = analyse(pd.DataFrame(rows), {"setups": ["0"], "trials": 4, "duration_s": 1.0})
    dominance = analysis.claims["tuned/dominance/hostsmc>computed_torque"]
    assert dominance.per_setup == {"0": [True]} and (dominance.share.k, dominance.share.n) == (1, 1)
    errors = analysis.claims["tuned/versus/computed_torque/errors"]
    assert [(b.share.k, b.share.n) for b in errors.curve] == [(1, 1)] * 9
    assert "tuned/dominates/hostsmc>computed_torque" not in analysis.parts  # the paper's stay


def test_report_section_only_when_a_baseline_is_there():
    paper_only = {"hostsmc": {"certain": run(0.01, 1.0)}, "provenance": {}}
    assert baselines_section_markdown(paper_only, {}) == []
    with_baseline = {**paper_only, "computed_torque": {"certain": run(0.02, 1.0)}}
    lines = baselines_section_markdown(with_baseline, {})
    assert lines[0] == "## Against the textbook baselines"
    assert any(line.startswith("| HOSTSMC < computed torque: RMS and average error") for line in lines)
