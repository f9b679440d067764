"""An inference's tables (DIR/tables/, Markdown and CSV) from inference.json's content: Tables 1–2
at the posterior's best setup, the generations, the marginals, the claims' probabilities and
the claims as the distance threshold tightens."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any


def number_text(value: float | None, digits: int = 3) -> str:
    """A number to `digits` significant digits, — for none (the tables' and `markdown`'s)."""
    return "—" if value is None else f"{value:.{digits}g}"


def tables(document: Mapping[str, Any], cells: Mapping[tuple[str, str, str], float]) -> list[Any]:
    from stsmc.pipeline.report.tables import Table, paper_comparison_table

    metrics: dict[str, Any] = {"provenance": {}}
    for (metric, controller, condition), value in cells.items():
        metrics.setdefault(controller, {}).setdefault(condition, {})[metric] = value
    found = [
        paper_comparison_table(metrics, "rms_error_m", "table1_rms_error_inferred",
                               "Table 1 (RMS of e_p): the paper and the posterior's best setup", {}),
        paper_comparison_table(metrics, "average_error_m", "table2_average_error_inferred",
                               "Table 2 (average of e_p): the paper and the posterior's best setup", {}),
    ]
    header = ["generation", "ε", "proposed", "evaluated (past the population)", "runs",
              "runs saved", "simulated s saved", "particles", "acceptance rate", "n_eff",
              "wall [s]"]
    keys = ["generation", "epsilon", "proposed", "evaluated", "evaluated_past_population", "runs",
            "runs_saved", "runs_saved_share", "simulated_s", "saved_s", "saved_s_share",
            "particles", "acceptance_rate", "n_eff", "wall_s"]
    rows = [[generation_label(r), "any finished" if r["epsilon"] is None else f"{r['epsilon']:.4f}",
             str(r["proposed"]), f"{r['evaluated']} ({r['evaluated_past_population']})",
             str(r["runs"]), f"{r['runs_saved']} ({100 * r['runs_saved_share']:.0f} %)",
             "—" if r["simulated_s"] is None else f"{r['saved_s']:.0f} of "
             f"{r['saved_s'] + r['simulated_s']:.0f} ({100 * r['saved_s_share']:.0f} %)",
             str(r["particles"]), f"{r['acceptance_rate']:.3f}", f"{r['n_eff']:.1f}",
             "—" if r["wall_s"] is None else f"{r['wall_s']:.0f}"] for r in document["generations"]]
    csv_rows = [["" if r.get(k) is None else repr(r[k]) for k in keys] for r in document["generations"]]
    found.append(Table("generations", "ε and the runs spent per generation", header, rows, keys,
                       csv_rows, note="proposed: pyabc's count, up to the population's last "
                       "acceptance; evaluated: every setup run, in brackets those past the "
                       "population's last acceptance (the last batch's tail); runs: every run "
                       "started (6 a setup where the history records no evaluations); runs saved: "
                       "skipped by early rejection (of 6 a setup evaluated), simulated seconds "
                       "saved: those and the rest of the runs stopped within; wall: from the "
                       "previous generation's end or the session's start (— unknown); a "
                       "resample-move generation: proposed = its sweeps × copies, the prior's "
                       "ratio rejected the rest of the evaluated, acceptance rate = moves "
                       "accepted ÷ proposed, particles = the distinct ones, n_eff by multiplicity."))
    margins = document["marginals"]
    header = ["factor", "prior", "posterior", "D", "identified"]
    rows, csv_rows = [], []
    for name, entry in margins["factors"].items():
        prior = entry["prior"]
        if prior["distribution"] == "choice":
            prior_text = f"each of {', '.join(map(str, prior['values']))}: {entry['prior_probability']:.2f}"
            post = ", ".join(f"{k}: {v:.2f}" for k, v in entry["posterior"].items())
        else:
            q, p = entry["prior_quantiles"], entry["posterior_quantiles"]
            prior_text = f"{number_text(q['q50'])} [{number_text(q['q05'])}, {number_text(q['q95'])}]"
            post = f"{number_text(p['q50'])} [{number_text(p['q05'])}, {number_text(p['q95'])}]"
        rows.append([name, prior_text, post, f"{entry['ks_distance']:.3f}",
                     "yes" if entry["identified"] else
                     "— (the distance cannot depend on it)" if entry.get("inert") else "no"])
        csv_rows.append([name, prior_text, post, repr(entry["ks_distance"]), str(entry["identified"])])
    found.append(Table("marginals", "Each factor's posterior beside its prior", header, rows,
                       ["factor", "prior", "posterior", "ks_distance", "identified"], csv_rows,
                       note=f"Numbers: median [5 %, 95 %] (weighted); choices: each value's "
                            f"probability. Identified: {margins['criterion']} = "
                            f"{margins['threshold']:.3f} (n_eff {margins['n_eff']:.1f})."))
    header = ["claim", "P(holds | tables)", "± s.e.", "95 % (Wilson, n_eff)", "n_eff", "undecided weight"]
    rows, csv_rows = [], []
    for name, entry in document["claims"].items():
        p, ci = entry["probability"], entry["ci95"]
        rows.append([entry["text"], "—" if p is None else f"{p:.3f}",
                     "—" if p is None else f"{entry['standard_error']:.3f}",
                     "—" if ci is None else f"[{ci[0]:.3f}, {ci[1]:.3f}]", f"{entry['n_eff']:.1f}",
                     f"{entry['undecided_weight']:.3f}"])
        csv_rows.append([name, entry["text"], "" if p is None else repr(p),
                         "" if p is None else repr(entry["standard_error"]),
                         "" if ci is None else repr(ci[0]), "" if ci is None else repr(ci[1]),
                         repr(entry["n_eff"]), repr(entry["undecided_weight"])])
    found.append(Table("claims", "Each claim's posterior probability", header, rows,
                       ["claim", "text", "probability", "standard_error", "ci95_low", "ci95_high",
                        "n_eff", "undecided_weight"], csv_rows,
                       note="The weighted share of the posterior's particles where the claim holds, "
                            "among those where it is decided; its Monte Carlo error with n_eff "
                            "draws."))
    tightening = document.get("claims_as_epsilon_tightens")
    if tightening:
        limits = tightening["thresholds"]
        header = ["claim"] + [f"d ≤ {x:.3f}" for x in limits] + ["settled"]
        rows, csv_rows = [], []
        for name, entry in tightening["claims"].items():
            cells = []
            for step in entry["thresholds"]:
                p, ci = step["probability"], step["ci95"]
                cells.append("—" if p is None else f"{p:.2f} [{ci[0]:.2f}, {ci[1]:.2f}]")
            settled = {None: "—", True: "yes", False: "no"}[entry["settled"]]
            rows.append([entry["text"], *cells, settled])
            csv_rows.append([name, *["" if x["probability"] is None else repr(x["probability"])
                                     for x in entry["thresholds"]], str(entry["settled"])])
        found.append(Table("claims_as_epsilon_tightens",
                           "The claims the tables do not fix, as the distance threshold tightens",
                           header, rows, ["claim", *[f"p_{i}" for i in range(len(limits))],
                                          "settled"], csv_rows,
                           note=f"P [Wilson 95 %] over the final population's particles within "
                                f"each threshold; {tightening['rule']}."))
    return found


def generation_label(row) -> str:
    """A generation's index, marked when a resample-move made it."""
    return f"{row['generation']} (resample-move)" if row.get("move") else str(row["generation"])
