"""Paired differences, per-encounter rates and the calibration curve of a sweep,
against independent references: scipy.stats, a hand-computed t interval, Monte
Carlo coverage, Newcombe's published Wilson intervals, synthetic counts."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from ccmpc.analysis.calibration import calibration_curve, calibration_report, plot_position
from ccmpc.analysis.groups import group_runs, resolve_by, runs_from_records
from ccmpc.analysis.paired import compare_methods, paired_difference, paired_report
from ccmpc.analysis.rates import encounter_rates
from ccmpc.analysis.stats import bootstrap_interval, describe, wilson_interval
from ccmpc.errors import DataError, UsageError

pytestmark = pytest.mark.unit


# --- the interval of the mean paired difference --------------------------------------------


def test_t_interval_of_paired_differences_matches_scipy_and_a_hand_computed_case():
    rng = np.random.default_rng(3)
    ref = rng.normal(10.0, 2.0, 12)
    method = ref + rng.normal(0.3, 0.2, 12)
    d = paired_difference(list(method), list(ref))
    expected = stats.ttest_rel(method, ref).confidence_interval(0.95)
    assert d.n == 12 and d.mean == pytest.approx(np.mean(method - ref), rel=1e-12)
    assert d.ci95 == pytest.approx((expected.low, expected.high), rel=1e-10)
    # by hand: differences 1, 2, 3, 4: mean 2.5, s = 1.2910, t(0.975, 3) = 3.182446
    h = paired_difference([1.0, 2.0, 3.0, 4.0], [0.0, 0.0, 0.0, 0.0])
    half = 3.182446305284263 * math.sqrt(5 / 3) / 2
    assert h.ci95 == pytest.approx((2.5 - half, 2.5 + half), rel=1e-12)
    assert h.ci95 == pytest.approx((0.4457, 4.5543), abs=1e-4)


def test_t_interval_covers_the_true_mean_difference_95_percent_of_the_time():
    """2000 replicates of 8 pairs with a common seed effect: coverage within a
    binomial tolerance (3.5 sigma) of 95 %."""
    rng = np.random.default_rng(2024)
    replicates, n, true = 2000, 8, 0.25
    covered = 0
    for _ in range(replicates):
        common = rng.normal(10.0, 3.0, n)  # the seed's effect, shared by both methods
        ref = common + rng.normal(0.0, 0.5, n)
        method = common + true + rng.normal(0.0, 0.5, n)
        lo, hi = paired_difference(list(method), list(ref)).ci95
        covered += lo <= true <= hi
    tolerance = 3.5 * math.sqrt(0.95 * 0.05 / replicates)
    assert abs(covered / replicates - 0.95) < tolerance


def test_percentile_bootstrap_undercovers_at_five_pairs_which_is_why_t_is_the_default():
    rng = np.random.default_rng(7)
    replicates = 400
    t_hits = boot_hits = 0
    for r in range(replicates):
        x = rng.normal(0.0, 1.0, 5)
        lo, hi = describe(x).ci95
        t_hits += lo <= 0.0 <= hi
        lo, hi = bootstrap_interval(x, resamples=2000, seed=r)
        boot_hits += lo <= 0.0 <= hi
    assert boot_hits / replicates < 0.91 < t_hits / replicates  # about 0.85 against 0.95


def test_bootstrap_is_seeded_and_agrees_with_t_for_many_pairs():
    x = np.random.default_rng(5).normal(1.0, 1.0, 400)
    assert bootstrap_interval(x, seed=3) == bootstrap_interval(x, seed=3)
    lo, hi = bootstrap_interval(x)
    tlo, thi = describe(x).ci95
    assert lo == pytest.approx(tlo, abs=0.03) and hi == pytest.approx(thi, abs=0.03)
    assert bootstrap_interval([]) == (None, None) and bootstrap_interval([2.0]) == (2.0, 2.0)
    d = paired_difference(list(x), [0.0] * 400, interval="bootstrap")
    assert d.interval == "bootstrap" and d.ci95 == (lo, hi)


def test_sign_favours_and_verdict_follow_the_better_direction():
    ref = [1.0, 2.0, 3.0, 4.0]
    lower = paired_difference([0.5, 1.6, 2.4, 4.0], ref, better="lower")
    assert lower.mean < 0  # method - reference
    assert (lower.favours_method, lower.favours_reference, lower.ties) == (3, 0, 1)
    worse = paired_difference([2.0, 3.1, 3.9, 5.2], ref, better="lower")
    assert worse.verdict == "reference"
    assert paired_difference([2.0, 3.1, 3.9, 5.2], ref, better="higher").verdict == "method"
    noisy = paired_difference([1.5, 1.5, 3.5, 3.5], ref)
    assert noisy.verdict == "neither" and noisy.ci95[0] < 0 < noisy.ci95[1]
    one = paired_difference([2.0, None], [1.0, 1.0])  # one pair: no interval, no verdict
    assert one.n == 1 and one.ci95 == (None, None) and one.verdict is None
    assert (one.only_reference, one.only_method) == (1, 0)


# --- Wilson against a published table ----------------------------------------------------


@pytest.mark.parametrize(
    ("k", "n", "lo", "hi"),
    [(81, 263, 0.2553, 0.3662), (15, 148, 0.0624, 0.1605), (0, 20, 0.0, 0.1611),
     (1, 29, 0.0061, 0.1718)],
)  # fmt: skip
def test_wilson_matches_newcombe_1998_table(k, n, lo, hi):
    """Newcombe, Statistics in Medicine 17 (1998), Table II, method 3 (score, no
    continuity correction)."""
    assert wilson_interval(k, n) == pytest.approx((lo, hi), abs=5e-5)


# --- pairing over a sweep's runs, with solver failures kept apart ---------------------------


def test_pairs_leave_out_failed_runs_and_count_them(record):
    records = []
    for seed in range(1, 7):
        records.append(record("ccmpc", seed, rms=1.0 + 0.1 * seed))
        extra = {}
        if seed == 5:
            extra = {"fallbacks": 3}  # braked: out of the performance metrics
        if seed == 6:
            extra = {"status": "numerical_failure", "rms": 50.0}  # out of everything
        records.append(record("deterministic", seed, **{"rms": 1.2 + 0.1 * seed, **extra}))
    records.append(record("deterministic", 9, rms=3.0))  # no ccmpc partner
    runs = runs_from_records(records)
    c = compare_methods(runs, "deterministic", "ccmpc")
    assert (c.pairs, c.used_pairs, c.method_only, c.reference_only) == (6, 4, 1, 0)
    assert c.excluded == {
        "reference_numerical_failure": 0,
        "method_numerical_failure": 1,
        "reference_braked": 0,
        "method_braked": 1,
    }
    by = {(d.metric, d.uav): d for d in c.differences}
    rms1 = by[("rms_m", 1)]
    assert rms1.n == 4 and rms1.mean == pytest.approx(0.2) and rms1.favours_reference == 4
    team = by[("rms_m", "team")]  # sqrt of the mean squared per-UAV RMS
    expected = np.mean(
        [math.sqrt(((1.2 + s / 10) ** 2 + (1.7 + s / 10) ** 2) / 2)
         - math.sqrt(((1.0 + s / 10) ** 2 + (1.5 + s / 10) ** 2) / 2) for s in range(1, 5)]
    )  # fmt: skip
    assert team.mean == pytest.approx(expected)
    brakes = by[("fallbacks", "team")]  # the solver counts include the braked pair
    assert brakes.n == 5 and brakes.mean == pytest.approx(3 / 5)
    kept = compare_methods(runs, "deterministic", "ccmpc", include_braked=True)
    assert kept.used_pairs == 5 and kept.excluded["method_braked"] == 0


def test_convergence_pairs_need_both_runs_converged(record):
    runs = runs_from_records(
        [record("ccmpc", 1, conv=20.0), record("deterministic", 1, conv=None),
         record("ccmpc", 2, conv=20.0), record("deterministic", 2, conv=21.0)]
    )  # fmt: skip
    d = {(x.metric, x.uav): x for x in compare_methods(runs, "deterministic", "ccmpc").differences}
    conv = d[("convergence_time_s", 1)]
    assert conv.n == 1 and conv.mean == 1.0 and conv.only_reference == 1
    assert d[("convergence_time_s", "team")].n == 1  # the team converged when the last UAV did


def test_pairs_match_swept_settings_and_by_pools_the_others(record):
    records = [
        record(m, seed, {"controller.delta": delta, "noise.position_std": std}, rms=base + delta)
        for m, base in (("ccmpc", 1.0), ("deterministic", 1.1))
        for seed in (1, 2, 3)
        for delta in (0.01, 0.1)
        for std in (0.03, 0.09)
    ]
    runs = runs_from_records(records)
    assert resolve_by(runs, None) == ("controller.delta", "noise.position_std")
    assert resolve_by(runs, ["delta"]) == ("controller.delta",)
    with pytest.raises(UsageError, match="--by speed: not swept"):
        resolve_by(runs, ["speed"])
    report = paired_report(runs, "ccmpc", ("controller.delta",))
    assert [g["params"] for g in report["groups"]] == [
        {"controller.delta": 0.01},
        {"controller.delta": 0.1},
    ]
    (c,) = report["groups"][0]["comparisons"]
    assert c["pairs"] == 6  # 3 seeds x 2 position stds, each paired with its own
    rms = next(d for d in c["differences"] if d["metric"] == "rms_m" and d["uav"] == 1)
    assert rms["mean"] == pytest.approx(0.1) and rms["std"] == pytest.approx(0.0, abs=1e-12)
    assert len(group_runs(runs, ())) == 1


# --- collisions per encounter ------------------------------------------------------------


def test_encounter_rates_keep_collisions_of_failed_solvers_apart(record):
    during_brake = {"nominal": 0, "recovery": 0, "brake": 4}
    runs = runs_from_records(
        [
            record("ccmpc", 1, encounters=10, encounters_with_collision=1, collisions=1,
                   collision_steps_during={"nominal": 3, "recovery": 0, "brake": 0}),
            record("ccmpc", 2, encounters=10, encounters_with_collision=0),
            record("ccmpc", 3, encounters=8, encounters_with_collision=2, collisions=2,
                   fallbacks=5, collision_steps_during=during_brake),
            record("ccmpc", 4, encounters=None, encounters_with_collision=None),
        ]
    )  # fmt: skip
    r = encounter_rates(runs, "ccmpc")
    ok, failed = r["solver_ok"], r["solver_failed"]
    assert (ok["runs"], ok["encounters"], ok["encounters_with_collision"]) == (2, 20, 1)
    assert ok["collisions_per_encounter"] == 0.05
    assert ok["wilson95"] == pytest.approx(list(wilson_interval(1, 20)))
    assert (failed["runs"], failed["encounters"], failed["encounters_with_collision"]) == (1, 8, 2)
    assert failed["braked"] == 1 and failed["numerical_failure"] == 0
    assert r["runs_without_encounter_records"] == 1 and r["all_runs"]["encounters"] == 28
    assert r["collision_uav_steps_during"] == {"nominal": 3, "recovery": 0, "brake": 4}
    # per run (Table II's success rate): runs 2 of the 3 recorded runs collided
    assert (r["all_runs"]["runs_without_collision"], r["all_runs"]["runs"]) == (1, 3)
    assert r["all_runs"]["success_wilson95"] == pytest.approx(list(wilson_interval(1, 3)))
    assert ok["success_rate"] == 0.5
    # kept with --include-braked, but still apart: it touched while braking
    assert encounter_rates(runs, "ccmpc", include_braked=True)["solver_failed"]["runs"] == 1


# --- calibration over runs ----------------------------------------------------------------


def test_calibration_curve_pools_synthetic_counts():
    edges = (0.0, 1e-3, 1e-2, 1.0)
    run_a = [[1000, 1, 0.2], [100, 2, 0.5], [0, 0, 0.0]]
    run_b = [[3000, 2, 0.6], [300, 3, 1.5], [0, 0, 0.0]]
    curve = calibration_curve([run_a, run_b], edges)
    low, mid, empty = curve
    assert (low["samples"], low["violations"]) == (4000, 3)
    assert low["mean_predicted"] == pytest.approx(0.8 / 4000)
    assert low["empirical_frequency"] == pytest.approx(3 / 4000)
    assert low["wilson95"] == pytest.approx(list(wilson_interval(3, 4000)))
    assert mid["mean_predicted"] == pytest.approx(2.0 / 400) and mid["bin"] == [1e-3, 1e-2]
    assert empty["samples"] == 0 and empty["empirical_frequency"] is None
    assert empty["wilson95"] == [None, None] and empty["mean_predicted"] is None
    old = calibration_curve([run_a, [[5, 0], [5, 1], [0, 0]]], edges)  # bins without predicted sums
    assert old[0]["samples"] == 1005 and old[0]["mean_predicted"] is None
    assert plot_position(1e-3, 1e-2, None) == pytest.approx(math.sqrt(1e-5))
    assert plot_position(0.0, 1e-3, None) == pytest.approx(1e-4)
    with pytest.raises(DataError, match="2 bins, expected 3"):
        calibration_curve([run_a[:2]], edges)


def test_run_bootstrap_widens_the_interval_of_violations_clustered_in_one_run():
    edges = (0.0, 1.0)
    # 50 runs of 100 samples; all 50 violations in one run (one long excursion)
    clustered = [[[100, 0, 1.0]] for _ in range(49)] + [[[100, 50, 1.0]]]
    (b,) = calibration_curve(clustered, edges)
    assert b["runs_with_samples"] == 50
    wilson_lo, wilson_hi = b["wilson95"]
    boot_lo, boot_hi = b["run_bootstrap95"]
    # the bad run is left out of about e^-1 of the resamples: the lower end is 0
    assert boot_lo == 0.0 < wilson_lo
    assert boot_hi > wilson_hi
    # independent samples: the run bootstrap agrees with Wilson to sampling error
    rng = np.random.default_rng(3)
    independent = [[[200, int(rng.binomial(200, 0.05)), 10.0]] for _ in range(40)]
    (c,) = calibration_curve(independent, edges)
    width_w = c["wilson95"][1] - c["wilson95"][0]
    width_b = c["run_bootstrap95"][1] - c["run_bootstrap95"][0]
    assert 0.7 < width_b / width_w < 1.3
    # one contributing run: no bootstrap interval
    (d,) = calibration_curve([[[10, 1, 0.1]], [[0, 0, 0.0]]], edges)
    assert d["runs_with_samples"] == 1 and d["run_bootstrap95"] == [None, None]


def test_calibration_report_per_method_and_delta(record):
    rows = [[90, 0, 1e-9], [10, 1, 2e-5]] + [[0, 0, 0.0]] * 7
    runs = runs_from_records(
        [record(m, s, {"controller.delta": d}, calibration=rows)
         for m in ("ccmpc", "deterministic") for s in (1, 2) for d in (0.01, 0.1)]
    )  # fmt: skip
    report = calibration_report(runs, ("controller.delta",))
    assert [g["deltas"] for g in report["groups"]] == [[0.01], [0.1]]
    ccmpc = report["groups"][0]["methods"][0]
    assert ccmpc["method"] == "ccmpc" and ccmpc["runs"] == 2
    assert ccmpc["bins"][1]["samples"] == 20 and ccmpc["bins"][1]["violations"] == 2
    assert ccmpc["bins"][1]["mean_predicted"] == pytest.approx(2e-6)
    pooled = calibration_report(runs, (), default_delta=0.003)
    assert pooled["groups"][0]["deltas"] == [0.01, 0.1]  # swept values, not the default


def test_metrics_calibration_rows_keep_the_predicted_sum_and_read_rows_without_it(metrics):
    from ccmpc.analysis.metrics import RunMetrics

    m = RunMetrics.from_dict(metrics(calibration=[[10, 1, 0.25], [2, 0]]))
    assert m.calibration == ((10, 1, 0.25), (2, 0))
    assert m.to_dict()["calibration"] == [[10, 1, 0.25], [2, 0]]
    for bad in ([[1, 2]], [[1, 0, 2.0]], [[1, 0, -0.1]], [[1, 0, 0.1, 4]]):
        with pytest.raises(DataError, match="calibration"):
            RunMetrics.from_dict(metrics(calibration=bad))
