"""A study's Drake check as it was made (`DrakeCheck`): the one line a failed check ends the
study with (`failure`), what the study's provenance records of it (`provenance`: no wall
times, so the table is the same however it was computed) and the terminal's summary line."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from stsmc.pipeline.studies.drake_check.judging import FLOOR_FACTOR, Judged
from stsmc.pipeline.studies.drake_check.statistics import TEST_ALPHA
from stsmc.pipeline.studies.drake_check.trajectories import (
    TRAJECTORY_ATOL,
    TWIN_PRIME_EPSILON,
    TWIN_PRIME_RUNS,
)
from stsmc.pipeline.studies.parts import StudyError


@dataclass(frozen=True)
class DrakeCheck:
    study: str
    units: tuple[str, ...]
    values: int  # values compared
    identical: int  # of which bit-identical
    largest: Judged | None  # the largest judged numeric difference, by its share of its allowed
    against_floor: int  # values beyond their tolerance judged against the chaos floor instead
    # (a run that left the twin's trajectory, a switching-sensitive metric)
    beyond: tuple[Judged, ...]  # beyond their tolerance (or the floor): the study fails
    trajectories: Mapping[str, Any] | None = None  # twin_agreement over the sample
    claims: Mapping[str, Any] | None = None  # a sweep's: claim_flips over the sample
    floor: Mapping[str, Any] | None = None  # the ensemble's separations beside Drake's
    tests: Mapping[str, Any] | None = None  # the per-metric tests over the sample
    rejected: tuple[Mapping[str, Any], ...] = ()  # the tests Holm's procedure rejects
    over_sample: int = 0  # values beyond their tolerance in a separated run that only the
    # tests judge (switching-sensitive metrics, maxima: `whole_run`)

    @property
    def failure(self) -> StudyError | None:
        """The one line a failed check ends the study with (None if it passed): a value beyond
        tolerance (or, of a run on the twin's trajectory, the floor), separated runs' whole-run
        values beyond the floor more often than twin′'s own (`floor_exceedances`), a metric
        whose test over the sample rejects, more claim
        verdicts flipped by Drake than by twin′, or Drake leaving the twin's trajectory in more
        runs than twin′ does (each by its exact test at TEST_ALPHA)."""
        def fail(text: str) -> StudyError:
            return StudyError(f"{self.study}: the compiled twin differs from Drake {text}: rerun "
                              "with --engine drake, and report it")

        if self.beyond:
            first = self.beyond[0]
            more = f" (and {len(self.beyond) - 1} more values)" if len(self.beyond) > 1 else ""
            basis = "the chaos floor" if first.basis == "floor" else "tolerance"
            return fail(f"beyond {basis} in {first.describe()}{more}")
        floor = self.floor or {}
        if floor.get("fisher_p", 1.0) < TEST_ALPHA:
            return fail(f"beyond the chaos floor in {floor['beyond_the_floor']} of "
                        f"{floor['whole_run_values_separated']} whole-run values of separated "
                        f"runs, twin′ left out in {floor['twin_prime_beyond_the_floor_left_out']} "
                        f"of {floor['twin_prime_values_left_out']} (Fisher's exact test, "
                        f"one-sided, p = {floor['fisher_p']:.3g} < {TEST_ALPHA:g}); the largest: "
                        f"{floor['largest_beyond_text']}")
        if self.rejected:
            t = self.rejected[0]
            more = f" (and {len(self.rejected) - 1} more tests)" if len(self.rejected) > 1 else ""
            return fail(f"in {t['metric']} over {t['runs']} runs (largest in {t['largest_in']}): "
                        f"{t['test']} {t['statistic']:.4g}, p = {t['p']:.3g}, Holm-adjusted "
                        f"{t['p_holm']:.3g} < {TEST_ALPHA:g}{more}")
        claims = self.claims or {}
        if claims.get("fisher_p") is not None and claims["fisher_p"] < TEST_ALPHA:
            return fail(f"in the claims' verdicts: {claims['flipped_decisions']} of "
                        f"{claims['decisions']} flip between the engines, "
                        f"{claims['flipped_decisions_twin_prime']} between twin and twin′ "
                        f"(Fisher's exact test, one-sided, p = {claims['fisher_p']:.3g} < "
                        f"{TEST_ALPHA:g})")
        if floor.get("mcnemar_exact_p", 1.0) < TEST_ALPHA:
            return fail(f"in how often it leaves the twin's trajectory (|Δq| > "
                        f"{TRAJECTORY_ATOL:g} rad): Drake in {floor['separated_drake']} of "
                        f"{floor['runs']} runs, twin′₁ in {floor['separated_twin_prime_1']} "
                        f"(McNemar's exact test, one-sided, p = {floor['mcnemar_exact_p']:.3g} "
                        f"< {TEST_ALPHA:g})")
        return None

    def provenance(self) -> dict[str, Any]:
        """What the study's provenance records of the check (JSON; no wall times, so the table
        is the same however it was computed): the sample, its runs on and off the twin's
        trajectory, how its values were judged, the largest judged difference, the chaos floor
        and the tests."""
        trajectories = dict(self.trajectories or {})
        return {"engine": "drake", "units": list(self.units), "values": self.values,
                "identical": self.identical,
                "runs": trajectories.get("runs"),
                "runs_on_the_twins_trajectory": trajectories.get("following"),
                "runs_separated": trajectories.get("separated"),
                "largest_difference": None if self.largest is None else self.largest.record(),
                "judged_against_the_floor": self.against_floor,
                "judged_over_the_sample_only": self.over_sample,
                "beyond_tolerance": len(self.beyond),
                "rule": {"floor_factor": FLOOR_FACTOR, "twin_prime_runs": TWIN_PRIME_RUNS,
                         "twin_prime_epsilon": TWIN_PRIME_EPSILON, "test_alpha": TEST_ALPHA,
                         "tests": "Mann–Whitney U (one-sided) of |Drake − twin| vs |twin′₁ − "
                                  "twin|, Wilcoxon signed-rank (two-sided) of Drake − twin′₁, "
                                  "per metric, Holm over all"},
                **({"trajectories": trajectories} if trajectories else {}),
                **({"floor": dict(self.floor)} if self.floor else {}),
                **({"tests": dict(self.tests)} if self.tests else {}),
                **({"claims": dict(self.claims)} if self.claims else {})}

    def summary(self) -> str:
        """One line for the terminal."""
        line = (f"Drake check of {len(self.units)} {self.study} units: {self.values} values, "
                f"{self.identical} bit-identical")
        trajectories = self.trajectories or {}
        if trajectories.get("runs"):
            line += (f"; {trajectories['following']} of {trajectories['runs']} runs on the twin's "
                     f"trajectory, {trajectories['separated']} separated")
        if self.against_floor or self.over_sample:
            line += (f"; {self.against_floor} values judged against the chaos floor, "
                     f"{self.over_sample} over the sample only")
        if self.largest is not None and self.largest.allowed:
            d = self.largest
            where = f"{d.unit} ({d.row})" if d.row else d.unit
            line += (f"; largest difference {d.column} of {where} at {d.share:.2g} of its "
                     f"{'floor' if d.basis == 'floor' else 'tolerance'}")
        tests = self.tests or {}
        if tests.get("tests"):
            line += (f"; {tests['tests']} tests over {tests['metrics']} metrics, smallest "
                     f"Holm-adjusted p {tests['smallest_p_holm']:.2g}")
        if self.claims:
            line += (f"; claims' k/n the same on both engines for {self.claims['same_share']} of "
                     f"{self.claims['claims']} claims")
        if self.beyond:
            line += f"; {len(self.beyond)} BEYOND tolerance"
        return line
