"""The unit of every study key, /runs metric and trajectory column, for the
axes and table headers of slipbench.plot (issue 24: units on every axis).

One table here, checked against the documents by tests/docs_test.py in
both directions: a study key's unit is the first word of its notes in
docs/INTERFACE.md's key table ("kg, mass"), a trajectory column's the unit
column of its table. The metrics follow docs/MODEL.md section 8. "–" marks
a dimensionless number (a ratio, a share, the paper's transformed errors);
a key or field that is a word, a count or a flag has no entry.
"""

from __future__ import annotations

from typing import Dict

DIMENSIONLESS = "–"

KEYS: Dict[str, str] = {
    "robot.m": "kg", "robot.Ic": "kg·m²", "robot.Iw": "kg·m²", "robot.b": "m", "robot.r": "m",
    "robot.L": "m",
    "contact.eps": "1/N", "contact.D": "N", "contact.G": "N", "contact.delta": "m/s",
    "controller.v_star": "m/s", "controller.k2": "1/m", "controller.k3": "1/m",
    "controller.R": "m", "controller.xi": "m/s", "controller.kv": "1/s",
    "controller.vn_max": "m/s", "controller.omega_max": "rad/s", "controller.k_d": "1/m²",
    "controller.k_alpha": "1/m", "controller.k_x": "1/s", "controller.k_y": "1/m²",
    "controller.k_psi": "1/m", "controller.m_hat": "kg", "controller.Ic_hat": "kg·m²",
    "controller.Iw_hat": "kg·m²", "controller.rate": "Hz",
    "path.diag1": "m", "path.diag2": "m", "path.fillet": "m", "path.radius": "m",
    "path.spline_radius": "m", "path.kappa_max": "1/m",
    "initial.d0": "m", "initial.alpha0": "rad",
    "sensor.position_sigma": "m", "sensor.heading_sigma": "rad",
    "sim.t_end": "s", "sim.output_dt": "s", "sim.d_limit": "m", "sim.corner_window": "m",
    "sim.projection_window": "m", "sim.max_cpu_seconds": "s",
}

METRICS: Dict[str, str] = {
    "r_star": DIMENSIONLESS, "d_star": "m", "e_ult": DIMENSIONLESS,
    "bound_ratio": DIMENSIONLESS, "envelope_ratio": DIMENSIONLESS,
    "transient_ratio": DIMENSIONLESS, "d_max": "m", "d_ult": "m",
    "d_bound_ratio": DIMENSIONLESS, "alpha_ult": "rad", "speed_err_ult": "m/s",
    "corner_dev": "m", "slip_lat_max": "m/s", "slip_max": "m/s", "path_kappa_max": "1/m",
    "sat_fraction": DIMENSIONLESS, "u_max": "N·m", "friction_use_max": DIMENSIONLESS,
    "beyond_peak_fraction": DIMENSIONLESS, "t_end_used": "s", "path_length": "m",
    "t_reached": "s", "cpu_seconds": "s",
}

COLUMNS: Dict[str, str] = {
    "t": "s", "x1": "m", "x2": "m", "theta": "rad", "phi1": "rad", "phi2": "rad", "vn": "m/s",
    "omega": "rad/s", "mu1": DIMENSIONLESS, "mu2": DIMENSIONLESS, "mu3": DIMENSIONLESS,
    "s": "m", "d": "m", "alpha": "rad", "e2": DIMENSIONLESS, "e3": DIMENSIONLESS,
    "V": DIMENSIONLESS, "vn_c": "m/s", "omega_c": "rad/s", "u1": "N·m", "u2": "N·m", "y1": "m",
    "y2": "m", "x1_meas": "m", "x2_meas": "m", "theta_meas": "rad",
}

# The report's derived stratum keys bin a key's values: its unit.
_DERIVED = {"eps decade": "contact.eps", "v_star bin": "controller.v_star"}


def unit(name: str) -> str:
    """The unit of a study key, metric or stratum key ("" if it has none)."""
    name = _DERIVED.get(name.strip(), name.strip())
    return KEYS.get(name) or METRICS.get(name, "")


def label(name: str) -> str:
    """An axis or header label: the name with its unit, "d_ult (m)"; a name
    without a unit as it is."""
    u = unit(name)
    return f"{name} ({u})" if u else name
