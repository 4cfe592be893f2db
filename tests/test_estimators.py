"""Tests of agvfleet.estimators: equations against references, guards, and behaviour."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from agvfleet.estimators import (KF, ConditionFactor, KalmanBank, NotReadyError, create,
                                 error_summary, names, run_series)
from agvfleet.estimators.synthetic import battery_like_series
from agvfleet.floor import heuristic_time_s

SEQ = [1.71, 1.69, 1.74, 1.80, 1.77, 1.85, 1.92, 1.88, 2.05, 2.21, 2.18, 2.40]
NEEDS_SOC = {"kf-soc"}


def feed(est, ys, soc0=1.0):
    for i, y in enumerate(ys):
        est.update(y, soc=soc0 - 0.01 * i)


def test_names_sorted_and_complete():
    n = names()
    assert n == sorted(n)
    for required in ("lsmw", "rls", "rls-vff", "kf", "kf-trend", "euclidean", "static",
                     "kf-adaptive", "kf-soc", "kf-cusum"):
        assert required in n


def test_create_unknown_name_lists_known():
    with pytest.raises(ValueError, match="unknown estimator 'nope'.*kf"):
        create("nope")


@pytest.mark.parametrize("name,kw,field", [
    ("kf", {"qq": 1.0}, "qq"), ("kf", {"r": 0.0}, "r"), ("kf", {"q": -1.0}, "q"),
    ("lsmw", {"l": 0}, "l"), ("lsmw", {"l": 2.5}, "l"), ("rls", {"lam": 1.5}, "lam"),
    ("rls", {"lam": 0.0}, "lam"), ("rls-vff", {"alpha1": 0.2}, "alpha1"),
    ("rls-vff", {"alpha3": 3.0}, "alpha3"), ("rls-vff", {"form": "x"}, "form"),
    ("rls-vff", {"k": 0}, "k"), ("static", {"n": 0}, "n"), ("euclidean", {"length_cm": -1}, "length_cm"),
    ("kf", {"q": float("nan")}, "q"), ("kf", {"r": "a"}, "r"),
    ("kf", {"x0": -5.0}, "x0"), ("kf", {"x0": 0}, "x0"), ("kf-trend", {"x0": -1.0}, "x0"),
    ("lsmw", {"l": 1e20}, "l"), ("lsmw", {"l": 2 ** 63}, "l"), ("rls-vff", {"k": 1e20}, "k"),
    ("kf-cusum", {"threshold": 0.0}, "threshold"), ("kf-cusum", {"drift": -1.0}, "drift"),
    ("kf-cusum", {"cv": 0.0}, "cv"), ("kf-cusum", {"clip": math.inf}, "clip"),
    ("kf-cusum", {"q_alarm": -1e-3}, "q_alarm"), ("kf-cusum", {"h": 4.0}, "'h'"),
])
def test_create_bad_parameter_names_it(name, kw, field):
    with pytest.raises(ValueError, match=field):
        create(name, **kw)


@pytest.mark.parametrize("name", names())
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf, 0.0, -1.0, "x", None, True, np.True_, 10 ** 400,
                                 np.array([1.0, 2.0])])
def test_bad_observation_raises_naming_value(name, bad):
    est = create(name)
    feed(est, [1.7, 1.8])  # also when the estimator is already running
    with pytest.raises(ValueError, match=re_escape(repr(bad))):
        est.update(bad, soc=0.5)
    fresh = create(name)
    with pytest.raises(ValueError, match=re_escape(repr(bad))):
        fresh.update(bad, soc=0.5)


def re_escape(s):
    import re
    return re.escape(s)


def test_kf_soc_needs_soc_and_checks_it():
    est = create("kf-soc")
    with pytest.raises(ValueError, match="soc"):
        est.update(1.7)
    with pytest.raises(ValueError, match="1.5"):
        est.update(1.7, soc=1.5)


@pytest.mark.parametrize("name", sorted(set(names()) - {"euclidean"}))
def test_predict_before_data_is_not_ready(name):
    est = create(name)
    assert not est.ready
    with pytest.raises(NotReadyError):
        est.predict()


# ------------------------------------------------------------------ LSMW
@pytest.mark.parametrize("l", [2, 3, 5, 8])
def test_lsmw_equals_numpy_lstsq_of_last_l(l):
    est = create("lsmw", l=l)
    for t, y in enumerate(SEQ):
        est.update(y)
        w = np.array(SEQ[max(0, t - l + 1): t + 1])
        if len(w) < 2:
            assert est.estimate == pytest.approx(w.mean()) and est.predict() == pytest.approx(w.mean())
            continue
        tau = np.arange(t - len(w) + 1, t + 1, dtype=float)  # absolute tau: same line
        X = np.column_stack([np.ones_like(tau), tau])
        theta, *_ = np.linalg.lstsq(X, w, rcond=None)
        assert est.estimate == pytest.approx(theta[0] + theta[1] * t, abs=1e-12)
        assert est.predict() == pytest.approx(theta[0] + theta[1] * (t + 1), abs=1e-12)


def test_lsmw_constant_is_window_mean():
    est = create("lsmw", l=4, trend=False)
    for t, y in enumerate(SEQ):
        est.update(y)
        assert est.predict() == est.estimate == pytest.approx(np.mean(SEQ[max(0, t - 3): t + 1]))


# ------------------------------------------------------------------ RLS
def test_rls_lam1_large_delta_matches_ols():
    est = create("rls", lam=1.0, delta=1e8)
    for t, y in enumerate(SEQ):
        est.update(y)
        if t < 1:
            continue
        tau = np.arange(t + 1, dtype=float)
        X = np.column_stack([np.ones_like(tau), tau])
        theta, *_ = np.linalg.lstsq(X, np.array(SEQ[: t + 1]), rcond=None)
        assert est.estimate == pytest.approx(theta[0] + theta[1] * t, abs=1e-6)
        assert est.predict() == pytest.approx(theta[0] + theta[1] * (t + 1), abs=1e-6)


def test_rls_forgetting_matches_weighted_ls():
    lam = 0.8
    est = create("rls", lam=lam, delta=1e9)
    for y in SEQ:
        est.update(y)
    n = len(SEQ)
    tau = np.arange(n, dtype=float)
    w = np.sqrt(lam ** (n - 1 - tau))
    X = np.column_stack([np.ones_like(tau), tau])
    theta, *_ = np.linalg.lstsq(X * w[:, None], np.array(SEQ) * w, rcond=None)
    assert est.estimate == pytest.approx(theta[0] + theta[1] * (n - 1), abs=1e-6)


def test_rls_long_run_symmetric_bounded_and_accurate():
    # Scaled stand-in for 10^7 updates (too slow for a unit test in pure Python): lam close
    # to 1 (memory 1e5 steps) over 2e4 steps of a slow line, so P shrinks towards the tiny
    # values a long lam = 1 run reaches; the filter re-centres tau, so the offset of tau
    # never enters. Checked: symmetry, PSD, the trace bound, and accuracy of the slope.
    # (`python benchmarks/bench_estimators.py` runs 10^7 updates at lam = 1 and 0.95.)
    est = create("rls", lam=1.0 - 1e-5, delta=100.0)
    rng = np.random.default_rng(3)
    ys = 2.0 + 1e-5 * np.arange(20000) + 0.01 * rng.standard_normal(20000)
    ys = np.abs(ys)
    max_trace = 0.0
    for y in ys.tolist():
        est.update(y)
        p = np.array(est.P)
        assert p[0, 1] == p[1, 0]
        max_trace = max(max_trace, p[0, 0] + p[1, 1])
        assert np.linalg.eigvalsh(p).min() >= -1e-15 if est.n_obs % 5000 == 0 else True
    assert max_trace <= 2 * 100.0 + 1e-9
    assert est.theta1 == pytest.approx(1e-5, abs=2e-6)
    assert est.estimate == pytest.approx(2.0 + 1e-5 * 19999, abs=0.01)
    # Strong forgetting, no new information in the slope direction for long: P must stay
    # bounded by the prior (wind-up guard) and finite.
    est2 = create("rls", lam=0.5, delta=10.0)
    for _ in range(5000):
        est2.update(1.7)
    p = np.array(est2.P)
    assert np.all(np.isfinite(p)) and np.trace(p) <= 20.0 + 1e-9
    assert est2.predict() == pytest.approx(1.7)


def test_rls_vff_forms_and_clamp():
    for form in ("error", "ratio"):
        est = create("rls-vff", form=form, alpha1=0.5, alpha2=10.0, alpha3=0.05, k=3,
                     lam_min=0.6, lam_max=0.999)
        lams = []
        for y in SEQ * 3:
            est.update(y)
            lams.append(est.lam)
            assert 0.6 <= est.lam <= 0.999
        assert len(set(lams)) > 2, form  # lambda actually varies
    # error form formula on a jump
    est = create("rls-vff", form="error", alpha1=0.5, alpha2=10.0, alpha3=0.05, lam_min=0.1)
    est.update(1.0)
    est.update(1.0)
    e = 2.0 - est.predict()
    est.update(2.0)
    expect = 1 - 0.5 * (math.atan(10.0 * (abs(e) - 0.05)) / math.pi + 0.5)
    assert est.lam == pytest.approx(expect)


def test_rls_vff_ratio_is_causal():
    # lambda at step t depends only on levels up to t-1: changing y_t does not change it.
    a = create("rls-vff", form="ratio", alpha1=0.9, alpha2=0.01, alpha3=1.0, k=2)
    b = create("rls-vff", form="ratio", alpha1=0.9, alpha2=0.01, alpha3=1.0, k=2)
    for y in SEQ[:6]:
        a.update(y)
        b.update(y)
    a.update(1.0)
    b.update(5.0)
    assert a.lam == b.lam


# ------------------------------------------------------------------ Kalman vs filterpy
def test_kf_matches_filterpy():
    from filterpy.kalman import KalmanFilter
    q, r, p0 = 1e-3, 2e-2, 0.5
    f = KalmanFilter(dim_x=1, dim_z=1)
    f.x = np.array([[SEQ[0]]])
    f.P = np.array([[p0]])
    f.F = f.H = np.array([[1.0]])
    f.Q = np.array([[q]])
    f.R = np.array([[r]])
    est = create("kf", q=q, r=r, x0=None, p0=p0)
    for y in SEQ:
        f.predict()
        assert est.predict() == pytest.approx(f.x[0, 0], abs=1e-9) if est.ready else True
        f.update(y)
        est.update(y)
        assert est.estimate == pytest.approx(f.x[0, 0], abs=1e-9)
        assert est.P == pytest.approx(f.P[0, 0], abs=1e-9)


@settings(max_examples=200, deadline=None)
@given(y=st.floats(1e-6, 1e6), x0=st.one_of(st.none(), st.floats(1e-3, 1e3)), q=st.floats(0.0, 10.0),
       r=st.floats(1e-6, 10.0), p0=st.floats(0.0, 10.0))
def test_kf_first_prediction_is_the_float_one_update_gives(y, x0, q, r, p0):
    fresh = create("kf", q=q, r=r, x0=x0, p0=p0)
    told = fresh.first_prediction(y)
    fresh.update(y)
    assert told == fresh.predict()
    assert fresh.first_prediction(y) is None  # (only a filter without observations knows)


def test_kf_first_prediction_is_none_where_it_cannot_know_and_checks_its_observation():
    with pytest.raises(ValueError):
        create("kf").first_prediction(-1.0)
    assert create("lsmw").first_prediction(2.0) is None  # the base: not known

    class Halving(KF):  # another update: the KF's first prediction is not its
        def update(self, y, soc=None):
            super().update(y / 2)

    assert Halving().first_prediction(2.0) is None
    # p0 + q beyond the floats: the gain is NaN, update() leaves x NaN and predict() raises; the
    # coordinator then makes the filter at the first report, as always, and fails there
    huge = create("kf", p0=1e308, q=1e308)
    assert huge.first_prediction(2.0) is None
    huge.update(2.0)
    with pytest.raises(NotReadyError):
        huge.predict()
    assert create("kf", x0=1.0, p0=1e308, q=1e308).first_prediction(2.0) is None


def test_kf_with_x0():
    est = create("kf", q=0.0, r=1.0, x0=2.0, p0=1.0)
    assert est.ready and est.predict() == 2.0
    est.update(4.0)
    assert est.estimate == pytest.approx(3.0) and est.P == pytest.approx(0.5)


def test_kf_trend_matches_filterpy():
    from filterpy.kalman import KalmanFilter
    q, qs, r, p0 = 1e-3, 1e-4, 2e-2, 0.7
    f = KalmanFilter(dim_x=2, dim_z=1)
    f.x = np.array([[SEQ[0]], [0.0]])
    f.P = np.eye(2) * p0
    f.F = np.array([[1.0, 1.0], [0.0, 1.0]])
    f.H = np.array([[1.0, 0.0]])
    f.Q = np.diag([q, qs])
    f.R = np.array([[r]])
    est = create("kf-trend", q=q, q_slope=qs, r=r, p0=p0)
    for y in SEQ:
        f.predict()
        f.update(y)
        est.update(y)
        assert est.estimate == pytest.approx(f.x[0, 0], abs=1e-9)
        assert est.slope == pytest.approx(f.x[1, 0], abs=1e-9)
        assert np.allclose(est.P, f.P, atol=1e-9)
        assert est.predict() == pytest.approx((f.F @ f.x)[0, 0], abs=1e-9)


# ------------------------------------------------------------------ properties
positive_seqs = st.lists(st.floats(min_value=0.05, max_value=50.0, allow_nan=False),
                         min_size=1, max_size=60)


@settings(max_examples=60, deadline=None)
@given(ys=positive_seqs)
def test_property_no_nan_and_level_filters_in_range(ys):
    lo, hi = min(ys), max(ys)
    for name in names():
        est = create(name)
        e, p = run_series(est, ys, soc=np.linspace(1.0, 0.1, len(ys)))
        assert np.all(np.isfinite(e)), name
        assert np.all(np.isfinite(p[1:])), name
    for est in (create("kf"), create("lsmw", trend=False), create("static"),
                create("kf", x0=None, q=1.0, r=1e-3)):
        e, _ = run_series(est, ys)
        assert np.all(e >= lo - 1e-9 * hi) and np.all(e <= hi * (1 + 1e-9)), est


# ------------------------------------------------------------------ baselines
def test_euclidean_ignores_observations():
    est = create("euclidean", length_cm=45.0)
    assert est.predict() == heuristic_time_s(45.0)
    feed(est, [3.0, 4.0])
    assert est.predict() == est.estimate == heuristic_time_s(45.0) and est.n_obs == 2


def test_static_freezes_after_n():
    est = create("static", n=3)
    feed(est, [1.0, 2.0, 3.0, 10.0, 20.0])
    assert est.estimate == est.predict() == pytest.approx(2.0) and est.frozen


# ------------------------------------------------------------------ beyond the paper
def _ahead_mae(name, seeds, gaps=False, **kw):
    out = []
    for s in seeds:
        y, soc, _ = battery_like_series(np.random.default_rng(s), n=400, gaps=gaps)
        e, p = run_series(create(name, **kw), y, soc)
        out.append(error_summary(y, e, p, mask=np.arange(len(y)) >= 1)["ahead_mae"])
    return float(np.mean(out))


def test_adaptive_beats_kf_one_step_ahead():
    seeds = range(5)  # defaults were tuned on seeds 100-105
    kf_default = _ahead_mae("kf", seeds)
    kf_tuned = _ahead_mae("kf", seeds, q=1e-3, r=1e-2)  # best of a q x r grid on these series
    for name, kw in (("kf-adaptive", {}), ("kf-soc", {"soc_unit": 0.98 / 399})):
        ours = _ahead_mae(name, seeds, **kw)
        assert ours < kf_default * 0.92, (name, ours, kf_default)
        assert ours < kf_tuned, (name, ours, kf_tuned)


def test_kf_soc_uses_soc_steps():
    # Same observations, one AGV drained twice as much between the last two: the
    # battery-aware prediction for the next traversal at a given SoC must differ.
    a, b = create("kf-soc"), create("kf-soc")
    ys = [1.6, 1.62, 1.65, 1.70, 1.76, 1.84]
    for i, y in enumerate(ys):
        a.update(y, soc=0.5 - 0.01 * i)
        b.update(y, soc=0.5 - 0.01 * i)
    assert a.predict(soc=0.44) == b.predict(soc=0.44)
    assert a.predict(soc=0.40) > a.predict(soc=0.44) > a.estimate


# ------------------------------------------------------------------ condition factor, bank, metrics
def test_condition_factor_transfers_to_unseen_arc():
    cf = ConditionFactor()
    rng = np.random.default_rng(1)
    for _ in range(200):
        ref = float(rng.choice([1.5, 1.2, 2.0]))
        cf.update(observed_s=1.3 * ref * (1 + 0.03 * rng.standard_normal()), reference_s=ref)
    assert cf.factor == pytest.approx(1.3, rel=0.02)
    assert cf.predict(3.0) == pytest.approx(3.9, rel=0.02)
    with pytest.raises(ValueError, match="reference_s"):
        cf.update(1.0, 0.0)
    with pytest.raises(ValueError, match="nan"):
        cf.update(math.nan, 1.0)
    with pytest.raises(ValueError, match="reference_s"):
        cf.update(1.0, math.inf)
    with pytest.raises(ValueError, match="observation"):
        cf.update(True, 1.0)
    # numpy floats and ints take the checked path, and learn as the same Python floats do
    plain, mixed = ConditionFactor(), ConditionFactor()
    plain.update(2.0, 1.5)
    mixed.update(np.float64(2.0), 1.5)
    plain.update(3.0, 2.0)
    mixed.update(3, np.float32(2.0))
    assert (mixed.factor, mixed.P, mixed.n_obs) == (plain.factor, plain.P, plain.n_obs)


def test_kalman_bank_matches_scalar_kf():
    rng = np.random.default_rng(5)
    bank = KalmanBank(50, q=1e-3, r=1e-2, p0=0.5)
    scalars = [create("kf", q=1e-3, r=1e-2, p0=0.5) for _ in range(50)]
    for _ in range(30):
        idx = rng.choice(50, size=20, replace=False)
        ys = 1.5 + rng.random(20)
        bank.update(idx, ys)
        for i, y in zip(idx.tolist(), ys.tolist()):
            scalars[i].update(y)
    for i in range(50):
        got = bank.predict(np.array([i]))[0]
        if scalars[i].ready:
            assert got == pytest.approx(scalars[i].predict(), abs=1e-12)
            assert bank.P[i] == pytest.approx(scalars[i].P, abs=1e-12)
        else:
            assert math.isnan(got)
    with pytest.raises(ValueError, match="repeat"):
        bank.update(np.array([1, 1]), np.array([1.0, 2.0]))
    with pytest.raises(ValueError, match="-1.0"):
        bank.update(np.array([1]), np.array([-1.0]))
    with pytest.raises(ValueError, match="50"):
        bank.predict(np.array([50]))


def test_error_summary_measures():
    ys = [2.0, 2.0, 4.0]
    e, p = run_series(create("lsmw", l=1, trend=False), ys)
    d = error_summary(ys, e, p)
    assert d["posterior_mae"] == 0.0  # the window of 1 follows the last observation exactly
    assert d["ahead_mae"] == pytest.approx(1.0) and d["n_ahead"] == 2
    assert d["ahead_rmse"] == pytest.approx(math.sqrt(2.0))
    assert d["ahead_rel"] == pytest.approx(0.25)


def test_a_bool_is_neither_a_time_nor_a_state_of_charge():
    est = create("kf-soc")
    with pytest.raises(ValueError, match="True"):
        est.update(True, soc=0.5)
    with pytest.raises(ValueError, match="soc=True"):
        est.update(1.7, soc=True)
    with pytest.raises(ValueError, match="soc=np.True_"):
        est.update(1.7, soc=np.True_)


@pytest.mark.parametrize("name,high", [("kf-adaptive", 10.0), ("kf-soc", 10.0), ("kf-soc", 100.0)])
def test_adaptive_trend_recovers_from_a_drop(name, high):
    # a step from high to 1 s: the trend dives below zero once; it must not stay there
    est = create(name)
    soc = [1.0]

    def step(y):
        soc[0] = max(0.0, soc[0] - 1e-5)
        est.update(y, soc=soc[0])
    for _ in range(200):
        step(high)
    for _ in range(2000):
        step(1.0)
        assert est.predict() > 0.0  # never a time <= 0, even right after the step
    assert est.predict() == pytest.approx(1.0, rel=0.02) and est.estimate == pytest.approx(1.0, rel=0.02)


@pytest.mark.parametrize("name,params", [
    ("kf-adaptive", {"q": 0.0, "q_slope": 0.0, "cv": 1e-9, "cv_min": 1e-9}),
    ("kf-soc", {"p0": 1e20}),
])
def test_adaptive_covariance_stays_positive_definite(name, params):
    est = create(name, **params)
    rng = np.random.default_rng(3)
    for i in range(5000):
        est.update(1.6 + 0.05 * rng.standard_normal(), soc=1.0 - 1e-4 * i)
        (p00, p01), (_, p11) = est.P
        assert p00 > 0.0 and p11 > 0.0 and p01 * p01 <= p00 * p11 * (1.0 + 1e-12)
    assert 1.4 < est.predict() < 1.8


@pytest.mark.parametrize("name", names())
def test_tiny_but_valid_times_stay_finite(name):
    est = create(name)
    feed(est, [1e-170, 2e-170, 1.5e-170])
    assert math.isfinite(est.predict()) and math.isfinite(est.estimate)


@pytest.mark.parametrize("name", [n for n in names() if n != "euclidean"])
def test_fresh_copies_behave_exactly_like_new_estimators(name):
    """The coordinator's per-arc estimators are copies of a pristine prototype: same state,
    same outputs as constructing each one, and independent of one another."""
    from agvfleet.estimators._base import fresh_copies

    make = fresh_copies(create(name))
    rng = np.random.default_rng(3)
    series = 2.0 + 0.1 * rng.standard_normal(60)
    socs = np.linspace(0.9, 0.4, 60)
    copy_a, copy_b, built = make(), make(), create(name)
    for y, soc in zip(series, socs):
        for est in (copy_a, built):
            est.update(float(y), soc=float(soc))
        assert copy_a.predict(soc=float(soc)) == built.predict(soc=float(soc))
        assert copy_a.estimate == built.estimate
    assert copy_b.n_obs == 0 and copy_a.n_obs == 60
    assert copy_a.params() == built.params()


def test_error_summary_needs_a_mask_of_the_series_shape():
    with pytest.raises(ValueError, match="mask"):
        error_summary([1.0, 2.0], [1.0, 2.5], [1.0, 2.0], mask=[True])


@pytest.mark.parametrize("name", names())
def test_a_copy_is_independent_of_the_original(name):
    import copy

    est, twin = create(name), create(name)
    feed(est, SEQ[:6])
    feed(twin, SEQ[:6])
    clone = copy.copy(est)
    assert clone.predict() == est.predict()
    feed(clone, [9.0] * 6, soc0=0.5)  # only the clone sees these
    est.update(SEQ[6], soc=0.9)
    twin.update(SEQ[6], soc=0.9)
    assert est.predict() == twin.predict() and est.n_obs == twin.n_obs


# ------------------------------------------------------------------ change-aware: kf-cusum
def _lognormal(rng, level_s, n, sigma=0.03):
    return level_s * np.exp(sigma * rng.standard_normal(n) - 0.5 * sigma * sigma)


def test_kf_cusum_without_alarms_is_the_relative_noise_trend_filter():
    # threshold out of reach: the filter must equal filterpy's with Q = diag(q, q_slope) l'^2
    # and R = (cv l')^2 at every step (l' = the predicted level)
    from filterpy.kalman import KalmanFilter
    q, qs, cv, p0 = 1e-4, 1e-6, 0.05, 0.02
    est = create("kf-cusum", q=q, q_slope=qs, cv=cv, p0=p0, threshold=1e300)
    f = KalmanFilter(dim_x=2, dim_z=1)
    f.x = np.array([[SEQ[0]], [0.0]])
    f.P = np.eye(2) * p0 * SEQ[0] ** 2
    f.F = np.array([[1.0, 1.0], [0.0, 1.0]])
    f.H = np.array([[1.0, 0.0]])
    for y in SEQ:
        lp = (f.F @ f.x)[0, 0]
        f.Q = np.diag([q, qs]) * lp * lp
        f.R = np.array([[(cv * lp) ** 2]])
        f.predict()
        f.update(y)
        est.update(y)
        assert est.estimate == pytest.approx(f.x[0, 0], abs=1e-12)
        assert est.slope == pytest.approx(f.x[1, 0], abs=1e-12)
        assert np.allclose(est.P, f.P, atol=1e-12)
    assert est.alarms == 0


def test_kf_cusum_follows_a_step_faster_than_the_same_filter_without_detector():
    # a slow zone switched on: x1.8 from traversal 200 on a 2 s arc, 3 % noise. Error of the
    # one-step-ahead prediction over traversals 3..10 after the switch, 20 seeded series:
    # kf-cusum (defaults) vs kf-trend with the same noise settings in absolute terms
    sd_after = 0.03 * 2.0 * 1.8
    d = create("kf-cusum").params()
    same = {"q": d["q"] * 4, "q_slope": d["q_slope"] * 4, "r": (d["cv"] * 2.0) ** 2, "p0": d["p0"] * 4}
    for seed in range(20):
        rng = np.random.default_rng(seed)
        ys = _lognormal(rng, 2.0, 300) * np.where(np.arange(300) >= 200, 1.8, 1.0)
        _, ours = run_series(create("kf-cusum"), ys)
        _, plain = run_series(create("kf-trend", **same), ys)
        window = slice(203, 211)
        assert np.abs(ys - ours)[window].mean() < 2.5 * sd_after, seed
        assert np.abs(ys - plain)[window].mean() > 10 * sd_after, seed
    est = create("kf-cusum")
    for y in [2.0] * 50 + [3.6]:
        est.update(y)
    assert est.alarms == 1
    assert est.estimate == pytest.approx(3.6, rel=0.01)  # the gain opened to ~1 on the alarm


def test_kf_cusum_rarely_alarms_on_a_stationary_series():
    # 5 x 20,000 traversals of a constant 2 s arc with 3 % lognormal noise: fewer than one
    # (false) alarm per 500 observations, and the one-step-ahead error no worse than the
    # same filter without a detector by more than 2 %
    for seed in range(5):
        ys = _lognormal(np.random.default_rng(100 + seed), 2.0, 20_000)
        est = create("kf-cusum")
        _, ours = run_series(est, ys)
        _, plain = run_series(create("kf-cusum", threshold=1e300), ys)
        assert est.alarms < 20_000 / 500, (seed, est.alarms)
        assert np.abs(ys - ours)[1:].mean() < 1.02 * np.abs(ys - plain)[1:].mean(), seed


def test_kf_cusum_as_the_coordinators_estimator():
    from agvfleet.floor import ShopFloor
    from agvfleet.costs import CostModel

    floor = ShopFloor.builtin("grid:3x3")
    char = {(u, v): 2.0 for u, v in floor.graph.edges}
    u, v = next(iter(char))
    costs = CostModel(floor, "estimated", "kf-cusum", characterisation=char)
    rng = np.random.default_rng(4)
    ys = _lognormal(rng, 2.0, 60) * np.where(np.arange(60) >= 40, 1.8, 1.0)
    predicted = [costs.observe("A", u, v, float(y), soc=0.9) for y in ys]
    assert abs(predicted[45] - 3.6) < 0.2 and abs(predicted[39] - 2.0) < 0.1
