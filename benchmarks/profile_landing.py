"""CPU share of each block of a campaign landing: the compiled kernel and the Python round it.

What is measured, and how (no share is estimated from operation counts):

* **The Python work of a case** (``sim.campaign.case.fly_case``): the named functions of the case
  path (drawing the case, packing it, drawing its noise, the kernel call, the report, judging)
  are wrapped by a timer for the run; a function's own time excludes the wrapped functions it
  calls. Each figure is a case's minimum over ``--repeat`` passes over the cases (the work is
  deterministic: the minimum drops the time the process was preempted), averaged over the cases.
  ``kernel dispatch`` is numba's unboxing of the kernel's 24 arguments: the kernel called with a
  gain array of another layout, which returns at its first line.
* **The kernel's blocks** (``sim.flight_kernel.fly_arrays`` and what it calls): the kernel is
  compiled once more from its own code objects, each block's callee replaced by a copy that reads
  the CPU's cycle counter (LLVM ``readcyclecounter``) around the call; a block's own time
  excludes the timed blocks it calls, and what a timer costs its caller, measured per block by
  timing every block twice (a timer round a timer), is subtracted; a block that the flight code
  inlines is called here. The instrumented kernel must fly every case to the same bits as the
  plain one (checked). The shares within the kernel are applied to the plain kernel's time.
* **In isolation, on recorded inputs**: the plant's RK4 step and the onboard cycle are recorded
  during the same landings (inputs of every call) and timed alone in a compiled loop over the
  recording; the replayed onboard software must end in the kernel's final state (checked). They
  cross-check the in-context split, and split the plant step (timed in context as one block):
  its right-hand sides alone (as many as a step takes, at the step's state) without the load
  terms, the riser's and the legs' terms as the difference with them where they act, and the
  rest of the step (RK4 bookkeeping).

Run: .venv/bin/python benchmarks/profile_landing.py [--cases 40] [--repeat 5] [--seed 2026]
     [--world all|none|LIST]
"""

from __future__ import annotations

import argparse
import inspect
import time
import types

import numba
import numpy as np
from llvmlite import ir
from numba.core import cgutils
from numba.core import types as nt
from numba.core.dispatcher import Dispatcher
from numba.extending import intrinsic

import marsbrake.dynamics.gusts as gusts_mod
import marsbrake.dynamics.plant as plant_mod
import marsbrake.dynamics.plant_aero as aero_mod
import marsbrake.dynamics.plant_loads as loads_mod
import marsbrake.dynamics.plant_mass as mass_mod
import marsbrake.dynamics.sensors as sensors_mod
import marsbrake.dynamics.terrain_queries as terrain_mod
import marsbrake.gnc.control as control_mod
import marsbrake.gnc.dvdm_geometry as geometry_mod
import marsbrake.gnc.eskf as eskf_mod
import marsbrake.gnc.guidance as guidance_mod
import marsbrake.gnc.navigation as nav_mod
import marsbrake.gnc.onboard as onboard_mod
import marsbrake.sim.campaign.case as case_mod
import marsbrake.sim.flight as flight_mod
import marsbrake.sim.flight_kernel as kernel_mod
import marsbrake.sim.flight_parts as parts_mod
from marsbrake.dynamics import layout
from marsbrake.sim.campaign import CampaignConfig
from marsbrake.sim.campaign.dispersions import Dispersions
from marsbrake.sim.world import parse_world

# ---------------------------------------------------------------- the cycle counter, in numba


@intrinsic
def _ticks(typingctx):
    """CPU cycle counter (``llvm.readcyclecounter``: RDTSC on x86)."""
    def codegen(context, builder, signature, args):
        fn = cgutils.get_or_insert_function(builder.module, ir.FunctionType(ir.IntType(64), []),
                                            "llvm.readcyclecounter")
        return builder.call(fn, [])
    return nt.int64(), codegen


@intrinsic
def _at(typingctx, address):
    """A float64 pointer at an integer address (a numpy buffer kept alive by this module)."""
    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], context.get_value_type(nt.CPointer(nt.float64)))
    return nt.CPointer(nt.float64)(nt.intp), codegen


# ---------------------------------------------------------------- the blocks of the kernel

KERNEL_BLOCKS = {  # label: the functions whose calls it times (their own time, callees apart)
    "plant: RK4 steps": [plant_mod._rk4_inplace],
    "plant: right-hand side for the IMU's force (loop)": [plant_mod._rhs, plant_mod._rhs_but_aero,
                                                          plant_mod._add_aero],
    "sensors: IMU": [sensors_mod.imu_measure],
    "sensors: DVDM beam": [sensors_mod.dvdm_measure],
    "sensors: feet heights": [sensors_mod.foot_heights],
    "navigation: strapdown propagate": [nav_mod.propagate],
    "navigation: ESKF covariance propagation": [eskf_mod.propagate_covariance],
    "navigation: DVDM update (store, checks)": [nav_mod.correct_dvdm, nav_mod._eskf_correct,
                                                eskf_mod.correct_beam],
    "navigation: three-beam solution, gradient": [geometry_mod.three_beams,
                                                  geometry_mod.ground_gradient],
    "navigation: ESKF scalar updates": [eskf_mod.scalar_update],
    "guidance: UPR": [guidance_mod.upr_cycle],
    "control: C_1, C_3": [control_mod.c1_cycle, control_mod.c3_cycle, control_mod.c3_start,
                          control_mod.c3_observe_drift],
    "telemetry: TMI row": [onboard_mod.telemetry_row],
    "world: gusts (Dryden intensities, Markov step, log-law)": [
        gusts_mod.dryden_low_altitude, parts_mod.step_gust, aero_mod.wind_fraction],
    "world: terrain under the feet": [terrain_mod.feet_ground],
    "world: terrain the beams meet": [sensors_mod.dvdm_measure_rough],
    "world: moving centre of mass, IMU lever arm, mounting": [
        mass_mod.arm_from_cm, mass_mod.feet_from_cm, parts_mod.feet_now,
        sensors_mod.lever_arm_force, parts_mod.to_imu_axes],
    "onboard cycle: the rest (touch map, commands, small helpers)": [onboard_mod.onboard_cycle],
    "flight loop: the rest (touch, faults, limits, IMU increments)": [kernel_mod.fly_arrays],
}
"""Timed in context. A function that is timed or that times its callees is compiled anew; the
others (the plant step, the sensors...) run as compiled for the campaigns."""
FOLLOW = (kernel_mod.fly_arrays, onboard_mod.onboard_cycle, nav_mod.propagate,
          nav_mod.correct_dvdm, nav_mod._eskf_correct, eskf_mod.correct_beam)
"""The functions whose callees are timed: once a cycle or once a poll, not the plant's inner
calls (a counter round each of its eight right-hand sides a cycle would change what it times;
the plant step is split in isolation instead)."""
ONBOARD = ("navigation", "guidance", "control", "onboard cycle")
"""The blocks of the onboard cycle (the first word of their label)."""
PLANT_SPLIT = ("plant: right-hand side (thrust, LTE, rigid body, canopy)",
               "plant: riser pull (under the parachute)", "plant: legs (near the ground)",
               "plant: RK4 bookkeeping (stages, free-flight test)")
_NB = len(KERNEL_BLOCKS)
_TALLY = np.zeros((2 * _NB + 1, 3))
"""Per block: ticks inside, ticks inside the timed blocks it called, calls (rows ``_NB..``: the
inner copies of a doubled timer; the last row: the empty block of the calibration)."""
_CALLS = np.zeros((2 * _NB + 1, 2 * _NB + 1))
"""Calls of block j made by block i."""
_NOW = np.full(1, -1.0)
"""The block running now (-1: none)."""
_TA, _CA, _NA = (a.ctypes.data for a in (_TALLY, _CALLS, _NOW))
_K = 2 * _NB + 1


def _timed(f, b):
    """A compiled wrapper of ``f`` that books its calls and ticks to block ``b``."""
    def timed(*args):
        tally = numba.carray(_at(_TA), (_K, 3))
        now = numba.carray(_at(_NA), (1,))
        parent = int(now[0])
        now[0] = b
        t0 = _ticks()
        r = f(*args)
        dt = _ticks() - t0
        now[0] = parent
        tally[b, 0] += dt
        tally[b, 2] += 1.0
        if parent >= 0:
            tally[parent, 1] += dt
            numba.carray(_at(_CA), (_K, _K))[parent, b] += 1.0
        return r
    return numba.njit(error_model="numpy")(timed)


def _reset() -> None:
    _TALLY[:] = 0.0
    _CALLS[:] = 0.0
    _NOW[0] = -1.0


def _recompiled(f: Dispatcher, new_globals: dict, **override) -> Dispatcher:
    """``f`` compiled again from its own code with other globals and options (not cached)."""
    py = f.py_func
    fn = types.FunctionType(py.__code__, new_globals, py.__name__, py.__defaults__,
                            py.__closure__)
    options = {k: v for k, v in f.targetoptions.items() if k not in ("cache", "nopython")}
    return numba.njit(**{**options, **override})(fn)


def instrument(f: Dispatcher, wrap: dict, follow: tuple, memo: dict) -> Dispatcher:
    """Copy of ``f`` whose calls of the functions in ``wrap`` go through ``wrap[g](g)``.

    The calls are replaced in ``f`` and, through the compiled globals they name, in the
    functions of ``follow`` that it reaches; everything else is used as it is.
    """
    if f in memo:
        return memo[f]
    copy = f
    if f in follow:
        g = dict(f.py_func.__globals__)
        changed = False
        for name in f.py_func.__code__.co_names:
            v = g.get(name)
            if isinstance(v, Dispatcher) and v is not f:
                w = instrument(v, wrap, follow, memo)
                if w is not v:
                    g[name], changed = w, True
        copy = _recompiled(f, g) if changed else f
    if f in wrap:
        if copy.targetoptions.get("inline", "never") != "never":  # a timer needs a call
            copy = _recompiled(copy, copy.py_func.__globals__, inline="never")
        copy = wrap[f](copy)
    memo[f] = copy
    return copy


def _timed_kernel(double: bool) -> Dispatcher:
    """The kernel with every block timed (``double``: each timer wrapped in a second one)."""
    def timer(b):
        if double:
            return lambda copy: _timed(_timed(copy, _NB + b), b)
        return lambda copy: _timed(copy, b)
    wrap = {fn: timer(b) for b, label in enumerate(KERNEL_BLOCKS) for fn in KERNEL_BLOCKS[label]}
    return instrument(kernel_mod.fly_arrays, wrap, FOLLOW, {})


@numba.njit(error_model="numpy")
def _empty(a):
    return a


_empty_timed = _timed(_empty, _K - 1)


@numba.njit(error_model="numpy")
def _loop_timed(n, x):
    s = 0.0
    for _ in range(n):
        s += _empty_timed(x)
    return s


def window_overhead(n: int = 20000) -> float:
    """Ticks a timer reads inside its own window (the empty block's time per call)."""
    inside = []
    for _ in range(21):
        _reset()
        _loop_timed(n, 1.0)
        inside.append(_TALLY[_K - 1, 0] / n)
    return float(np.median(inside[1:]))


def own_ticks(inside: float, cost: np.ndarray) -> np.ndarray:
    """Each block's own ticks of the last run, less what its timer and its callees' cost.

    ``inside`` the ticks a timer reads in its own window; ``cost`` (_NB,) the ticks a timed
    call of each block costs its caller (a doubled timer's outer window less its inner one).
    """
    t = _TALLY[:_NB]
    calls = _CALLS[:_NB, :_NB]
    return t[:, 0] - t[:, 1] - t[:, 2] * inside - calls @ (cost - inside)


def timer_cost() -> np.ndarray:
    """Per block, the ticks its timer costs the caller, from the last doubled run."""
    outer, inner, calls = _TALLY[:_NB, 0], _TALLY[_NB:2 * _NB, 0], _TALLY[:_NB, 2]
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(calls > 0, (outer - inner) / calls, np.nan)


@numba.njit
def _ticks_now():
    return _ticks()


def ticks_per_s() -> float:
    """Rate of the cycle counter, against the wall clock."""
    rates = []
    for _ in range(5):
        t0, k0 = time.perf_counter(), _ticks_now()
        while time.perf_counter() - t0 < 0.05:
            pass
        rates.append((_ticks_now() - k0) / (time.perf_counter() - t0))
    return float(np.median(rates))


# ---------------------------------------------------------------- recorders (isolation)

_CAP = 20_000
_X_TAPE, _U_TAPE = np.zeros((_CAP, layout.NX)), np.zeros((_CAP, layout.NU))
_K1_TAPE, _GIVEN_TAPE, _SUB_TAPE = np.zeros((_CAP, layout.NX)), np.zeros(_CAP), np.zeros(_CAP)
_IMU_TAPE, _TOUCH_TAPE, _POLL_TAPE = np.zeros((_CAP, 6)), np.zeros((_CAP, 8)), np.zeros((_CAP, 6))
_COUNT = np.zeros(2)
_TAPES = (_X_TAPE, _U_TAPE, _K1_TAPE, _GIVEN_TAPE, _SUB_TAPE, _IMU_TAPE, _TOUCH_TAPE,
          _POLL_TAPE, _COUNT)
_XA, _UA, _KA, _GA, _SA, _IA, _HA, _PA, _CNT = (a.ctypes.data for a in _TAPES)
K1_GIVEN = "k1_given" in inspect.signature(plant_mod._rk4_inplace.py_func).parameters
"""The flight loop hands the plant step its first stage (the last right-hand side it took)."""
_NX, _NU = layout.NX, layout.NU


def _plant_recorder(step):
    """Records each plant step's state, input, RK4 steps and (when the loop gives it) first
    stage."""
    if not K1_GIVEN:
        def rec(xi, u, p, c, dt, substeps, k1, k2, k3, k4, z, aux):
            n = numba.carray(_at(_CNT), (2,))
            i = int(n[0])
            if i < _CAP:
                numba.carray(_at(_XA), (_CAP, _NX))[i] = xi
                numba.carray(_at(_UA), (_CAP, _NU))[i] = u
                numba.carray(_at(_GA), (_CAP,))[i] = 0.0
                numba.carray(_at(_SA), (_CAP,))[i] = substeps
            n[0] = i + 1
            step(xi, u, p, c, dt, substeps, k1, k2, k3, k4, z, aux)
        return numba.njit(error_model="numpy")(rec)

    def rec_given(xi, u, p, c, dt, substeps, given, k1, k2, k3, k4, z, aux):
        n = numba.carray(_at(_CNT), (2,))
        i = int(n[0])
        if i < _CAP:
            numba.carray(_at(_XA), (_CAP, _NX))[i] = xi
            numba.carray(_at(_UA), (_CAP, _NU))[i] = u
            numba.carray(_at(_KA), (_CAP, _NX))[i] = k1
            numba.carray(_at(_GA), (_CAP,))[i] = 1.0 if given else 0.0
            numba.carray(_at(_SA), (_CAP,))[i] = substeps
        n[0] = i + 1
        step(xi, u, p, c, dt, substeps, given, k1, k2, k3, k4, z, aux)
    return numba.njit(error_model="numpy")(rec_given)


def _onboard_recorder(cycle):
    def rec(o, ns, beams, nc, us, ks, timers, g, dtheta, dv, poll, beam, range_m, velocity_m_s,
            valid, touch, dt, cmd):
        n = numba.carray(_at(_CNT), (2,))
        i = int(n[1])
        if i < _CAP:
            imu = numba.carray(_at(_IA), (_CAP, 6))[i]
            imu[0:3] = dtheta
            imu[3:6] = dv
            numba.carray(_at(_HA), (_CAP, 8))[i] = touch
            t = numba.carray(_at(_PA), (_CAP, 6))[i]
            t[0], t[1], t[2], t[3], t[4], t[5] = poll, beam, range_m, velocity_m_s, valid, dt
        n[1] = i + 1
        cycle(o, ns, beams, nc, us, ks, timers, g, dtheta, dv, poll, beam, range_m,
              velocity_m_s, valid, touch, dt, cmd)
    return numba.njit(error_model="numpy")(rec)


def _recording_kernel() -> Dispatcher:
    wrap = {plant_mod._rk4_inplace: _plant_recorder, onboard_mod.onboard_cycle: _onboard_recorder}
    return instrument(kernel_mod.fly_arrays, wrap, (kernel_mod.fly_arrays,), {})


@numba.njit(error_model="numpy")
def _replay_plant(xs, us, subs, n, p, c, dt):
    nx = xs.shape[1]
    y, k1, k2, k3, k4, z = (np.empty(nx), np.empty(nx), np.empty(nx), np.empty(nx),
                            np.empty(nx), np.empty(nx))
    aux = np.empty(10)
    s = 0.0
    for i in range(n):
        y[:] = xs[i]
        plant_mod._rk4_inplace(y, us[i], p, c, dt, int(subs[i]), k1, k2, k3, k4, z, aux)
        s += y[0]
    return s


@numba.njit(error_model="numpy")
def _replay_plant_given(xs, us, ks, given, subs, n, p, c, dt):
    nx = xs.shape[1]
    y, k1, k2, k3, k4, z = (np.empty(nx), np.empty(nx), np.empty(nx), np.empty(nx),
                            np.empty(nx), np.empty(nx))
    aux = np.empty(10)
    s = 0.0
    for i in range(n):
        y[:] = xs[i]
        k1[:] = ks[i]
        plant_mod._rk4_inplace(y, us[i], p, c, dt, int(subs[i]), given[i] != 0.0, k1, k2, k3,
                               k4, z, aux)
        s += y[0]
    return s


def replay_plant(n: int, p, c, dt: float) -> float:
    """Every recorded plant step of a landing, alone (its recorded state, input, RK4 steps,
    first stage)."""
    if K1_GIVEN:
        return _replay_plant_given(_X_TAPE, _U_TAPE, _K1_TAPE, _GIVEN_TAPE, _SUB_TAPE, n, p, c,
                                   dt)
    return _replay_plant(_X_TAPE, _U_TAPE, _SUB_TAPE, n, p, c, dt)


@numba.njit(error_model="numpy")
def replay_rhs(xs, us, given, subs, n, p, c, dt, kind, loaded):
    """The right-hand sides of the recorded plant steps alone, as many as the step takes.

    Four per RK4 stage but the first when the loop gave it, each at the step's state.

    ``kind`` 0: as the step evaluates them (with the load terms where a load can act), 1: the
    free-flight right-hand side (no load terms) everywhere; ``loaded`` 0: every step, 1: the
    steps under the riser, 2: the other steps where a foot may touch.
    """
    nx = xs.shape[1]
    xdot, aux = np.empty(nx), np.empty(10)
    s = 0.0
    for i in range(n):
        x, u = xs[i], us[i]
        substeps = int(subs[i])
        h = dt / substeps
        free = loads_mod._free_over(x, u, p, c, h)
        if loaded == 1 and u[12] == 0.0 or loaded == 2 and (free or u[12] != 0.0):
            continue
        for _ in range(4 * substeps - (1 if given[i] != 0.0 else 0)):
            if kind == 0 and not free:
                plant_mod._rhs(x, u, p, c, xdot, aux)
            else:
                plant_mod._rhs_free(x, u, p, c, xdot, aux)
            s += xdot[3]
    return s


@numba.njit(error_model="numpy")
def replay_onboard(imu, touch, polls, n, o, ns, beams, nc, us, ks, timers, g):
    """The onboard software of a landing, alone, on its recorded sensor data."""
    cmd = np.zeros(onboard_mod.M_SIZE)
    for i in range(n):
        t = polls[i]
        onboard_mod.onboard_cycle(o, ns, beams, nc, us, ks, timers, g, imu[i, 0:3], imu[i, 3:6],
                                  t[0] != 0.0, int(t[1]), t[2], t[3], t[4] != 0.0, touch[i],
                                  t[5], cmd)


def _cpu_min(fn, args, repeat: int) -> float:
    """[s] least CPU time of ``repeat`` calls of ``fn(*args)``."""
    best = np.inf
    for _ in range(repeat):
        t0 = time.process_time()
        fn(*args)
        best = min(best, time.process_time() - t0)
    return best


def plant_split(args: tuple, n: int, repeat: int) -> np.ndarray:
    """[s] the recorded plant steps' right-hand side, riser and legs terms and RK4 bookkeeping."""
    p, c, dt = args[1][0], args[2], args[3][kernel_mod.P_DT]
    tape = (_X_TAPE, _U_TAPE, _GIVEN_TAPE, _SUB_TAPE, n, p, c, dt)
    step = _cpu_min(replay_plant, (n, p, c, dt), repeat)
    core = _cpu_min(replay_rhs, tape + (1, 0), repeat)
    riser = _cpu_min(replay_rhs, tape + (0, 1), repeat) - _cpu_min(replay_rhs, tape + (1, 1),
                                                                    repeat)
    legs = _cpu_min(replay_rhs, tape + (0, 2), repeat) - _cpu_min(replay_rhs, tape + (1, 2),
                                                                   repeat)
    return np.array([core, riser, legs, step - core - riser - legs])


# ---------------------------------------------------------------- the Python round the kernel

PY_STAGES = [  # (object, attribute, label)
    (case_mod, "fly_case", "fly_case: the rest"),
    (case_mod, "case_inputs", "case inputs: the rest"),
    (case_mod, "case_generators", "case inputs: seed generators"),
    (CampaignConfig, "generators", "case inputs: seed generators"),
    (Dispersions, "sample", "case inputs: dispersion draws"),
    (case_mod, "draw_faults", "case inputs: fault draw"),
    (case_mod, "case_scenario", "case inputs: scenario (start height, pack_gains)"),
    (case_mod, "case_sensors", "case inputs: sensors (dataclasses.replace)"),
    (case_mod, "plant_parameters", "case inputs: plant dispersions p"),
    (case_mod, "plant_of", "case inputs: plant_of (hash of the vehicle's text)"),
    (case_mod, "fly", "fly: unpack the result"),
    (flight_mod, "pack_case", "pack_case: the rest (case scalars)"),
    (flight_mod, "SensorNoise", "pack_case: noise draws"),
    (flight_mod, "new_onboard", "pack_case: onboard state (pack_gains, navigation)"),
    (flight_mod, "initial_truth", "pack_case: initial truth (canopy)"),
    (flight_mod, "flight_parameters", "pack_case: flight parameters"),
    (flight_mod, "navigation_start", "pack_case: navigation start"),
    (flight_mod, "pack_imu", "pack_case: sensor arrays"),
    (flight_mod, "pack_dvdm", "pack_case: sensor arrays"),
    (flight_mod, "pack_feet", "pack_case: sensor arrays"),
    (flight_mod, "fly_packed", "kernel call: state copies, buffers"),
    (flight_mod, "fly_arrays", "KERNEL"),
    (flight_mod, "make_report", "report: make_report"),
    (case_mod, "navigation_error_at_contact", "judging: navigation error"),
    (case_mod, "_judge", "judging: limits, outcome"),
]


class StageTimer:
    """Wraps the named functions for the run; books each call's own time to its label."""

    def __init__(self, capture: bool = False):
        self.capture = capture
        self.own: dict[str, int] = {}
        self._stack: list[list[int]] = []
        self._saved: list[tuple[object, str, object]] = []
        self.kernel_args: tuple | None = None

    def _wrap(self, fn, label: str, capture: bool):
        def wrapper(*args, **kwargs):
            if capture:
                self.kernel_args = tuple(np.array(a, copy=True) if isinstance(a, np.ndarray)
                                         else a for a in args)
            self._stack.append([0])
            t0 = time.perf_counter_ns()
            try:
                return fn(*args, **kwargs)
            finally:
                dt = time.perf_counter_ns() - t0
                inner = self._stack.pop()[0]
                self.own[label] = self.own.get(label, 0) + dt - inner
                if self._stack:
                    self._stack[-1][0] += dt
        return wrapper

    def __enter__(self):
        for obj, name, label in PY_STAGES:
            fn = getattr(obj, name, None)
            if fn is not None:
                self._saved.append((obj, name, fn))
                setattr(obj, name, self._wrap(fn, label, self.capture and label == "KERNEL"))
        return self

    def __exit__(self, *exc):
        for obj, name, fn in reversed(self._saved):
            setattr(obj, name, fn)


_KERNEL_ARGS = list(inspect.signature(kernel_mod.fly_arrays.py_func).parameters)
_ONBOARD = slice(_KERNEL_ARGS.index("o"), _KERNEL_ARGS.index("g") + 1)
"""The kernel's arguments that are the onboard software's state (``onboard_cycle``'s first)."""
_GAINS = _KERNEL_ARGS.index("g")


def _fresh(args: tuple) -> tuple:
    return tuple(a.copy() if isinstance(a, np.ndarray) else a for a in args)


def dispatch_s(args: tuple, n: int = 300) -> float:
    """[s] numba's call overhead of the kernel: its arguments, a gain array of another layout."""
    a = list(_fresh(args))
    a[_GAINS] = a[_GAINS].copy()
    a[_GAINS][0] = -1.0  # another layout: the kernel returns at its first line
    best = []
    for _ in range(5):
        t0 = time.perf_counter()
        for _ in range(n):
            kernel_mod.fly_arrays(*a)
        best.append((time.perf_counter() - t0) / n)
    return min(best)


def main(argv: list[str] | None = None) -> None:
    """Measure and print the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=40, help="campaign cases (default 40)")
    ap.add_argument("--repeat", type=int, default=5, help="passes over the cases (default 5)")
    ap.add_argument("--seed", type=int, default=2026)
    ap.add_argument("--world", default="all",
                    help="the effects flown: all (default), none, or a comma-separated list")
    a = ap.parse_args(argv)
    config = CampaignConfig(n=max(a.cases, 1), seed=a.seed, world=parse_world(a.world))
    case_mod.fly_case(config, 0)  # compile / load the caches

    # 1. the Python of a case, and the kernel's arguments of each case
    args: list[tuple] = []
    for i in range(a.cases):
        with StageTimer(capture=True) as st:
            case_mod.fly_case(config, i)
        args.append(st.kernel_args)
    py = [dict() for _ in range(a.cases)]
    wall = np.full(a.cases, np.inf)
    for _ in range(a.repeat):
        for i in range(a.cases):
            t0 = time.perf_counter_ns()
            case_mod.fly_case(config, i)
            wall[i] = min(wall[i], time.perf_counter_ns() - t0)
        for i in range(a.cases):
            with StageTimer() as st:
                case_mod.fly_case(config, i)
            for k, v in st.own.items():
                py[i][k] = min(py[i].get(k, np.inf), v)
    labels = list(dict.fromkeys(label for _, _, label in PY_STAGES))
    py_us = {k: float(np.mean([c.get(k, 0.0) for c in py])) / 1e3 for k in labels}
    dispatch_us = float(np.mean([dispatch_s(x) for x in args[:5]])) * 1e6
    kernel_us = py_us.pop("KERNEL") - dispatch_us

    # 2. the kernel's blocks in context; 3. the plant step and the onboard cycle alone, on the
    # inputs recorded in the same landing
    t_compile = time.perf_counter()
    timed, doubled, recording = _timed_kernel(False), _timed_kernel(True), _recording_kernel()
    inside = window_overhead()
    rate = ticks_per_s()
    costs = []
    for x in args:
        for _ in range(a.repeat):
            _reset()
            doubled(*_fresh(x))
            costs.append(timer_cost())
    cost = np.nan_to_num(np.nanmedian(np.array(costs), axis=0))
    own = np.zeros((a.cases, _NB))
    split = np.zeros((a.cases, 4))
    iso_plant, iso_onboard, plain = np.zeros(a.cases), np.zeros(a.cases), np.zeros(a.cases)
    identical = replayed = True
    for i, x in enumerate(args):
        reference = _fresh(x)
        kernel_mod.fly_arrays(*reference)
        best = np.full(_NB, np.inf)
        for r in range(a.repeat):
            y = _fresh(x)
            _reset()
            timed(*y)
            if r == 0:
                identical &= all(np.array_equal(p, q, equal_nan=True) for p, q in
                                 zip(reference, y) if isinstance(p, np.ndarray))
            best = np.minimum(best, own_ticks(inside, cost))
        own[i] = best / rate
        _COUNT[:] = 0.0
        y = _fresh(x)
        recording(*y)
        n_plant, n_onboard = int(_COUNT[0]), int(_COUNT[1])
        assert max(n_plant, n_onboard) <= _CAP
        state = _fresh(x[_ONBOARD])
        replay_onboard(_IMU_TAPE, _TOUCH_TAPE, _POLL_TAPE, n_onboard, *state)
        replayed &= all(np.array_equal(u, v, equal_nan=True) for u, v in zip(state, y[_ONBOARD]))
        iso_onboard[i] = min(_cpu_min(replay_onboard, (_IMU_TAPE, _TOUCH_TAPE, _POLL_TAPE,
                                                       n_onboard, *_fresh(x[_ONBOARD])), 1)
                             for _ in range(a.repeat))
        p, c, dt = x[1][0], x[2], x[3][kernel_mod.P_DT]
        iso_plant[i] = _cpu_min(replay_plant, (n_plant, p, c, dt), a.repeat)
        split[i] = plant_split(x, n_plant, a.repeat)
        plain[i] = min(_cpu_min(kernel_mod.fly_arrays, _fresh(x), 1) for _ in range(a.repeat))
    t_compile = time.perf_counter() - t_compile
    # the kernel: the plant steps and the onboard cycles as timed alone, the rest of the plain
    # kernel's time the loop's own; each part split by the in-context shares of its blocks (the
    # plant step by the isolated timings), scaled to the kernel's time of the first pass
    ctx, plant_iso = own.mean(axis=0), split.mean(axis=0)
    kernel_s, plant_s, onboard_s = plain.mean(), iso_plant.mean(), iso_onboard.mean()
    loop_s = kernel_s - plant_s - onboard_s
    labels = list(KERNEL_BLOCKS)
    onboard = [k for k in labels if k.split(":")[0] in ONBOARD]
    loop = [k for k in labels[1:] if k not in onboard]
    scale = kernel_us / (kernel_s * 1e6)
    kernel_rows = [(k, scale * plant_s * 1e6 * v / plant_iso.sum())
                   for k, v in zip(PLANT_SPLIT, plant_iso)]
    for part, part_s in ((loop, loop_s), (onboard, onboard_s)):
        idx = [labels.index(k) for k in part]
        kernel_rows += [(labels[j], scale * part_s * 1e6 * ctx[j] / ctx[idx].sum()) for j in idx]

    print(f"{a.cases} campaign cases (seed {a.seed}, world {a.world}); each figure is a case's "
          f"least time over {a.repeat} passes, averaged over the cases")
    print(f"the instrumented kernel flies every case to the plain kernel's bits: {identical}; "
          f"the replayed onboard software ends in the kernel's state: {replayed}")
    onboard_ctx = ctx[[labels.index(k) for k in onboard]].sum()
    print(f"the plain kernel {kernel_s * 1e6:.0f} us a case: its plant steps alone "
          f"{plant_s * 1e6:.0f} us (right-hand side {plant_iso[0] * 1e6:.0f}, riser "
          f"{plant_iso[1] * 1e6:.0f}, legs {plant_iso[2] * 1e6:.0f}, bookkeeping "
          f"{plant_iso[3] * 1e6:.0f}), its onboard cycles alone {onboard_s * 1e6:.0f} us, the "
          f"loop's own work {loop_s * 1e6:.0f} us")
    print(f"instrumented in context (cycle counter {rate / 1e9:.2f} GHz; a timer costs its caller "
          f"{np.min(cost):.0f}-{np.max(cost):.0f} ticks a call, subtracted): the kernel "
          f"{ctx.sum() * 1e6:.0f} us, its plant steps {ctx[0] * 1e6:.0f} us, its onboard "
          f"cycles {onboard_ctx * 1e6:.0f} us")
    print()
    rows = [(f"kernel · {label}", us) for label, us in kernel_rows]
    rows.append(("kernel dispatch (numba unboxes 24 arguments)", dispatch_us))
    rows += [(label, us) for label, us in py_us.items()]
    total = kernel_us + dispatch_us + sum(py_us.values())
    print("| block | us per case | share of a case |")
    print("| --- | ---: | ---: |")
    for label, us in rows:
        print(f"| {label} | {us:.0f} | {100 * us / total:.1f} % |")
    for label, us in (("kernel", kernel_us), ("Python round the kernel", total - kernel_us),
                      ("a case (sum)", total)):
        print(f"| **{label}** | **{us:.0f}** | **{100 * us / total:.1f} %** |")
    print()
    print(f"a case unwrapped (fly_case alone): {np.mean(wall) / 1e3:.0f} us; instrumented copies "
          f"compiled and run in {t_compile:.0f} s")


if __name__ == "__main__":
    main()
