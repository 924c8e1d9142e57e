"""Study ``paper``: the paper's Figs. 10, 13-17 flown with the paper gains, beside its numbers.

Three closed-loop landings with ``results/gains/paper.toml`` (the study is the same in its quick
form: three landings take about a second):

* Fig. 10, the deflection manoeuvre (sec. 3.2.2): ``paper-withdrawal`` without perturbations,
  with the manoeuvre's own limits (F_max = 20 deg, kvn 10 deg per m/s, as
  ``tests/sim/test_fig10.py``); beside it the paper's idealised process, integrated here
  (ramp at W_max = 10 deg/s to 20 deg, hold, back at t_man = 12 s; then to -20 deg at 2 g_m);
* Figs. 13-16, ``paper-worst`` (sec. 3.3: Vr0 = -33 m/s, Vn0 = 20 m/s, 7 deg/s, 0.01 m
  centre-of-mass offset, 2 deg navigation error);
* Fig. 17, ``paper-withdrawal`` (the same with Vn0 = 1 m/s).

Writes ``tables/paper.md|.csv`` (the paper's value with its section and figure, ours, the
difference, how ours is measured), ``figures/paper-fig10.png``, ``figures/paper-fig13-16.png``,
``figures/paper-fig17.png`` and ``data/paper.json``. Checks (exit 1): the two paper scenarios
land within every limit.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from marsbrake.dynamics import layout
from marsbrake.gnc.gains import load_gains
from marsbrake.sim.flight import Landing, fly
from marsbrake.sim.scenario import load_scenario
from marsbrake.sim.world import VACUUM
from marsbrake.studies.study_kit import StudyOutputs

NAME = "paper"
G_M_S2 = 3.711
PHI_MAX_RAD, W_MAX_RAD_S, T_MAN_S = math.radians(20.0), math.radians(10.0), 12.0
# the analysis of sec. 3.2.2: 20 deg in the withdrawal and, reversed, in intense braking
FIG10_GAINS = {"horizontal.f_max_rad": PHI_MAX_RAD, "horizontal.f_max_withdrawal_rad": PHI_MAX_RAD,
               "horizontal.kvn_rad_per_m_s": math.radians(10.0)}
IP_CLOSED = 9


@dataclass(frozen=True)
class PaperValue:
    """One number of the paper: the quantity, its value, unit and where it is stated."""

    key: str
    quantity: str
    value: float
    unit: str
    source: str
    measure: str


PAPER = (
    PaperValue("fig10_vn_g", "Fig. 10: speed gained on reaching 20 deg (A = g_m)", 1.33, "m/s",
               "sec. 3.2.2, Fig. 10", "closed loop: horizontal speed gained from loop closure "
               "to the first 20 deg of tilt towards the drift (closed form 1.3226)"),
    PaperValue("fig10_vn_2g", "Fig. 10: speed lost on reaching -20 deg (A = 2 g_m)", 2.65, "m/s",
               "sec. 3.2.2, Fig. 10", "closed loop: horizontal speed lost from the reversal "
               "(tilt through 0) to the first -20 deg (closed form 2.6452)"),
    PaperValue("fig10_L", "Fig. 10: deflection distance L", 127.0, "m", "sec. 3.2.2, Fig. 10",
               "closed loop: distance from the separation point at contact"),
    PaperValue("fig10_vmax", "Fig. 10: largest horizontal speed", 15.0, "m/s",
               "sec. 3.2.2 (about 15 m/s)", "closed loop: largest horizontal speed"),
    PaperValue("worst_vh", "paper-worst: horizontal speed at contact", 1.65, "m/s",
               "sec. 3.3, Figs. 13-16", "true horizontal speed at the first foot contact"),
    PaperValue("worst_tilt", "paper-worst: tilt while braking", 10.0, "deg",
               "sec. 3.3, Fig. 13 (of the order of 10 deg)", "median tilt while the horizontal "
               "speed is brought down: from loop closure (ip = 9) to contact"),
    PaperValue("worst_dp", "paper-worst: chamber thrust difference", 500.0, "N",
               "sec. 3.3, Fig. 16 (up to 500 N)", "largest |P1 - P3|, |P2 - P4| after "
               "separation"),
    PaperValue("worst_tcc", "paper-worst: static TCC angle", 10.0, "deg",
               "sec. 3.3, Fig. 14 (of the order of 10 deg)", "largest |median| of TCC1, TCC2 "
               "from loop closure (ip = 9) to contact"),
    PaperValue("withdrawal_L", "paper-withdrawal: distance from the separation point", 87.0, "m",
               "sec. 3.3, Fig. 17", "distance from the separation point at contact "
               "(limit >= 80 m)"),
)


def fig10_scenario():
    """Return Fig. 10's landing: ``paper-withdrawal`` without drift or perturbations.

    In the paper's vacuum (:data:`sim.world.VACUUM`): the figure is the programme's process
    alone, and its closed forms are of the thrust alone (``tests/sim/test_fig10.py``).
    """
    return dataclasses.replace(load_scenario("paper-withdrawal").with_state(
        drift_m_s=0.0, body_rate_B_rad_s=(0.0, 0.0, 0.0), cm_offset_B_m=(0.0, 0.0, 0.0),
        nav_attitude_error_rad=(0.0, 0.0, 0.0)), world=VACUUM)


def vn_closed_form(a_m_s2: float) -> float:
    """[m/s] speed gained at W_max until phi_max: V_n = A ln(1 / cos phi_max) / W_max."""
    return a_m_s2 * math.log(1.0 / math.cos(PHI_MAX_RAD)) / W_MAX_RAD_S


def idealised_fig10(dt_s: float = 1e-3) -> dict[str, np.ndarray]:
    """Return the paper's idealised Fig. 10: time [s], tilt [deg] and horizontal speed [m/s].

    Ramp to +20 deg at W_max, hold, back to 0 at t_man = 12 s (A = g_m: dV/dt = g tan phi);
    then (A = 2 g_m) ramp to -20 deg and hold until V_n = 0. Its integral is the distance
    (127 m, ``tests/sim/test_fig10.py``).
    """
    t = np.arange(0.0, T_MAN_S, dt_s)
    phi = np.minimum.reduce([W_MAX_RAD_S * t, np.full_like(t, PHI_MAX_RAD),
                             W_MAX_RAD_S * (T_MAN_S - t)])
    vn = np.cumsum(G_M_S2 * np.tan(phi)) * dt_s
    t2 = np.arange(0.0, 60.0, dt_s)
    phi2 = -np.minimum(W_MAX_RAD_S * t2, PHI_MAX_RAD)
    vn2 = vn[-1] + np.cumsum(2 * G_M_S2 * np.tan(phi2)) * dt_s
    keep = vn2 > 0
    t_all = np.concatenate([t, T_MAN_S + t2[keep]])
    vn_all = np.concatenate([vn, vn2[keep]])
    return {"t_s": t_all, "tilt_deg": np.degrees(np.concatenate([phi, phi2[keep]])),
            "vn_m_s": vn_all, "distance_m": float(np.sum(vn_all) * dt_s)}


def signed_tilt_deg(landing: Landing) -> tuple[np.ndarray, np.ndarray]:
    """Tilt [deg] signed along the largest horizontal velocity, and the speed along it [m/s]."""
    x = landing.x
    w, qx, qy, qz = (x[:, i] for i in range(6, 10))
    xb = np.stack([1 - 2 * (qy**2 + qz**2), 2 * (qx * qy + w * qz), 2 * (qx * qz - w * qy)], 1)
    v = x[:, layout.V_L]
    k = int(np.argmax(np.hypot(v[:, 0], v[:, 1]) * (landing.t_s >= 0)))
    u = v[k, :2] / max(float(np.hypot(*v[k, :2])), 1e-9)
    along = xb[:, 0] * u[0] + xb[:, 1] * u[1]
    return np.degrees(np.arctan2(along, xb[:, 2])), v[:, 0] * u[0] + v[:, 1] * u[1]


def fig10_measures(landing: Landing) -> dict[str, float]:
    """Return the Fig. 10 numbers of a closed-loop landing (NaN where the tilt never got there)."""
    t, r = landing.t_s, landing.report
    phi, vn = signed_tilt_deg(landing)
    closed = t >= r.mode_times_s.get(IP_CLOSED, math.nan)
    lim = math.degrees(PHI_MAX_RAD) * 0.999
    out = {"fig10_vn_g": math.nan, "fig10_vn_2g": math.nan, "fig10_L": r.withdrawal_m,
           "fig10_vmax": float(np.max(np.abs(vn[t >= 0])))}
    if closed.any():
        k0 = int(np.flatnonzero(closed)[0])
        up = np.flatnonzero(closed & (phi >= lim))
        if up.size:
            out["fig10_vn_g"] = float(vn[up[0]] - vn[k0])
            rev = np.flatnonzero((np.arange(t.size) > up[0]) & (phi <= 0.0))
            if rev.size:
                down = np.flatnonzero((np.arange(t.size) >= rev[0]) & (phi <= -lim))
                if down.size:
                    out["fig10_vn_2g"] = float(vn[rev[0]] - vn[down[0]])
    return out


def worst_measures(landing: Landing) -> dict[str, float]:
    """Return the Figs. 13-16 numbers of a closed-loop landing."""
    t, x, r = landing.t_s, landing.x, landing.report
    contact = r.flight_time_s
    tilt = np.abs(signed_tilt_deg(landing)[0])
    closed = (t >= r.mode_times_s.get(IP_CLOSED, math.nan)) & (t <= contact)
    tcc = [abs(float(np.median(np.degrees(x[closed, i])))) if closed.any() else math.nan
           for i in (layout.TCC1, layout.TCC2)]
    return {"worst_vh": r.horizontal_speed_m_s,
            "worst_tilt": float(np.median(tilt[closed])) if closed.any() else math.nan,
            "worst_dp": r.max_chamber_thrust_difference_N, "worst_tcc": max(tcc)}


def run(out_dir: Path, quick: bool, workers: int) -> int:
    """Fly the paper's cases; write the comparison table, the three figures and the JSON."""
    from marsbrake.studies import plots_paper

    out = StudyOutputs(out_dir, NAME)
    ours: dict[str, float] = {}
    landings: dict[str, Landing] = {}
    measures = {"fig10": fig10_measures, "paper-worst": worst_measures,
                "paper-withdrawal": lambda ld: {"withdrawal_L": ld.report.withdrawal_m}}
    gains = load_gains()
    for case, measure in measures.items():
        out.progress(f"flying {case}")
        with out.cell(case):
            if case == "fig10":
                sc = fig10_scenario()
                landings[case] = fly(sc, gains.with_values(**FIG10_GAINS))
            else:
                landings[case] = fly(load_scenario(case), gains)
            ours.update(measure(landings[case]))
            if case != "fig10":
                r = landings[case].report
                out.check(case, r.success, f"{case} broke a limit: {r.cause}")
    ideal = idealised_fig10()
    rows = []
    for p in PAPER:
        value = ours.get(p.key, math.nan)
        failed = next((f for c, f in out.failures.items() if p.key.startswith(
            {"fig10": "fig10", "paper-worst": "worst", "paper-withdrawal": "withdrawal"}[c])),
            None)
        rows.append([p.quantity, p.value, p.unit, p.source,
                     f"failed: {failed}" if failed else value,
                     value - p.value if math.isfinite(value) else math.nan, p.measure])
    rows.append(["Fig. 10 idealised distance (our integration)", 127.0, "m",
                 "sec. 3.2.2, Fig. 10", ideal["distance_m"], ideal["distance_m"] - 127.0,
                 "integral of the idealised process (no loop)"])
    for c in ("paper-worst", "paper-withdrawal"):
        if c in landings:
            r = landings[c].report
            rows.append([f"{c}: landed within every limit", "yes", "", "sec. 3.3",
                         "yes" if r.success else f"no ({r.cause})", "", "touchdown report"])
    out.table(NAME, ["quantity", "paper", "unit", "paper source", "ours", "ours - paper",
                     "how ours is measured"], rows,
              title="The paper's figures with the paper gains (results/gains/paper.toml)",
              notes=["`marsbrake study paper`; closed-loop landings from the parachute to rest "
                     "with the default navigation (error-state filter). Fig. 10 flies "
                     "paper-withdrawal without perturbations with F_max = 20 deg and kvn = "
                     "10 deg per m/s (the manoeuvre's own figures)."])
    for case, draw in (("fig10", lambda ld: plots_paper.fig10(ld, ideal, ours)),
                       ("paper-worst", lambda ld: plots_paper.fig13_16(ld, ours)),
                       ("paper-withdrawal", plots_paper.fig17)):
        if case in landings:
            stem = {"fig10": "paper-fig10", "paper-worst": "paper-fig13-16",
                    "paper-withdrawal": "paper-fig17"}[case]
            with out.cell(f"figure {stem}"):
                out.figure(stem, draw(landings[case]))
    out.data(NAME, {"ours": ours, "paper": {p.key: p.value for p in PAPER},
                    "idealised_fig10_distance_m": ideal["distance_m"],
                    "reports": {c: ld.report.as_dict() for c, ld in landings.items()},
                    "failed_cells": out.failures, "failed_checks": out.checks})
    return out.finish()
