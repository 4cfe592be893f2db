"""Experiment I: on-line estimators of one cost parameter over a full battery drain.

Protocol (the paper's Experiment I, re-run on the simulated physics)
--------------------------------------------------------------------
* One AGV with a full, cold pack (``Vehicle(Battery(soc=1.0))``) repeats arc ``516`` of
  ``ShopFloor.builtin("paper-map")`` with ``Physics().drive`` until the battery reaches
  cut-off and the AGV halts (the halted, partial traversal is not an observation). One
  such drain is an *epoch*; epoch ``i`` draws its noise from child ``i`` of
  ``numpy.random.SeedSequence(seed)``. The series C0 = the reported traversal times.
* Every estimator runs on line over each series (``metrics.run_series``): before each
  traversal it predicts it (``predict(soc=soc at the start)``), then ingests it
  (``update(y, soc=...)``).
* Fair tuning: every method's parameters are chosen by the same small grid search
  (:data:`METHODS`) minimising the one-step-ahead MAE on separate *training* epochs;
  the chosen parameters are then evaluated on the other (*evaluation*) epochs. The
  package defaults (the paper gives only l = 5) are also evaluated untuned, as
  ``<method> (default)``.
* Errors (``metrics.error_summary``, from the second traversal on): a-posteriori
  |y_t - estimate after y_t| (the paper's) and one-step-ahead |y_t - prediction before
  y_t|, per phase of the drain by SoC at the start of the traversal: ``early`` (SoC >
  0.9, warm-up and the steep first voltage fall), ``end`` (SoC < 0.1, the knee) and
  ``flat`` (between); ``all``. Mean and std over the evaluation epochs.
* ``oracle`` is a reference, not an estimator: it predicts the true expected cost C of
  each traversal (only the physics knows it), so its error is the noise floor.
* Abrupt changes: as many *change drains* again (child ``n + i`` of the same seed
  sequence, after the ``n`` drains above), in which a slow zone is switched on and off
  :data:`SLOW_ZONES` times on the measured arc: while the SoC at the start of a traversal
  is in a zone's span, the physics' time (and the true C) is multiplied by the zone's
  factor F (the charge drawn stays the physics'). The zones (:func:`draw_slow_zones`, from
  a child of the epoch's seed) lie in the flat span, so the change is the only event
  there. Phase ``change`` = the :data:`CHANGE_WINDOW` traversals from each switch on and
  each switch off, over the evaluation change drains; the other phases are over the
  plain evaluation drains as before. Every method is tuned on *all* training epochs, the
  plain and the change drains (the mean of their one-step-ahead MAEs).

Outputs (in ``out_dir``): exp1_errors.csv (method, metric, phase, mean, std),
exp1_errors.md, exp1_params.json, exp1_<method>.png (paper style), exp1_overlay.png,
exp1_change.png (predictions around a switch on and a switch off).
"""

from __future__ import annotations

import itertools
import json
import math
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from agvfleet.estimators import create, error_summary, run_series
from agvfleet.floor import ShopFloor
from agvfleet.physics import Battery, Physics, Vehicle
from experiments.report import require_files

ARC = "516"
METRICS = ("posterior_mae", "posterior_rmse", "ahead_mae", "ahead_rmse", "ahead_rel")
PHASES = ("all", "early", "flat", "end", "change")
DRAIN_PHASES = PHASES[:4]   # over the plain drains; "change" over the change drains
EPOCHS_DEFAULT = (2, 4)   # (training, evaluation), of each kind: plain and change drains
EPOCHS_FULL = (4, 16)
FILES = ("exp1_errors.csv", "exp1_errors.md", "exp1_params.json", "exp1_overlay.png",
         "exp1_change.png")
#: Slow zones per change drain, the SoC span they lie in, each one's length (in SoC:
#: 0.03-0.08 is ~75-200 traversals of the 1900 mAh pack) and time factor F (uniform).
SLOW_ZONES = 3
SLOW_SOC = (0.15, 0.85)
SLOW_LENGTH_SOC = (0.03, 0.08)
SLOW_FACTOR = (1.5, 2.0)
#: Phase "change": this many traversals from each switch (on or off), the switch included.
CHANGE_WINDOW = 20


def _grid(**axes: list) -> list[dict]:
    keys = list(axes)
    return [dict(zip(keys, vals)) for vals in itertools.product(*(axes[k] for k in keys))]


#: method -> (package default parameters, tuning grid). Same search for every method.
METHODS: dict[str, tuple[dict, list[dict]]] = {
    "lsmw": ({"l": 5}, _grid(l=[3, 5, 8, 12, 20, 40], trend=[True, False])),
    "rls": ({}, _grid(lam=[0.8, 0.9, 0.95, 0.98, 0.99, 0.995])),
    "rls-vff": ({}, _grid(form=["ratio"], alpha1=[0.9, 0.98, 0.995], alpha2=[0.005, 0.02, 0.05],
                          alpha3=[0.1, 0.5], k=[5, 20])
                + _grid(form=["error"], alpha1=[1 / 3, 0.5], alpha2=[10.0, 50.0],
                        alpha3=[0.05, 0.1, 0.2])),
    "kf": ({}, _grid(q=[1e-6, 1e-5, 1e-4, 1e-3, 1e-2], r=[1e-3, 1e-2, 1e-1])),
    "kf-trend": ({}, _grid(q=[1e-6, 1e-5, 1e-4], q_slope=[1e-9, 1e-8, 1e-7, 1e-6], r=[3e-3, 1e-2])),
    "kf-adaptive": ({}, _grid(q=[1e-7, 1e-6, 1e-5], q_slope=[1e-9, 1e-8, 1e-7],
                              fade_at=[1.5, 2.0, 3.0])),
    "kf-soc": ({}, _grid(q=[1e-7, 1e-6, 1e-5], q_slope=[1e-9, 1e-8, 1e-7], fade_at=[1.5, 2.0, 3.0])),
    "kf-cusum": ({}, _grid(q=[1e-7, 1e-6, 1e-5], q_slope=[1e-10, 1e-9], cv=[0.02, 0.03, 0.05],
                           q_alarm=[1e-4, 1e-3])),
    "static": ({}, _grid(n=[1, 3, 10])),
    "euclidean": ({}, [{}]),
}
#: The paper's three methods (its RLS is the variable-forgetting one).
PAPER_METHODS = ("lsmw", "rls-vff", "kf")
#: The paper's estimators, both RLS variants (the rivals of the change-aware methods).
PAPER_ALL = ("lsmw", "rls", "rls-vff", "kf")
#: The change-aware methods (issue #16).
CHANGE_METHODS = ("kf-cusum",)


def draw_slow_zones(rng: np.random.Generator, zones: int = SLOW_ZONES
                    ) -> list[tuple[float, float, float]]:
    """``zones`` slow zones ``(soc_on, soc_off, factor)``, soc_on > soc_off: one in each of
    ``zones`` equal slices of :data:`SLOW_SOC` (top first), of a length uniform in
    :data:`SLOW_LENGTH_SOC` at a uniform place in its slice, factor uniform in :data:`SLOW_FACTOR`.

    >>> z = draw_slow_zones(np.random.default_rng(0))
    >>> len(z), all(0.15 <= off < on <= 0.85 and 1.5 <= f <= 2.0 for on, off, f in z)
    (3, True)
    """
    edges = np.linspace(SLOW_SOC[1], SLOW_SOC[0], zones + 1)
    out = []
    for top, bottom in zip(edges, edges[1:]):
        length = float(rng.uniform(*SLOW_LENGTH_SOC))
        on = float(rng.uniform(bottom + length, top))
        out.append((on, on - length, float(rng.uniform(*SLOW_FACTOR))))
    return out


def drain_series(rng: np.random.Generator, physics: Physics, length_cm: float, surface: float,
                 capacity_mah: float = 1900.0,
                 zones: list[tuple[float, float, float]] = ()) -> dict[str, np.ndarray]:
    """One epoch: drive the arc from a full cold pack until halt; the reported series.

    A traversal starting at a SoC in (soc_off, soc_on] of one of ``zones`` takes ``factor``
    times the physics' time (observed and expected); ``factor`` holds it per traversal.
    """
    veh = Vehicle(battery=Battery(soc=1.0, capacity_mah=capacity_mah))
    ys, socs, truth, factors = [], [], [], []
    while not veh.battery.empty:
        expected = physics.expected_traversal_s(veh, length_cm, surface)
        f = next((fz for on, off, fz in zones if off < veh.battery.soc <= on), 1.0)
        d = physics.drive(veh, length_cm, surface, rng)
        if not d.completed:
            break
        ys.append(d.duration_s * f)
        socs.append(d.soc_start)
        truth.append(expected * f)
        factors.append(f)
    return {"y": np.array(ys), "soc": np.array(socs), "truth": np.array(truth),
            "factor": np.array(factors), "zones": list(zones)}


def phase_masks(soc: np.ndarray) -> dict[str, np.ndarray]:
    valid = np.arange(soc.size) >= 1  # the first traversal has no prediction for anyone
    return {"all": valid, "early": valid & (soc > 0.9), "end": valid & (soc < 0.1),
            "flat": valid & (soc <= 0.9) & (soc >= 0.1)}


def switches(factor: np.ndarray) -> np.ndarray:
    """Indices of the traversals where the slow-zone factor differs from the one before."""
    return np.flatnonzero(factor[1:] != factor[:-1]) + 1


def change_masks(factor: np.ndarray, window: int = CHANGE_WINDOW) -> dict[str, np.ndarray]:
    """``all`` and ``change``: the ``window`` traversals from each switch on or off."""
    valid = np.arange(factor.size) >= 1
    near = np.zeros(factor.size, bool)
    for i in switches(factor):
        near[i:i + window] = True
    return {"all": valid, "change": valid & near}


def _evaluate(name: str, params: dict, series: dict, length_cm: float) -> tuple[dict, np.ndarray, np.ndarray]:
    if name == "oracle":
        est = pred = series["truth"]
    else:
        kw = dict(params)
        if name == "euclidean":
            kw["length_cm"] = length_cm
        est, pred = run_series(create(name, **kw), series["y"], series["soc"])
    masks = change_masks(series["factor"]) if series["zones"] else phase_masks(series["soc"])
    return ({ph: error_summary(series["y"], est, pred, mask=m) for ph, m in masks.items()}, est, pred)


def _tune(name: str, grid: list[dict], train: list[dict], length_cm: float) -> dict:
    best, best_score = grid[0], math.inf
    for params in grid:
        score = float(np.mean([_evaluate(name, params, s, length_cm)[0]["all"]["ahead_mae"]
                               for s in train]))
        if score < best_score:
            best, best_score = params, score
    return best


def _plot_method(path: Path, label: str, series: dict, est: np.ndarray) -> None:
    import matplotlib.pyplot as plt
    y = series["y"]
    err = np.abs(y - est)
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    t = np.arange(y.size)
    top.plot(t, est, color="blue", lw=0.8, label="estimate")
    top.set_ylabel("estimate (s)")
    ax2 = top.twinx()
    ax2.plot(t, err, color="green", lw=0.5, label="|y - estimate|")
    ax2.axhline(err[1:].mean(), color="red", lw=2.5, label=f"mean error {err[1:].mean():.3g} s")
    ax2.set_ylabel("a-posteriori error (s)")
    ax2.set_ylim(0, max(np.quantile(err, 0.995) * 1.5, 1e-6))
    h1, l1 = top.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    top.legend(h1 + h2, l1 + l2, loc="upper left", fontsize=8)
    top.set_title(f"Experiment I, arc {ARC}: {label}")
    bottom.plot(t, y, color="black", lw=0.6)
    bottom.set_ylabel("observed C0 (s)")
    bottom.set_xlabel("traversal")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _plot_overlay(path: Path, series: dict, preds: dict[str, np.ndarray]) -> None:
    import matplotlib.pyplot as plt
    y = series["y"]
    t = np.arange(y.size)
    fig, axes = plt.subplots(1, 2, figsize=(13, 5))
    zooms = [(0, y.size), (int(np.argmax(series["soc"] < 0.1)) - 20, y.size)]
    for ax, (a, b) in zip(axes, zooms):
        ax.plot(t[a:b], y[a:b], ".", color="0.6", ms=2, label="observed")
        for name, p in preds.items():
            ax.plot(t[a:b], p[a:b], lw=0.9, label=name)
        ax.set_xlabel("traversal")
        ax.set_ylabel("one-step-ahead prediction (s)")
    axes[0].set_ylim(np.quantile(y, 0.001) * 0.95, np.quantile(y, 0.99) * 1.05)
    axes[0].set_title(f"all methods (tuned), arc {ARC}")
    axes[1].set_title("the knee before cut-off (SoC < 0.1)")
    axes[1].legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _epochs(seed: int, n_train: int, n_eval: int, length_cm: float, surface: float,
            capacity_mah: float) -> tuple[list[dict], list[dict]]:
    """The plain drains (children 0 .. n-1 of the seed sequence) and the change drains
    (children n .. 2n-1; their slow zones from the first child of each one's seed)."""
    from tqdm import tqdm

    physics = Physics()
    root = np.random.SeedSequence(seed)
    plain, change = root.spawn(n_train + n_eval), root.spawn(n_train + n_eval)
    jobs = [(c, ()) for c in plain] + [(c, draw_slow_zones(np.random.default_rng(c.spawn(1)[0])))
                                       for c in change]
    bar = tqdm(jobs, desc="exp1 epochs", disable=not sys.stderr.isatty())
    series = [drain_series(np.random.default_rng(c), physics, length_cm, surface, capacity_mah, zones)
              for c, zones in bar]
    return series[:n_train + n_eval], series[n_train + n_eval:]


def _rows(label: str, per_epoch: list[dict], phases: tuple[str, ...]) -> list[dict]:
    """One row per (phase, metric): mean and std over the epochs (NaNs left out)."""
    rows = []
    for phase in phases:
        for metric in METRICS:
            vals = np.array([e[phase][metric] for e in per_epoch], float)
            vals = vals[np.isfinite(vals)]
            rows.append({"method": label, "metric": metric, "phase": phase,
                         "mean": float(vals.mean()) if vals.size else math.nan,
                         "std": float(vals.std(ddof=1)) if vals.size > 1 else (0.0 if vals.size else math.nan)})
    return rows


def run(out_dir: Path, full: bool = False, seed: int = 2016, *,
        epochs: tuple[int, int] | None = None, capacity_mah: float = 1900.0) -> list[Path]:
    """Run Experiment I into ``out_dir``; return the files written.

    ``epochs`` = (training, evaluation) drains of each kind, plain and change (default
    (2, 4), full (4, 16)); ``capacity_mah`` shrinks the pack for quick runs (tests),
    1900 mAh is the real one.
    """
    import matplotlib
    matplotlib.use("Agg")

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    n_train, n_eval = epochs or (EPOCHS_FULL if full else EPOCHS_DEFAULT)
    if n_train < 1 or n_eval < 1:
        raise ValueError(f"epochs={epochs!r}: need at least 1 training and 1 evaluation epoch")
    floor = ShopFloor.builtin("paper-map")
    u, v = floor.named_arc(ARC)
    length_cm, surface = floor.arc_length_cm(u, v), floor.arc_surface(u, v)
    plain, change = _epochs(seed, n_train, n_eval, length_cm, surface, capacity_mah)
    train, evaluation, change_eval = plain[:n_train] + change[:n_train], plain[n_train:], change[n_train:]

    chosen = {name: _tune(name, grid, train, length_cm) for name, (_, grid) in METHODS.items()}
    runs: list[tuple[str, str, dict]] = [("oracle", "oracle", {})]
    for name, (default, _) in METHODS.items():
        runs.append((name, name, chosen[name]))
        if name != "euclidean":
            runs.append((f"{name} (default)", name, default))

    rows = []
    first_eval: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    first_change: dict[str, np.ndarray] = {}
    for label, name, params in runs:
        outs = [_evaluate(name, params, s, length_cm) for s in evaluation]
        first_eval[label] = outs[0][1:]
        changes = [_evaluate(name, params, s, length_cm) for s in change_eval]
        first_change[label] = changes[0][2]
        rows += _rows(label, [o[0] for o in outs], DRAIN_PHASES) + _rows(label, [c[0] for c in changes], ("change",))
    df = pd.DataFrame(rows, columns=["method", "metric", "phase", "mean", "std"])
    written = [out_dir / "exp1_errors.csv", out_dir / "exp1_errors.md", out_dir / "exp1_params.json"]
    df.to_csv(written[0], index=False, float_format="%.6g")
    protocol = _protocol(seed, n_train, n_eval, capacity_mah, length_cm, surface, plain, change, chosen)
    written[2].write_text(json.dumps(protocol, indent=2, default=float) + "\n")
    written[1].write_text(_markdown(df, protocol))

    ev0 = evaluation[0]
    for name in METHODS:
        p = out_dir / f"exp1_{name}.png"
        _plot_method(p, f"{name} {chosen[name]}", ev0, first_eval[name][0])
        written.append(p)
    p = out_dir / "exp1_overlay.png"
    _plot_overlay(p, ev0, {n: first_eval[n][1] for n in METHODS if n not in ("euclidean",)})
    written.append(p)
    p = out_dir / "exp1_change.png"
    _plot_change(p, change_eval[0], {n: first_change[n] for n in ("oracle",) + PAPER_ALL + CHANGE_METHODS})
    written.append(p)
    return written


def _protocol(seed: int, n_train: int, n_eval: int, capacity_mah: float, length_cm: float,
              surface: float, plain: list[dict], change: list[dict], chosen: dict) -> dict:
    return {
        "arc": ARC, "length_cm": length_cm, "surface": surface, "seed": seed,
        "epochs_train": n_train, "epochs_eval": n_eval, "capacity_mah": capacity_mah,
        "traversals_per_epoch": [int(s["y"].size) for s in plain],
        "tuned_params": chosen, "default_params": {k: d for k, (d, _) in METHODS.items()},
        "grid_sizes": {k: len(g) for k, (_, g) in METHODS.items()},
        "tuning": "mean one-step-ahead MAE over the training drains, plain and change",
        "change": {
            "epochs_train": n_train, "epochs_eval": n_eval, "window": CHANGE_WINDOW,
            "traversals_per_epoch": [int(s["y"].size) for s in change],
            "switches_per_epoch": [int(switches(s["factor"]).size) for s in change],
            "zones_soc_on_off_factor": [[[round(x, 6) for x in z] for z in s["zones"]] for s in change],
        },
    }


def _plot_change(path: Path, series: dict, preds: dict[str, np.ndarray]) -> None:
    """One-step-ahead predictions around the first switch on and the first switch off."""
    import matplotlib.pyplot as plt
    y = series["y"]
    t = np.arange(y.size)
    sw = switches(series["factor"])
    fig, axes = plt.subplots(1, 2, figsize=(13, 5), sharey=True)
    for ax, i, what in zip(axes, sw[:2], ("switched on", "switched off")):
        a, b = max(int(i) - 10, 1), min(int(i) + 2 * CHANGE_WINDOW, y.size)
        ax.plot(t[a:b], y[a:b], ".", color="0.5", ms=4, label="observed")
        for name, p in preds.items():
            ax.plot(t[a:b], p[a:b], lw=2.0 if name in CHANGE_METHODS else 1.0,
                    ls=":" if name == "oracle" else "-", label=name)
        ax.axvspan(i, min(i + CHANGE_WINDOW, b) - 1, color="orange", alpha=0.12)
        ax.set_title(f"slow zone x{series['factor'][sw[0]]:.2f} {what} at traversal {i}")
    if not sw.size:  # a pack too small to see a zone: the figure says so
        axes[0].set_title("no slow zone switched in this drain")
        ax.set_xlabel("traversal")
    axes[0].set_ylabel("one-step-ahead prediction (s)")
    axes[1].legend(fontsize=8)
    fig.suptitle(f"Experiment I, arc {ARC}: an abrupt change (shaded: phase 'change')")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _table(df: pd.DataFrame, methods: list[str], metrics: list[str], phase: str) -> str:
    sub = df[df["phase"] == phase]
    head = "| method | " + " | ".join(metrics) + " |\n|---|" + "---:|" * len(metrics) + "\n"
    lines = []
    for m in methods:
        cells = []
        for metric in metrics:
            r = sub[(sub["method"] == m) & (sub["metric"] == metric)]
            cells.append(f"{r['mean'].iloc[0]:.4f} ± {r['std'].iloc[0]:.4f}" if len(r) else "")
        lines.append(f"| {m} | " + " | ".join(cells) + " |")
    return head + "\n".join(lines) + "\n"


def _value(df: pd.DataFrame, method: str, metric: str, phase: str = "all") -> float:
    r = df[(df["method"] == method) & (df["metric"] == metric) & (df["phase"] == phase)]
    return float(r["mean"].iloc[0])


def _std(df: pd.DataFrame, method: str, metric: str, phase: str = "all") -> float:
    r = df[(df["method"] == method) & (df["metric"] == metric) & (df["phase"] == phase)]
    return float(r["std"].iloc[0])


def _ranking(df: pd.DataFrame, methods: list[str], metric: str) -> tuple[str, bool]:
    """``methods`` smallest ``metric`` first, joined by '<', or by '~' where two neighbours
    differ by no more than the larger std over the evaluation drains; and whether every
    step of the ranking is a clear one."""
    ranked = sorted(methods, key=lambda m: _value(df, m, metric))
    text, clear = ranked[0], True
    for a, b in zip(ranked, ranked[1:]):
        close = _value(df, b, metric) - _value(df, a, metric) <= max(_std(df, a, metric), _std(df, b, metric))
        clear = clear and not close
        text += f" {'~' if close else '<'} {b}"
    return text, clear


def _paper_verdict(df: pd.DataFrame) -> tuple[str, str]:
    """The paper's methods ranked by a-posteriori MAE, and whether its ordering holds."""
    ranked = sorted(PAPER_METHODS, key=lambda m: _value(df, m, "posterior_mae"))
    text, clear = _ranking(df, list(PAPER_METHODS), "posterior_mae")
    if ranked != ["kf", "rls-vff", "lsmw"]:
        return text, "does not hold"
    if clear:
        return text, "holds"
    return text, "holds only in the order of the means (some neighbours are indistinguishable)"


def _markdown(df: pd.DataFrame, protocol: dict) -> str:
    tuned = ["oracle"] + list(METHODS)
    default = [f"{m} (default)" for m in METHODS if m != "euclidean"]
    order = lambda metric, ms: sorted(ms, key=lambda m: _value(df, m, metric))  # noqa: E731
    post_text, paper_verdict = _paper_verdict(df)
    paper_ahead = order("ahead_mae", list(PAPER_METHODS))
    best_ahead = order("ahead_mae", list(METHODS))
    kf_a, kf_p = _value(df, "kf", "ahead_mae"), _value(df, "kf", "posterior_mae")
    noise = _value(df, "oracle", "ahead_mae")
    lsmw_d, vff_d, kf_d = (_value(df, f"{m} (default)", "posterior_mae") for m in ("lsmw", "rls-vff", "kf"))
    parts = [
        f"# Experiment I: estimating C0 of arc {protocol['arc']} over a battery drain\n",
        f"Epochs: {protocol['epochs_train']} training + {protocol['epochs_eval']} evaluation drains "
        f"(seed {protocol['seed']}), {min(protocol['traversals_per_epoch'])}-"
        f"{max(protocol['traversals_per_epoch'])} traversals each, and as many change drains with "
        f"{SLOW_ZONES} slow zones each (phase `change`). Parameters tuned by grid search on all "
        "training drains, plain and change (one-step-ahead MAE); mean ± std over the evaluation "
        "drains; seconds (ahead_rel: fraction). `oracle` predicts the true expected cost: its "
        "error is the noise floor.\n",
        "## Tuned, whole drain\n", _table(df, tuned, list(METRICS), "all"),
        "\n## Package defaults, untuned (the paper gives only LSMW l = 5)\n",
        _table(df, default, list(METRICS), "all"),
        "\n## One-step-ahead MAE by phase (tuned)\n",
        _table(df, tuned, ["ahead_mae"], "early").replace("ahead_mae", "early")
        + "\n" + _table(df, tuned, ["ahead_mae"], "flat").replace("ahead_mae", "flat")
        + "\n" + _table(df, tuned, ["ahead_mae"], "end").replace("ahead_mae", "end"),
        _change_section(df, protocol),
        "\n## Tuned parameters\n",
        "\n".join(f"* `{k}`: {v}" for k, v in protocol["tuned_params"].items()) + "\n",
        "\n## What this says\n",
        f"* The paper reports LSMW > RLS > KF in (a-posteriori) error, of orders 1e-1, 1e-2, 1e-3. "
        f"Here, untuned, the a-posteriori MAE is LSMW {lsmw_d:.3g}, RLS-VFF {vff_d:.3g}, KF {kf_d:.3g} s "
        f"(order {' < '.join(order('posterior_mae', [m + ' (default)' for m in PAPER_METHODS]))}); "
        f"tuned (for one-step-ahead error), {post_text} (smallest first; '~': within one std "
        f"over the evaluation drains). The paper's ordering "
        f"{paper_verdict} in the tuned a-posteriori metric, and the three differ by a factor of "
        f"{max(_value(df, m, 'posterior_mae') for m in PAPER_METHODS) / min(_value(df, m, 'posterior_mae') for m in PAPER_METHODS):.2f}, "
        f"not by orders of magnitude: with {100 * _value(df, 'oracle', 'ahead_rel'):.1f} % mean "
        f"relative measurement noise no method's error can be far below the noise.",
        "* The a-posteriori error |y_t - estimate after y_t| rewards a filter for following the "
        "last observation: a filter with gain 1 (or LSMW with a window of 1) has zero "
        "a-posteriori error and is useless for planning. Smaller a-posteriori error mostly "
        "means a larger gain, not a better estimate of the cost.",
        f"* The one-step-ahead error |y_t - prediction before y_t| is the one a planner lives with. "
        f"Its order for the paper's methods (tuned) is {' < '.join(paper_ahead)}; over all methods "
        f"the best are {', '.join(best_ahead[:3])}. Tuned KF: {kf_a:.4f} s ahead "
        f"({kf_p:.4f} s a-posteriori); the noise floor (oracle) is {noise:.4f} s, so most of "
        f"every method's one-step-ahead error is measurement noise, and the differences between "
        f"methods are decided in the early fall and the knee (phase tables).",
        f"* Beyond the paper: kf-adaptive {_value(df, 'kf-adaptive', 'ahead_mae'):.4f} s and kf-soc "
        f"{_value(df, 'kf-soc', 'ahead_mae'):.4f} s ahead vs kf {kf_a:.4f} s; in the knee "
        f"(SoC < 0.1) kf-adaptive {_value(df, 'kf-adaptive', 'ahead_mae', 'end'):.4f} vs kf "
        f"{_value(df, 'kf', 'ahead_mae', 'end'):.4f} s.",
        "* " + _change_sentence(df),
        f"* Baselines: static {_value(df, 'static', 'ahead_mae'):.3f} s and euclidean "
        f"{_value(df, 'euclidean', 'ahead_mae'):.3f} s one-step-ahead MAE: a fixed cost misses the "
        f"drain entirely.",
    ]
    return "\n".join(parts) + "\n"


def _above(df: pd.DataFrame, method: str, phase: str) -> float:
    """One-step-ahead MAE above the noise floor (minus the oracle's), s."""
    return _value(df, method, "ahead_mae", phase) - _value(df, "oracle", "ahead_mae", phase)


def _change_section(df: pd.DataFrame, protocol: dict) -> str:
    ch = protocol["change"]
    methods = ["oracle"] + list(METHODS)
    head = ("| method | change | change above floor | change a-posteriori | whole drain above floor |\n"
            "|---|---:|---:|---:|---:|\n")
    lines = [f"| {m} | {_value(df, m, 'ahead_mae', 'change'):.4f} ± {_std(df, m, 'ahead_mae', 'change'):.4f} "
             f"| {_above(df, m, 'change'):.4f} | {_value(df, m, 'posterior_mae', 'change'):.4f} "
             f"| {_above(df, m, 'all'):.4f} |" for m in methods]
    return (f"\n## An abrupt change: a slow zone on the measured arc (tuned)\n\n"
            f"{ch['epochs_eval']} evaluation change drains, {min(ch['switches_per_epoch'])}-"
            f"{max(ch['switches_per_epoch'])} switches each (zones x{SLOW_FACTOR[0]}-{SLOW_FACTOR[1]}, "
            f"{SLOW_LENGTH_SOC[0]}-{SLOW_LENGTH_SOC[1]} of the charge long, in the flat span). "
            f"`change`: one-step-ahead MAE over the {ch['window']} traversals from each switch on "
            "and off (the switch included: there no method can know); 'above floor' = minus the "
            "oracle's, which knows the zone; whole drain = phase `all` of the plain drains.\n\n"
            + head + "\n".join(lines) + "\n")


def _change_sentence(df: pd.DataFrame) -> str:
    """The change phase in one sentence: the change-aware method against the paper's."""
    change = {m: _above(df, m, "change") for m in PAPER_ALL + CHANGE_METHODS}
    drain = {m: _above(df, m, "all") for m in PAPER_ALL + CHANGE_METHODS}
    best_ch = min(PAPER_ALL, key=change.__getitem__)
    best_all = min(PAPER_ALL, key=drain.__getitem__)
    others = ", ".join(f"{p} {change[p]:.4f}" for p in PAPER_ALL if p != best_ch)
    parts = [f"An abrupt change (a slow zone x{SLOW_FACTOR[0]}-{SLOW_FACTOR[1]} switched on and off "
             f"on the measured arc): over the {CHANGE_WINDOW} traversals from each switch, the "
             "one-step-ahead MAE above the noise floor is"]
    for m in CHANGE_METHODS:
        parts.append(f"{change[m]:.4f} s for {m}, against {change[best_ch]:.4f} s for the best paper "
                     f"method ({best_ch}; {others}): {change[m] / change[best_ch]:.2f}x; over a whole "
                     f"drain {drain[m]:.4f} s against {drain[best_all]:.4f} s ({best_all}): "
                     f"{drain[m] / drain[best_all]:.2f}x.")
    return " ".join(parts)


def summary(out_dir: Path) -> dict:
    """The README section of Experiment I, read from the files :func:`run` wrote."""
    out_dir = Path(out_dir)
    require_files(out_dir, FILES, "estimators")
    df = pd.read_csv(out_dir / "exp1_errors.csv")
    methods = ["oracle"] + list(METHODS)
    headline = ("One-step-ahead and a-posteriori MAE (s), tuned, whole drain of arc 516:\n\n"
                + _table(df, methods, ["ahead_mae", "posterior_mae", "ahead_rel"], "all")
                + "\n" + _change_sentence(df) + "\n")
    figures = [f"exp1_{m}.png" for m in METHODS if (out_dir / f"exp1_{m}.png").is_file()]
    files = {"exp1_errors.csv": "errors per method, metric, phase (mean, std over evaluation drains)",
             "exp1_errors.md": "tables and the discussion",
             "exp1_params.json": "protocol, tuned and default parameters",
             "exp1_overlay.png": "all methods' one-step-ahead predictions over one drain",
             "exp1_change.png": "one-step-ahead predictions around a slow zone switched on and off"}
    files.update({f: "paper-style figure: estimate, a-posteriori error, observation" for f in figures})
    return {"title": "Experiment I - on-line estimators of one cost parameter", "files": files,
            "headline_md": headline, "figures": ["exp1_overlay.png", "exp1_change.png"] + figures,
            "command": "agvfleet experiment estimators", "order": 1}
