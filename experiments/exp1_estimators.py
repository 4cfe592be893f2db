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

Outputs (in ``out_dir``): exp1_errors.csv (method, metric, phase, mean, std),
exp1_errors.md, exp1_params.json, exp1_<method>.png (paper style), exp1_overlay.png.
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

ARC = "516"
METRICS = ("posterior_mae", "posterior_rmse", "ahead_mae", "ahead_rmse", "ahead_rel")
PHASES = ("all", "early", "flat", "end")
EPOCHS_DEFAULT = (2, 4)   # (training, evaluation)
EPOCHS_FULL = (4, 16)
FILES = ("exp1_errors.csv", "exp1_errors.md", "exp1_params.json", "exp1_overlay.png")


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
    "static": ({}, _grid(n=[1, 3, 10])),
    "euclidean": ({}, [{}]),
}
#: The paper's three methods (its RLS is the variable-forgetting one).
PAPER_METHODS = ("lsmw", "rls-vff", "kf")


def drain_series(rng: np.random.Generator, physics: Physics, length_cm: float, surface: float,
                 capacity_mah: float = 1900.0) -> dict[str, np.ndarray]:
    """One epoch: drive the arc from a full cold pack until halt; the reported series."""
    veh = Vehicle(battery=Battery(soc=1.0, capacity_mah=capacity_mah))
    ys, socs, truth = [], [], []
    while not veh.battery.empty:
        expected = physics.expected_traversal_s(veh, length_cm, surface)
        d = physics.drive(veh, length_cm, surface, rng)
        if not d.completed:
            break
        ys.append(d.duration_s)
        socs.append(d.soc_start)
        truth.append(expected)
    return {"y": np.array(ys), "soc": np.array(socs), "truth": np.array(truth)}


def phase_masks(soc: np.ndarray) -> dict[str, np.ndarray]:
    valid = np.arange(soc.size) >= 1  # the first traversal has no prediction for anyone
    return {"all": valid, "early": valid & (soc > 0.9), "end": valid & (soc < 0.1),
            "flat": valid & (soc <= 0.9) & (soc >= 0.1)}


def _evaluate(name: str, params: dict, series: dict, length_cm: float) -> tuple[dict, np.ndarray, np.ndarray]:
    if name == "oracle":
        est = pred = series["truth"]
    else:
        kw = dict(params)
        if name == "euclidean":
            kw["length_cm"] = length_cm
        est, pred = run_series(create(name, **kw), series["y"], series["soc"])
    masks = phase_masks(series["soc"])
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


def run(out_dir: Path, full: bool = False, seed: int = 2016, *,
        epochs: tuple[int, int] | None = None, capacity_mah: float = 1900.0) -> list[Path]:
    """Run Experiment I into ``out_dir``; return the files written.

    ``epochs`` = (training, evaluation) drains (default (2, 4), full (4, 16));
    ``capacity_mah`` shrinks the pack for quick runs (tests), 1900 mAh is the real one.
    """
    import matplotlib
    matplotlib.use("Agg")
    from tqdm import tqdm

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    n_train, n_eval = epochs or (EPOCHS_FULL if full else EPOCHS_DEFAULT)
    if n_train < 1 or n_eval < 1:
        raise ValueError(f"epochs={epochs!r}: need at least 1 training and 1 evaluation epoch")
    floor = ShopFloor.builtin("paper-map")
    u, v = floor.named_arc(ARC)
    length_cm, surface = floor.arc_length_cm(u, v), floor.arc_surface(u, v)
    physics = Physics()
    children = np.random.SeedSequence(seed).spawn(n_train + n_eval)
    bar = tqdm(children, desc="exp1 epochs", disable=not sys.stderr.isatty())
    series = [drain_series(np.random.default_rng(c), physics, length_cm, surface, capacity_mah)
              for c in bar]
    train, evaluation = series[:n_train], series[n_train:]

    chosen = {name: _tune(name, grid, train, length_cm) for name, (_, grid) in METHODS.items()}
    runs: list[tuple[str, str, dict]] = [("oracle", "oracle", {})]
    for name, (default, _) in METHODS.items():
        runs.append((name, name, chosen[name]))
        if name != "euclidean":
            runs.append((f"{name} (default)", name, default))

    rows = []
    first_eval: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for label, name, params in runs:
        per_epoch = []
        for i, s in enumerate(evaluation):
            summ, est, pred = _evaluate(name, params, s, length_cm)
            per_epoch.append(summ)
            if i == 0:
                first_eval[label] = (est, pred)
        for phase in PHASES:
            for metric in METRICS:
                vals = np.array([e[phase][metric] for e in per_epoch], float)
                vals = vals[np.isfinite(vals)]
                rows.append({"method": label, "metric": metric, "phase": phase,
                             "mean": float(vals.mean()) if vals.size else math.nan,
                             "std": float(vals.std(ddof=1)) if vals.size > 1 else (0.0 if vals.size else math.nan)})
    df = pd.DataFrame(rows, columns=["method", "metric", "phase", "mean", "std"])
    written = [out_dir / "exp1_errors.csv", out_dir / "exp1_errors.md", out_dir / "exp1_params.json"]
    df.to_csv(written[0], index=False, float_format="%.6g")
    protocol = {
        "arc": ARC, "length_cm": length_cm, "surface": surface, "seed": seed,
        "epochs_train": n_train, "epochs_eval": n_eval, "capacity_mah": capacity_mah,
        "traversals_per_epoch": [int(s["y"].size) for s in series],
        "tuned_params": chosen, "default_params": {k: d for k, (d, _) in METHODS.items()},
        "grid_sizes": {k: len(g) for k, (_, g) in METHODS.items()},
    }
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
    return written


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


def _markdown(df: pd.DataFrame, protocol: dict) -> str:
    tuned = ["oracle"] + list(METHODS)
    default = [f"{m} (default)" for m in METHODS if m != "euclidean"]
    order = lambda metric, ms: sorted(ms, key=lambda m: _value(df, m, metric))  # noqa: E731
    paper_post = order("posterior_mae", list(PAPER_METHODS))
    post_text, post_clear = _ranking(df, list(PAPER_METHODS), "posterior_mae")
    if paper_post != ["kf", "rls-vff", "lsmw"]:
        paper_verdict = "does not hold"
    elif post_clear:
        paper_verdict = "holds"
    else:
        paper_verdict = "holds only in the order of the means (some neighbours are indistinguishable)"
    paper_ahead = order("ahead_mae", list(PAPER_METHODS))
    best_ahead = order("ahead_mae", list(METHODS))
    kf_a, kf_p = _value(df, "kf", "ahead_mae"), _value(df, "kf", "posterior_mae")
    noise = _value(df, "oracle", "ahead_mae")
    lsmw_d = _value(df, "lsmw (default)", "posterior_mae")
    vff_d = _value(df, "rls-vff (default)", "posterior_mae")
    kf_d = _value(df, "kf (default)", "posterior_mae")
    parts = [
        f"# Experiment I: estimating C0 of arc {protocol['arc']} over a battery drain\n",
        f"Epochs: {protocol['epochs_train']} training + {protocol['epochs_eval']} evaluation drains "
        f"(seed {protocol['seed']}), {min(protocol['traversals_per_epoch'])}-"
        f"{max(protocol['traversals_per_epoch'])} traversals each. Parameters tuned by grid search on "
        "the training drains (one-step-ahead MAE); mean ± std over the evaluation drains; seconds "
        "(ahead_rel: fraction). `oracle` predicts the true expected cost: its error is the noise "
        "floor.\n",
        "## Tuned, whole drain\n", _table(df, tuned, list(METRICS), "all"),
        "\n## Package defaults, untuned (the paper gives only LSMW l = 5)\n",
        _table(df, default, list(METRICS), "all"),
        "\n## One-step-ahead MAE by phase (tuned)\n",
        _table(df, tuned, ["ahead_mae"], "early").replace("ahead_mae", "early")
        + "\n" + _table(df, tuned, ["ahead_mae"], "flat").replace("ahead_mae", "flat")
        + "\n" + _table(df, tuned, ["ahead_mae"], "end").replace("ahead_mae", "end"),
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
        f"* Baselines: static {_value(df, 'static', 'ahead_mae'):.3f} s and euclidean "
        f"{_value(df, 'euclidean', 'ahead_mae'):.3f} s one-step-ahead MAE: a fixed cost misses the "
        f"drain entirely.",
    ]
    return "\n".join(parts) + "\n"


def summary(out_dir: Path) -> dict:
    """The README section of Experiment I, read from the files :func:`run` wrote."""
    out_dir = Path(out_dir)
    for name in FILES:
        if not (out_dir / name).is_file():
            raise FileNotFoundError(f"{out_dir / name} (run `agvfleet experiment estimators` first)")
    df = pd.read_csv(out_dir / "exp1_errors.csv")
    methods = ["oracle"] + list(METHODS)
    headline = ("One-step-ahead and a-posteriori MAE (s), tuned, whole drain of arc 516:\n\n"
                + _table(df, methods, ["ahead_mae", "posterior_mae", "ahead_rel"], "all"))
    figures = [f"exp1_{m}.png" for m in METHODS if (out_dir / f"exp1_{m}.png").is_file()]
    files = {"exp1_errors.csv": "errors per method, metric, phase (mean, std over evaluation drains)",
             "exp1_errors.md": "tables and the discussion",
             "exp1_params.json": "protocol, tuned and default parameters",
             "exp1_overlay.png": "all methods' one-step-ahead predictions over one drain"}
    files.update({f: "paper-style figure: estimate, a-posteriori error, observation" for f in figures})
    return {"title": "Experiment I - on-line estimators of one cost parameter", "files": files,
            "headline_md": headline, "figures": ["exp1_overlay.png"] + figures,
            "command": "agvfleet experiment estimators", "order": 1}
