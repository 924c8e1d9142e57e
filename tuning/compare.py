"""The heuristic against the optimum from the same separation state: ``marsbrake compare``.

For each state of a grid (:mod:`tuning.compare_grid`) and each gain set, the closed loop
(:func:`sim.flight.fly`) is flown once; the IPOPT optimum and its convex bracket
(:func:`tuning.reference.optimal`) are posed from that flight's true separation state (position,
velocity, mass: :func:`tuning.separation.separation_problem` with the flown report), with the same
vehicle, the gain set's contact speed V_cpc as the touchdown velocity, the withdrawal kept where
the loop judged it, and the point mass landing where the feet touch (the centre of mass
:func:`contact_height_m` above the ground). Each optimum is built on its own transcription
(``reuse=False``): the digits do not depend on the order of the solves or on the workers.

A row whose optimum is infeasible or did not converge keeps its ``status`` and ``reason`` with
null optimum numbers: never dropped, never a solution. With ``dispersed`` cases, each state is
also flown as N campaign cases (:func:`sim.campaign.case.case_inputs`: the case's body rates,
centre-of-mass offset, navigation error, plant, sensor and mass dispersions, noise) at the
state's own speeds and height, on level ground (the reference's ground is level), and the optimum
of each is posed for that case's vehicle (thrust and Isp scales, mass).
"""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import math
import pickle
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from marsbrake.dynamics import VehicleParams, load_vehicle
from marsbrake.gnc.gains import GainSet
from marsbrake.sim.campaign.case import case_inputs
from marsbrake.sim.campaign.config import CampaignConfig
from marsbrake.sim.campaign.workers import (
    probe_pool,
    refuse_main_rerun,
    single_thread_env,
    spawn_pool,
    stop_pool,
)
from marsbrake.sim.flight import fly
from marsbrake.sim.report import NonFiniteStateError, TouchdownReport
from marsbrake.sim.scenario import Scenario

from .compare_grid import CompareGrid, GridState
from .problem import DescentProblem
from .reference import NoSolution, optimal
from .separation import case_vehicle, separation_problem

MODES = (8, 9, 10, 11)
"""The heuristic's modes after separation whose fuel a row reports (ip 8 is the short
separation mode, ip 9-11 the braking segments)."""
NODES = 100
DISPERSED_SEED = 2026
FRAME_COLUMNS = (
    "gains", "grid", "grid_vertical_m_s", "grid_drift_m_s", "grid_height_m", "status",
    "reason", "heuristic_landed", "vr0_m_s", "vn0_m_s", "h0_m", "separation_mass_kg",
    "heuristic_braking_fuel_to_contact_kg", "heuristic_lte_fuel_to_contact_kg",
    "heuristic_fuel_to_rest_kg", "warmup_fuel_kg", "optimal_fuel_kg", "bound_fuel_kg",
    "upper_fuel_kg", "ratio", "ratio_to_rest", "heuristic_time_s", "optimal_time_s",
    "gravity_loss_kg", *(f"fuel_mode_{ip}_kg" for ip in MODES))
"""The columns of :meth:`CompareResult.to_frame`: a row's keys, its fuel by mode flattened
(``fuel_mode_9_kg``); ``ratio`` and ``ratio_to_rest`` are ratios of two fuels (no unit)."""


def contact_height_m(vehicle: VehicleParams) -> float:
    """Return [m] the centre of mass's height above level ground as the upright lander's feet touch.

    The lowest foot along -X_b: 1.2 m on the reference lander.
    """
    return -min(f[0] for f in vehicle.legs.foot_positions_B_m)


@dataclass(frozen=True)
class Task:
    """One flight and its optimum: a state flown with a gain set, nominal or a dispersed case."""

    gains_name: str
    gains: GainSet
    state: GridState
    case_id: int | None = None
    """None: the state itself; else case ``case_id`` of the dispersed campaign (``seed``)."""
    seed: int = DISPERSED_SEED


def _flight(task: Task, vehicle: VehicleParams) -> tuple[Scenario, dict | None]:
    """Return the scenario and the extra arguments of :func:`sim.flight.fly` of a task."""
    sc = task.state.scenario(task.gains)
    if task.case_id is None:
        return sc, None
    config = CampaignConfig(n=task.case_id + 1, seed=task.seed, gains=task.gains,
                            vehicle=vehicle)
    case_sc, kwargs, _ = case_inputs(config, task.case_id)
    sc = dataclasses.replace(
        case_sc, name=f"{sc.name}, case {task.case_id}", start_mode=sc.start_mode, r0_m=sc.r0_m,
        v0_m_s=sc.v0_m_s, ground_slope_rad=0.0, withdrawal_min_m=sc.withdrawal_min_m,
        touchdown_vertical_speed_m_s=sc.touchdown_vertical_speed_m_s)
    return sc, kwargs


def _heuristic(r: TouchdownReport) -> dict[str, Any]:
    """Return the heuristic's numbers of a row, from separation."""
    v = r.separation_v_L_m_s
    return {
        "vr0_m_s": -v[2], "vn0_m_s": math.hypot(v[0], v[1]), "h0_m": r.separation_r_L_m[2],
        "separation_mass_kg": r.separation_mass_kg,
        "heuristic_fuel_to_rest_kg": r.fuel_from_separation_kg,
        "heuristic_braking_fuel_to_contact_kg": r.braking_fuel_to_contact_kg,
        "heuristic_lte_fuel_to_contact_kg": r.lte_fuel_to_contact_kg,
        "warmup_fuel_kg": r.warmup_fuel_kg,
        "heuristic_landed": r.success, "heuristic_cause": r.cause,
        "withdrawal_judged": r.withdrawal_judged,
        "fuel_by_mode_kg": _fuel_by_mode_from_separation(r),
        "heuristic_time_s": r.flight_time_s,
    }


def _fuel_by_mode_from_separation(r: TouchdownReport) -> dict[str, float]:
    """Return the fuel of each mode [kg] from the separation on, keyed by ``str(ip)``.

    0 for a mode not flown; the report's modes add up to ``fuel_from_separation_kg``.
    """
    return {str(ip): r.fuel_by_mode_kg.get(ip, 0.0) for ip in MODES}


NULL_OPTIMUM = dict.fromkeys(("optimal_fuel_kg", "bound_fuel_kg", "upper_fuel_kg", "ratio",
                              "ratio_to_rest",
                              "optimal_time_s", "gravity_loss_kg", "ipopt_iterations"))


def run_task(task: Task, vehicle: VehicleParams | None = None, nodes: int = NODES
             ) -> dict[str, Any]:
    """Fly a task, solve its optimum, return its row (see the module; JSON-ready)."""
    vehicle = vehicle or load_vehicle()
    st = task.state
    row: dict[str, Any] = {
        "gains": task.gains_name, "grid": st.grid, "case_id": task.case_id,
        "grid_vertical_m_s": st.vertical_m_s, "grid_drift_m_s": st.drift_m_s,
        "grid_height_m": st.height_m,
    }
    sc, kwargs = _flight(task, vehicle)
    try:
        # a dispersed case's arguments carry the gains and vehicle themselves
        r = fly(sc, **(kwargs or {"gains": task.gains, "vehicle": vehicle}), record=False).report
    except NonFiniteStateError as exc:
        return {**row, "status": "flight-failed", "reason": str(exc), **NULL_OPTIMUM}
    if not math.isfinite(r.separation_mass_kg):
        return {**row, "status": "no-separation", "reason": r.cause or "never separated",
                **NULL_OPTIMUM}
    row.update(_heuristic(r))
    dv = case_vehicle(vehicle, kwargs)
    problem = separation_problem(DescentProblem(dv, sc), report=r,
                                 contact_height_m=contact_height_m(vehicle))
    try:
        ref = optimal(problem, nodes=nodes, reuse=False)
    except NoSolution as exc:
        return {**row, "status": exc.status, "reason": exc.reason, **NULL_OPTIMUM}
    dt = r.flight_time_s - ref.tf_s
    row.update(
        status="optimal", reason="", optimal_fuel_kg=ref.fuel_kg,
        bound_fuel_kg=ref.extra["bound"]["lower_fuel_kg"],
        upper_fuel_kg=ref.extra["bound"]["upper_fuel_kg"],
        # like for like: the optimum burns the braking engine alone, from separation to contact
        ratio=r.braking_fuel_to_contact_kg / ref.fuel_kg,
        ratio_to_rest=r.fuel_from_separation_kg / ref.fuel_kg, optimal_time_s=ref.tf_s,
        # the fuel the longer flight spends holding the weight: m g dt / v_e
        gravity_loss_kg=r.separation_mass_kg * dv.gravity_m_s2 * dt / dv.exhaust_velocity_m_s,
        ipopt_iterations=ref.iterations)
    return row


@dataclass(frozen=True)
class CompareResult:
    """Rows of the nominal states, per-state statistics of the dispersed cases, the summary."""

    grid: str
    rows: list[dict[str, Any]]
    dispersed: list[dict[str, Any]]
    summary: dict[str, dict[str, Any]]
    n_dispersed: int
    wall_time_s: float

    @property
    def complete(self) -> bool:
        """Every optimum (nominal and dispersed) converged."""
        return all(r["status"] == "optimal" for r in self.rows) and all(
            d["n_solved"] == d["n"] for d in self.dispersed)

    def to_json(self) -> dict[str, Any]:
        """Return the ``marsbrake compare --json`` document."""
        return {"grid": self.grid, "complete": self.complete, "n_dispersed": self.n_dispersed,
                "nodes": NODES, "summary": self.summary, "rows": self.rows,
                "dispersed": self.dispersed, "wall_time_s": self.wall_time_s}

    def to_frame(self):
        """Return the nominal rows as a pandas DataFrame, columns :data:`FRAME_COLUMNS`.

        Raises ``ImportError`` naming the ``frames`` extra when pandas is not installed.
        """
        from marsbrake.sim.frames import frame

        flat = [{**r, **{f"fuel_mode_{ip}_kg": (r.get("fuel_by_mode_kg") or {}).get(str(ip))
                         for ip in MODES}} for r in self.rows]
        return frame(flat, FRAME_COLUMNS)

    def plot(self, ax=None):
        """Draw the ratio of every state, a bar per gain set, onto ``ax`` (a new one if None).

        Returns the axis (:func:`tuning.compare_plots.plot_ratio_bars`).
        """
        from .compare_plots import plot_ratio_bars

        return plot_ratio_bars(self.rows, ax)


def summarise(rows: list[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """Median (over all states and per grid), min and max ratio per set, rows with an optimum.

    The ratio is the heuristic's braking-engine fuel from separation to contact over the
    optimum's; ``median_ratio_to_rest`` divides the fuel to rest (Stop, tail-off, LTE included).
    """
    out: dict[str, dict[str, Any]] = {}
    for name in dict.fromkeys(r["gains"] for r in rows):
        mine = [r for r in rows if r["gains"] == name]
        ok = [r for r in mine if r["ratio"] is not None]
        ratios = np.array([r["ratio"] for r in ok])
        worst = max(ok, key=lambda r: r["ratio"]) if ok else None
        out[name] = {
            "n": len(mine), "n_solved": len(ok),
            "median_ratio": float(np.median(ratios)) if ok else None,
            "median_ratio_to_rest": (float(np.median([r["ratio_to_rest"] for r in ok]))
                                     if ok else None),
            # the parachute grid alone is issue 12's baseline: separation where the forecast puts it
            "median_ratio_by_grid": {g: float(np.median([r["ratio"] for r in ok if r["grid"] == g]))
                                     for g in dict.fromkeys(r["grid"] for r in ok)},
            "min_ratio": float(ratios.min()) if ok else None,
            "max_ratio": float(ratios.max()) if ok else None,
            "worst": None if worst is None else {k: worst[k] for k in (
                "grid_vertical_m_s", "grid_drift_m_s", "grid_height_m",
                "heuristic_braking_fuel_to_contact_kg", "optimal_fuel_kg")},
        }
    return out


def _dispersed_stats(cases: list[dict[str, Any]]) -> dict[str, Any]:
    """Return the ratio statistics of the dispersed cases of one state and gain set."""
    c0 = cases[0]
    ratios = np.array([c["ratio"] for c in cases if c["ratio"] is not None])
    n_ok = len(ratios)
    return {
        "gains": c0["gains"], "grid": c0["grid"], "grid_vertical_m_s": c0["grid_vertical_m_s"],
        "grid_drift_m_s": c0["grid_drift_m_s"], "grid_height_m": c0["grid_height_m"],
        "n": len(cases), "n_solved": n_ok,
        "n_heuristic_landed": sum(bool(c.get("heuristic_landed")) for c in cases),
        "ratio_mean": float(ratios.mean()) if n_ok else None,
        "ratio_p99": float(np.percentile(ratios, 99)) if n_ok else None,
        "ratio_max": float(ratios.max()) if n_ok else None,
        "failures": [{"case_id": c["case_id"], "status": c["status"], "reason": c["reason"]}
                     for c in cases if c["ratio"] is None],
    }


def tasks(grid: CompareGrid, gain_sets: dict[str, GainSet], dispersed: int = 0,
          seed: int = DISPERSED_SEED) -> list[Task]:
    """Return every task of a comparison: per gain set, per state, the state then its cases."""
    return [Task(name, gains, st, cid, seed) for name, gains in gain_sets.items()
            for st in grid.states() for cid in (None, *range(dispersed))]


def _run_on_workers(todo: list[Task], vehicle: VehicleParams, workers: int,
                    done: Callable[[int, dict[str, Any]], None]) -> None:
    """Run every task on ``workers`` processes; ``done(index, row)`` as each one finishes.

    The workers start as a campaign's do (:mod:`sim.campaign.workers`): spawned without the
    caller's ``__main__`` (a script without a guard is not run again in each), one BLAS thread,
    each probed first (one that cannot start raises ``WorkerError``, never a hang).
    """
    refuse_main_rerun()
    workers = min(workers, len(todo))
    with single_thread_env():  # while the pool is open: it spawns its workers as work arrives
        pool = spawn_pool(workers)
        try:
            probe_pool(pool, workers, pickle.dumps(run_task))
            futures = {pool.submit(run_task, t, vehicle): i for i, t in enumerate(todo)}
            for fut in cf.as_completed(futures):
                done(futures[fut], fut.result())
        except BaseException:  # Ctrl-C: stop the solves now, not after the running ones
            stop_pool(pool)
            raise
        pool.shutdown(wait=True, cancel_futures=True)


def run_compare(grid: CompareGrid, gain_sets: dict[str, GainSet], *, dispersed: int = 0,
                seed: int = DISPERSED_SEED, workers: int = 1, progress: bool = True,
                vehicle: VehicleParams | None = None) -> CompareResult:
    """Compare the heuristic with the optimum over ``grid`` for every gain set.

    Parameters
    ----------
    grid
        The separation states.
    gain_sets
        Gain sets by name (the rows' ``gains``), flown in this order.
    dispersed
        Dispersed campaign cases per state and gain set (0: none), from ``seed``.
    workers
        Processes (1: in this process); the rows are the same for any number. They do not
        run the caller's ``__main__``: a script without an ``if __name__ == "__main__":``
        guard calls this as it is.
    progress
        The progress on stderr: a tqdm bar on a terminal, plain lines otherwise
        (:func:`marsbrake.sim.progress.progress_bar`).
    vehicle
        The lander (default the reference lander).

    Returns
    -------
    CompareResult
        Rows in task order, whatever finished first.
    """
    from marsbrake.sim.progress import progress_bar

    t0 = time.perf_counter()
    vehicle = vehicle or load_vehicle()
    todo = tasks(grid, gain_sets, dispersed, seed)
    results: list[dict[str, Any] | None] = [None] * len(todo)
    bar = progress_bar(len(todo), "compare", "state", progress)  # a flight and its optimum
    with bar:
        if workers <= 1:
            for i, t in enumerate(todo):
                results[i] = run_task(t, vehicle)
                bar.update()
        else:
            def done(i: int, row: dict[str, Any]) -> None:
                results[i] = row
                bar.update()

            _run_on_workers(todo, vehicle, workers, done)
    rows = [r for r, t in zip(results, todo) if t.case_id is None]
    groups: dict[tuple, list[dict[str, Any]]] = {}
    for r, t in zip(results, todo):
        if t.case_id is not None:
            groups.setdefault((t.gains_name, t.state), []).append(r)
    return CompareResult(grid.name, rows, [_dispersed_stats(g) for g in groups.values()],
                         summarise(rows), dispersed, time.perf_counter() - t0)
