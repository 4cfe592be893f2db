"""The paper's data (Das & Ribas-Xirgo, ETFA 2016) and the drive model's calibration to it.

Tables I and II as printed are written here once, as csv text (:data:`PAPER_TABLE1_CSV`,
:data:`PAPER_TABLE2_CSV`), kept in the package so that a fresh clone can recompute Table II
without the shared data folder; :data:`PAPER_TABLE1` (arc -> column -> value) and the frames
of :func:`paper_table1` and :func:`paper_table2` are read from that text. Table I holds, per
arc of the paper's map (516, 245, 912), its Euclidean length (cm), the Euclidean heuristic
time (s), the realistic static cost at full battery (s) and the cost when the battery gauge
reads 90 ... 50 % (s); Table II the percent difference of each cost from the heuristic
(:mod:`agvfleet.tables`).

Calibration to Table I (:func:`fit_table1`)
-------------------------------------------
Fixed physical choices (:mod:`agvfleet.physics`): v_drop = 2.0 V (L298-type bridge),
R_motor = 3.0 ohm (two motors in parallel), i_roll = 0.6 A on the reference floor,
i_idle = 0.35 A, the battery curve. Fitted by ``scipy.optimize.least_squares`` (from a
generic start) on the relative error of the noise-free expected time of a warmed-up vehicle
(new tyres, no load) at full charge (Table I's "realistic static cost") and at gauge levels
0.9 ... 0.5, on arcs 516 (30 cm, region rough), 245 (17 cm, worn) and 912 (45 cm, smooth)
-- six parameters, 18 cells::

    overhead_s = 0.6358 s, v_max_cm_s = 28.77 cm/s, k_v_cm_s_per_v = 16.61 cm/s/V,
    surfaces  rough = 1.073, worn = 1.175, smooth = 0.951   (plain = 1.0)

(the defaults of :class:`agvfleet.physics.PhysicsParams`; the surfaces are
``agvfleet.floor.PAPER_MAP_SURFACES``). Mean absolute relative error 3.9 %, worst cell
8.4 % (516 at 90 %), by simulation (:func:`table1_comparison`, n = 200, seed 0). The
residual is structural: t = a + L / v with v linear in the voltage is convex in the gauge
level, while the paper's columns are nearly linear and rounded to 0.1 s. On the smooth arc
912 the speed loop holds the cap at full charge and still at 90 %, which is why its static
and 90 % columns coincide; 516 runs just below the cap at full charge. On the worn arc 245
the motors stall at gauge level 0.07, just before cut-off (in the knee, soc ~0.003).
``fit_table1()`` reproduces the defaults above to within 0.1 % (tested).
Not in Table I (which is characterised warmed up and averaged) and set by hand so that one
drain of arc 516 shows Experiment I's three phases: warmup_gain = 2.0, warmup_tau_s = 300 s
(an early fall from ~3.9 s to ~2.6 s over the first ~300 traversals), the plateau slope (a
long flat span, 2.55 to 2.75 s over soc 0.85 -> 0.15) and the knee (a sharp rise to > 7 s
before the halt); noise_sigma = 0.03, wear_gain = 0.3, load_gain = 0.2, wear_per_cm = 5e-9.

The Euclidean heuristic the paper compares against is not physics: it is
``agvfleet.floor.heuristic_time_s`` = NOMINAL_OVERHEAD_S + length / NOMINAL_SPEED_CM_S
with NOMINAL_SPEED_CM_S = 35 cm/s and NOMINAL_OVERHEAD_S = 0.69 s (a least-squares fit of
the paper's Euclidean column), reported beside the simulation by :func:`table1_comparison`.
``python -m agvfleet.paper`` (or ``python -m agvfleet.physics``) prints the comparison.

Example
-------
>>> PAPER_TABLE1["245"]["soc_60_s"], TABLE1_LEVELS["soc_70_s"]
(1.97, 0.7)
>>> paper_table1().loc[0, "static_s"]
np.float64(1.7)
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import replace
from typing import Any

import numpy as np
import pandas as pd

from agvfleet.checks import is_whole
from agvfleet.physics import DEFAULT_PHYSICS, Battery, Physics, PhysicsParams, Vehicle
from agvfleet.tables import COST_COLUMNS, table1_from_text, table2_from_text

__all__ = ["PAPER_TABLE1_CSV", "PAPER_TABLE2_CSV", "PAPER_TABLE1", "PAPER_ARCS", "TABLE1_LEVELS",
           "paper_table1", "paper_table2", "fit_table1", "table1_comparison"]

#: The paper's Table I as printed (seconds; ``euclidean_cm`` in cm).
PAPER_TABLE1_CSV = """\
arc,euclidean_cm,euclidean_s,static_s,soc_90_s,soc_80_s,soc_70_s,soc_60_s,soc_50_s
516,30,1.5,1.7,1.7,1.9,2.3,2.5,2.8
245,17,1.2,1.3,1.5,1.5,1.8,1.97,2.0
912,45,2.0,2.2,2.2,2.4,2.7,2.9,3.0
"""
#: The paper's Table II as printed (percent, with the paper's two slips: agvfleet.tables).
PAPER_TABLE2_CSV = """\
arc,static_vs_heuristic_pct,soc_90_pct,soc_80_pct,soc_70_pct,soc_60_pct,soc_50_pct
516,13,13,26,53,66,86
245,8.3,25,25,55,64,66.4
912,10,10,20,35,40,50
"""

#: Table I as arc -> column -> value (read from :data:`PAPER_TABLE1_CSV`).
PAPER_TABLE1: dict[str, dict[str, float]] = {
    row["arc"]: {column: float(value) for column, value in row.items() if column != "arc"}
    for row in csv.DictReader(io.StringIO(PAPER_TABLE1_CSV))}
#: The paper-map arcs of Table I, in the table's order.
PAPER_ARCS = tuple(PAPER_TABLE1)
#: Table I's cost columns and the gauge level each stands for (``static_s``: full).
TABLE1_LEVELS = {column: 1.0 if column == "static_s" else int(column[len("soc_"):-len("_s")]) / 100
                 for column in COST_COLUMNS}


def paper_table1() -> pd.DataFrame:
    """The paper's Table I as printed (a checked frame, :func:`agvfleet.tables.validate_table1`)."""
    return table1_from_text(PAPER_TABLE1_CSV, "paper Table I")


def paper_table2() -> pd.DataFrame:
    """The paper's Table II as printed (percent)."""
    return table2_from_text(PAPER_TABLE2_CSV, "paper Table II")


# ------------------------------------------------------------- calibration
def _paper_arcs() -> dict[str, tuple[float, str]]:
    """Arc name -> (length cm, region) on the paper-map floor."""
    from agvfleet.floor import ShopFloor

    floor = ShopFloor.builtin("paper-map")
    out = {}
    for name in PAPER_ARCS:
        u, v = floor.named_arc(name)
        out[name] = (floor.arc_length_cm(u, v), floor.graph.edges[u, v]["region"])
    return out


class _Table1Model:
    """The fitted quantity: the noise-free expected time of each Table I cell as a function of
    x = (overhead_s, v_max_cm_s, k_v_cm_s_per_v, then one surface factor per region)."""

    def __init__(self, rows: dict[str, dict[str, float]], base: PhysicsParams):
        self.base = base
        self.arcs = _paper_arcs()
        self.cells = [(name, col, TABLE1_LEVELS[col], float(rows[name][col]))
                      for name in PAPER_ARCS for col in TABLE1_LEVELS]
        self.socs = {lvl: Battery.soc_at_level(lvl) for lvl in TABLE1_LEVELS.values()}
        self.regions = tuple(self.arcs[name][1] for name in PAPER_ARCS)  # rough, worn, smooth
        self.paper = np.array([c[3] for c in self.cells])

    def physics(self, x: np.ndarray) -> tuple[Physics, dict[str, float]]:
        params = replace(self.base, overhead_s=float(x[0]), v_max_cm_s=float(x[1]), k_v_cm_s_per_v=float(x[2]))
        return Physics(params), {r: float(f) for r, f in zip(self.regions, x[3:])}

    def predict(self, x: np.ndarray) -> list[float]:
        phys, surf = self.physics(x)
        out = []
        for name, _col, lvl, _paper in self.cells:
            length, region = self.arcs[name]
            veh = Vehicle(Battery(self.socs[lvl]), driven_s=math.inf)
            out.append(phys.expected_traversal_s(veh, length, surf[region]))
        return out

    def residuals(self, x: np.ndarray) -> np.ndarray:
        t = np.array(self.predict(x))
        t[~np.isfinite(t)] = 1e3
        return (t - self.paper) / self.paper


def fit_table1(table: dict[str, dict[str, float]] | None = None,
               base: PhysicsParams | None = None) -> dict[str, Any]:
    """Least-squares fit of the drive model to Table I (see the module docstring).

    Fits overhead_s, v_max_cm_s, k_v_cm_s_per_v and the rough/worn/smooth surfaces
    on the relative error of the noise-free expected time of a warmed-up vehicle at
    each column's gauge level; other parameters stay at their defaults. Returns a
    dict with ``params`` (a PhysicsParams), ``surfaces`` (region -> factor),
    ``expected_s`` (arc -> column -> s), ``mare`` and ``max_rel_error``.
    Starts from a generic guess, so it reproduces the defaults independently.
    ``table`` maps arc name -> column -> paper seconds (default :data:`PAPER_TABLE1`);
    ``base`` holds the parameters not fitted (default ``PhysicsParams()``).

    >>> fit = fit_table1()
    >>> round(fit["surfaces"]["rough"], 3), round(fit["mare"], 3)
    (1.073, 0.039)
    """
    from scipy.optimize import least_squares

    base = PhysicsParams() if base is None else base
    if not isinstance(base, PhysicsParams):
        raise ValueError(f"base must be a PhysicsParams, got {base!r}")
    model = _Table1Model(PAPER_TABLE1 if table is None else table, base)
    # Where the top speed is not the limit (v_max far above the drive speeds) the cost is flat in
    # v_max, and a loose stop or a one-sided Jacobian can end there (scipy 1.18 did, at v_max 180
    # cm/s, cost 5 % above the optimum): central differences, tight tolerances, and the best of
    # two starts make the fit the same on every scipy this package accepts.
    bounds = ([0.0, 5.0, 1.0, 0.1, 0.1, 0.1], [3.0, 200.0, 200.0, 3.0, 3.0, 3.0])
    starts = (np.array([0.7, 30.0, 15.0, 1.0, 1.0, 1.0]), np.array([0.5, 60.0, 20.0, 1.0, 1.0, 1.0]))
    fits = [least_squares(model.residuals, x0, bounds=bounds, x_scale=[0.1, 1.0, 1.0, 0.05, 0.05, 0.05],
                          jac="3-point", ftol=1e-12, xtol=1e-12, gtol=1e-12) for x0 in starts]
    fit = min(fits, key=lambda f: f.cost)
    phys, surf = model.physics(fit.x)
    pred = model.predict(fit.x)
    rel = (np.array(pred) - model.paper) / model.paper
    expected: dict[str, dict[str, float]] = {}
    for (name, col, _l, _p), t in zip(model.cells, pred):
        expected.setdefault(name, {})[col] = t
    return {"params": phys.params, "surfaces": {k: float(v) for k, v in surf.items()},
            "expected_s": expected, "mare": float(np.abs(rel).mean()),
            "max_rel_error": float(np.abs(rel).max()), "optimizer": fit}


def table1_comparison(physics: Physics | None = None, n: int = 200, seed: int = 0) -> pd.DataFrame:
    """Simulate the 18 cells of Table I and compare with the paper.

    For every arc (516, 245, 912 of the paper-map floor) and column, ``n`` drives
    of a warmed-up vehicle with new tyres whose battery gauge reads the column's
    level (full charge for ``static_s``), each from the same state, with one seeded
    rng; ``simulated_s`` is their mean. ``rel_error`` = simulated / paper - 1.
    ``heuristic_s`` is the Euclidean heuristic (floor.heuristic_time_s).

    >>> df = table1_comparison(n=20)
    >>> len(df), bool((df.rel_error.abs() < 0.10).all())
    (18, True)
    """
    from agvfleet.floor import ShopFloor, heuristic_time_s

    if not is_whole(n) or n < 1:
        raise ValueError(f"n must be a positive integer, got {n!r}")
    phys = DEFAULT_PHYSICS if physics is None else physics
    if not isinstance(phys, Physics):
        raise ValueError(f"physics must be a Physics, got {physics!r}")
    rng = np.random.default_rng(seed)
    floor = ShopFloor.builtin("paper-map")
    out = []
    for name in PAPER_ARCS:
        u, v = floor.named_arc(name)
        length, surface = floor.arc_length_cm(u, v), floor.arc_surface(u, v)
        for col, level in TABLE1_LEVELS.items():
            soc = 1.0 if level == 1.0 else Battery.soc_at_level(level)
            total = 0.0
            for _ in range(n):
                veh = Vehicle(Battery(soc), driven_s=math.inf)
                total += phys.drive(veh, length, surface, rng).duration_s
            simulated = total / n
            paper = PAPER_TABLE1[name][col]
            out.append({"arc": name, "column": col, "paper_s": paper, "simulated_s": simulated,
                        "rel_error": simulated / paper - 1.0, "level": level, "soc": soc,
                        "length_cm": length, "surface": surface,
                        "heuristic_s": heuristic_time_s(length),
                        "paper_euclidean_s": PAPER_TABLE1[name]["euclidean_s"]})
    return pd.DataFrame(out)


def main() -> None:
    """Print :func:`table1_comparison` and its mean and worst relative error."""
    df = table1_comparison()
    with pd.option_context("display.width", 160, "display.max_columns", 20):
        print(df[["arc", "column", "level", "soc", "paper_s", "simulated_s", "rel_error",
                  "heuristic_s", "paper_euclidean_s"]].round(4).to_string(index=False))
    print(f"mean absolute relative error: {df.rel_error.abs().mean():.4f}  "
          f"(worst {df.rel_error.abs().max():.4f})")


if __name__ == "__main__":
    main()
