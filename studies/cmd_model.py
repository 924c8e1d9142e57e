"""Print the vehicle table and run the model's self-checks."""

from __future__ import annotations

import argparse
import math

import numpy as np

from marsbrake.dynamics import load_vehicle
from marsbrake.sim.model_checks import run_checks
from marsbrake.studies import checks


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Register the options of ``marsbrake model``."""
    parser.add_argument(
        "--vehicle", metavar="FILE", help="vehicle TOML (default: the reference lander)"
    )


def vehicle_table(vehicle) -> str:
    """Return the vehicle's parameters as an aligned text table (file units)."""
    m, e, lte, g = vehicle.mass, vehicle.engine, vehicle.lte, vehicle.mars.gravity_m_s2
    deg = math.degrees
    rows = [
        ("mass at separation", f"{m.wet_mass_kg:.1f}", "kg"),
        ("propellant", f"{m.propellant_mass_kg:.1f}", "kg"),
        ("dry mass", f"{m.dry_mass_kg:.1f}", "kg"),
        ("inertia Ixx, Iyy, Izz", f"{m.inertia_xx_kg_m2:.0f}, {m.inertia_yy_kg_m2:.0f}, "
         f"{m.inertia_zz_kg_m2:.0f}", "kg m^2"),
        ("thrust range", f"{e.thrust_min_N:.0f} - {e.thrust_max_N:.0f}", "N"),
        ("thrust/weight n at separation",
         f"{e.thrust_min_N / (m.wet_mass_kg * g):.2f} - {e.thrust_max_N / (m.wet_mass_kg * g):.2f}",
         "-"),
        ("Isp braking engine / LTE", f"{e.isp_s:.0f} / {lte.isp_s:.0f}", "s"),
        ("chambers 1/3 on +-Y_b, 2/4 on +-Z_b at", f"{e.chamber_radius_m:.2f}", "m"),
        ("TCD angle range (linear characteristic)",
         f"{deg(e.tcd_angle_min_rad):.0f} - {deg(e.tcd_angle_max_rad):.0f}", "deg"),
        ("TCD characteristic slope", f"{e.tcd_slope_N_per_rad * math.pi / 180:.1f}", "N/deg"),
        ("TCC shift, limit", f"{e.tcc_shift_N_per_rad * math.pi / 180:.1f} N/deg, "
         f"+-{deg(e.tcc_angle_max_rad):.0f}", "deg"),
        ("drive lag, rate limit", f"{e.drive_lag_s:.3f} s, {deg(e.drive_rate_max_rad_s):.0f}",
         "deg/s"),
        ("thrust lag", f"{e.thrust_lag_s:.3f}", "s"),
        ("LTE thrust", f"{lte.thrust_N:.0f}", "N"),
        ("Mars gravity", f"{g:.3f}", "m/s^2"),
    ]
    w = max(len(r[0]) for r in rows)
    lines = [f"{vehicle.name}", ""] + [f"  {a:<{w}}  {b:>18}  {c}" for a, b, c in rows]
    lines += ["", "  LTE   position_B [m]          force dir_B             torque_B [N m]"]
    torques = vehicle.lte.torque_per_engine_B_Nm
    for j in range(8):
        pos = np.asarray(lte.positions_B_m[j])
        d = np.asarray(lte.directions_B[j])
        lines.append(f"  {j + 1:>3}   {np.array2string(pos, precision=2, sign=' '):<22}  "
                     f"{np.array2string(d, precision=3, sign=' '):<22}  "
                     f"{np.array2string(torques[j], precision=1, sign=' ')}")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    """Print the table, run the checks; exit 1 if any check fails."""
    vehicle = load_vehicle(checks.input_file("--vehicle", args.vehicle))
    print(vehicle_table(vehicle))
    print("\nself-checks")
    results = run_checks(vehicle)
    for r in results:
        mark = "PASS" if r.passed else "FAIL"
        print(f"  {mark}  {r.name:<40} {r.measured: .9g} (expected {r.expected: .9g} "
              f"+- {r.tolerance:g}) {r.unit}")
    failed = sum(not r.passed for r in results)
    print(f"\n{len(results) - failed} passed, {failed} failed")
    return 1 if failed else 0
