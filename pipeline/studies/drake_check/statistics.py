"""The Drake check's tests over its sample, each against twin′ (the chaos floor): per metric,
Mann–Whitney U of |Drake − twin| against |twin′₁ − twin| and Wilcoxon's signed-rank test of
Drake − twin′₁, Holm's step-down over all (`metric_tests`); McNemar's exact test of how often
Drake and twin′₁ leave the twin's trajectory (`floor_summary`); Fisher's exact test of how
often separated runs' whole-run values exceed the floor, Drake's beside twin′'s own
(`floor_exceedances`)."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from stsmc.pipeline.studies.drake_check.judging import Judged

# Over the sample, per metric, on the runs where Drake or the first twin′ left the twin's
# trajectory: Mann–Whitney U (one-sided: |Drake − twin| larger than |twin′₁ − twin|) and the
# Wilcoxon signed-rank test of Drake − twin′₁ (two-sided: a bias), Holm's step-down over every
# test at family-wise level TEST_ALPHA; a metric is tested with at least TEST_MINIMUM runs.
TEST_ALPHA = 0.01  # -
TEST_MINIMUM = 10  # runs


def metric_tests(samples: Mapping[str, Sequence[tuple[str, float, float, float]]]
                 ) -> tuple[dict[str, Any], tuple[dict[str, Any], ...]]:
    """Per metric, over its (run, Drake, twin, twin′₁) samples: Mann–Whitney U, one-sided, of
    |Drake − twin| against |twin′₁ − twin| (the engines' spread no larger than round-off's),
    and the Wilcoxon signed-rank test, two-sided, of Drake − twin′₁ (no bias); Holm's step-down
    over every test at TEST_ALPHA. (summary, the rejected tests, most significant first)."""
    from scipy.stats import mannwhitneyu, wilcoxon

    found = []
    for metric in sorted(samples):
        entries = samples[metric]
        if len(entries) < TEST_MINIMUM:
            continue
        drake = np.array([abs(d - t) for _, d, t, _ in entries])
        prime = np.array([abs(p - t) for _, _, t, p in entries])
        signed = np.array([d - p for _, d, _, p in entries])
        largest_in = entries[int(np.argmax(drake))][0]
        base = {"metric": metric, "runs": len(entries), "largest_in": largest_in}
        if drake.any() or prime.any():
            u = mannwhitneyu(drake, prime, alternative="greater")
            found.append({**base, "test": "Mann–Whitney U", "statistic": float(u.statistic),
                          "p": float(u.pvalue)})
        if np.count_nonzero(signed) >= TEST_MINIMUM:
            w = wilcoxon(signed, alternative="two-sided", zero_method="wilcox")
            found.append({**base, "test": "Wilcoxon signed-rank W", "statistic": float(w.statistic),
                          "p": float(w.pvalue)})
    order = sorted(range(len(found)), key=lambda i: found[i]["p"])
    adjusted, running = [0.0] * len(found), 0.0
    for rank, i in enumerate(order):  # Holm: p_(r)·(m − r), made monotone
        running = max(running, min(1.0, found[i]["p"] * (len(found) - rank)))
        adjusted[i] = running
    for entry, p in zip(found, adjusted, strict=True):
        entry["p_holm"] = p
    rejected = tuple(found[i] for i in order if adjusted[i] < TEST_ALPHA)
    smallest = [found[i] for i in order[:5]]
    summary = {"metrics": len({e["metric"] for e in found}), "tests": len(found),
               "rejected": len(rejected),
               "smallest_p_holm": min(adjusted, default=None),
               "smallest": smallest}
    return summary, rejected


def floor_summary(runs: Sequence[tuple[float, Sequence[float]]]) -> dict[str, Any]:
    """Over the checked runs, each (Drake's separation from the twin [s], each twin′'s): how
    many runs Drake and the floor (some twin′; the first twin′) separate, and how early; and
    McNemar's exact test, one-sided, of Drake's separations against twin′₁'s (binomial on the
    runs only one of them separates: does Drake leave the twin's trajectory more often?)."""
    from scipy.stats import binomtest

    drake = [math.isfinite(d) for d, _ in runs]
    some = [any(math.isfinite(t) for t in primes) for _, primes in runs]
    first = [bool(primes) and math.isfinite(primes[0]) for _, primes in runs]
    drake_only = sum(a and not b for a, b in zip(drake, first))
    prime_only = sum(b and not a for a, b in zip(drake, first))
    earliest = [min(primes) for _, primes in runs if primes and math.isfinite(min(primes))]
    drake_times = [d for d, _ in runs if math.isfinite(d)]
    both = [(d, min(p)) for d, p in runs if math.isfinite(d) and p and math.isfinite(min(p))]
    return {"runs": len(runs), "separated_drake": sum(drake),
            "separated_some_twin_prime": sum(some), "separated_twin_prime_1": sum(first),
            "separated_drake_not_floor": sum(a and not b for a, b in zip(drake, some)),
            "separated_drake_not_twin_prime_1": drake_only,
            "separated_twin_prime_1_not_drake": prime_only,
            "mcnemar_exact_p": float(binomtest(drake_only, drake_only + prime_only,
                                               alternative="greater").pvalue)
            if drake_only + prime_only else 1.0,
            "median_separation_drake_s": float(np.median(drake_times)) if drake_times else None,
            "median_earliest_separation_twin_prime_s": float(np.median(earliest)) if earliest
            else None,
            "runs_floor_separates_no_later_than_drake": sum(p <= d for d, p in both),
            "runs_both_separate": len(both)}


def floor_exceedances(counts: Sequence[int], exceeding: Sequence[Judged]) -> dict[str, Any]:
    """How often Drake's whole-run values of separated runs exceed the floor, beside how often
    a twin′ does when judged against the other twin′ (the floor's own tail: the outcomes of a
    chaotic run can be a few discrete branches that six runs need not all reach), and Fisher's
    exact test, one-sided, of the two rates; the largest exceedance named."""
    from scipy.stats import fisher_exact

    drake, beyond, left_out, beyond_left_out = counts
    table = [[beyond, drake - beyond], [beyond_left_out, left_out - beyond_left_out]]
    largest = max(exceeding, key=lambda j: j.share, default=None)
    return {"whole_run_values_separated": drake, "beyond_the_floor": beyond,
            "twin_prime_values_left_out": left_out,
            "twin_prime_beyond_the_floor_left_out": beyond_left_out,
            "fisher_p": float(fisher_exact(table, alternative="greater").pvalue)
            if drake and left_out else 1.0,
            "largest_beyond": None if largest is None else largest.record(),
            "largest_beyond_text": None if largest is None else largest.describe()}
