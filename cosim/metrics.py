"""Scores of a run: step-response figures, cavity-length holding, planing peaks.

Pure numpy functions on sampled signals (any signals, not only this project's), and
`compute_metrics`, which applies them to the variables that a scenario's `[metrics]` table
maps to roles. Definitions (also in docs/master.md):

- rise time: from the first crossing of 10 % to the first crossing of 90 % of the step
  (from the response's value before the step to the command's final value), crossings
  interpolated linearly between samples;
- settling time: from the step instant to the first sample after which the response stays
  within +-2 % of the step size around the final command value; NaN if it never settles;
- overshoot: largest excursion beyond the final command value in the step's direction, in
  the signal's units (0 when it never passes it);
- steady-state error: mean |command - response| over the last 10 % of the run;
- cavity length mean: over t >= start + 0.5 s (the start transient of the cavity is
  excluded);
- cavity settling time: from the start to the first sample after which |L - L_ref| <=
  10 % of L_ref for good (0 when always inside; NaN when the last sample is outside);
- cavity length maximum deviation |L - L_ref|: over t >= start + max(0.5 s, settling time)
  (after settling), over t >= start + 0.5 s when the cavity never settles;
- speed maximum deviation |V - V_command|: over t >= start + 0.5 s, like the cavity length;
- heading metrics: the step metrics above on the heading against its command, the times
  measured from the command's step (rise, settling) and the angles in degrees;
- roll maximum: largest |phi| over the run, degrees;
- peak magnitude: max over time of the Euclidean norm of the given components.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

# role -> what it names; the [metrics] table of a system file maps roles to variables
ROLES: dict[str, str] = {
    "depth": "vehicle depth, m (positive down)",
    "depth_ref": "depth command, m (variable or number)",
    "pitch": "pitch angle, rad",
    "pitch_ref": "pitch angle command, rad (variable or number)",
    "rudder": "horizontal cavitator rudder angle, rad",
    "cavity_length": "cavity length, m",
    "cavity_length_ref": "cavity length to hold, m (variable or number)",
    "mass_flow": "ventilation mass flow, kg/s",
    "planing_force": "planing normal force component(s), N (a name or a list)",
    "planing_moment": "planing moment component(s), N.m (a name or a list)",
    "speed": "vehicle speed, m/s",
    "speed_ref": "speed command, m/s (variable or number)",
    "heading": "heading (yaw) angle psi, rad",
    "heading_ref": "heading command, rad (variable or number; its step starts the metrics)",
    "heading_rudder": "vertical cavitator rudder angle, rad",
    "roll": "roll angle phi, rad",
    "position": "launch-frame position x, y, z of the vehicle, m (a list of three)",
}
METRIC_OPTIONS: dict[str, float] = {
    "transient_s": 0.5,      # cavity and speed metrics start this long after the start
    "cavity_band": 0.1,      # cavity settling band, fraction of L_ref
    "final_fraction": 0.1,   # steady-state error window: last fraction of the run
    "settling_band": 0.02,   # settling band, fraction of the step size
}


def _crossing(t: np.ndarray, s: np.ndarray, level: float) -> float:
    """First time s reaches `level` (s rising), interpolated; NaN if never."""
    hits = np.flatnonzero(s >= level)
    if hits.size == 0:
        return math.nan
    i = int(hits[0])
    if i == 0:
        return float(t[0])
    s0, s1 = s[i - 1], s[i]
    frac = (level - s0) / (s1 - s0) if s1 != s0 else 1.0
    return float(t[i - 1] + frac * (t[i] - t[i - 1]))


def rise_time(t: np.ndarray, y: np.ndarray, initial: float, final: float,
              low: float = 0.1, high: float = 0.9) -> float:
    """Time from `low` to `high` of the way from `initial` to `final`; NaN if not reached."""
    t, y = np.asarray(t, float), np.asarray(y, float)
    delta = final - initial
    if delta == 0 or not np.isfinite(delta):
        return math.nan
    s = (y - initial) / delta  # 0 -> 1 whatever the step's direction
    return _crossing(t, s, high) - _crossing(t, s, low)


def settling_time(t: np.ndarray, y: np.ndarray, initial: float, final: float,
                  band: float = 0.02, t_step: float | None = None) -> float:
    """Time from `t_step` after which |y - final| <= band |final - initial| for good."""
    t, y = np.asarray(t, float), np.asarray(y, float)
    t_step = float(t[0]) if t_step is None else t_step
    tol = band * abs(final - initial)
    if tol == 0 or not np.isfinite(tol) or t.size == 0:
        return math.nan
    keep = t >= t_step
    tt, yy = t[keep], y[keep]
    outside = ~(np.abs(yy - final) <= tol)  # NaN counts as outside
    if not outside.any():
        return 0.0
    last = int(np.flatnonzero(outside)[-1])
    if last == yy.size - 1:
        return math.nan
    return float(tt[last + 1] - t_step)


def overshoot(t: np.ndarray, y: np.ndarray, initial: float, final: float,
              t_step: float | None = None) -> float:
    """Largest excursion past `final` in the direction of the step (>= 0), signal units."""
    t, y = np.asarray(t, float), np.asarray(y, float)
    t_step = float(t[0]) if t_step is None else t_step
    direction = math.copysign(1.0, final - initial) if final != initial else 1.0
    yy = y[t >= t_step]
    if yy.size == 0:
        return math.nan
    return max(0.0, float(np.nanmax(direction * (yy - final))))


def final_window(t: np.ndarray, fraction: float = 0.1) -> np.ndarray:
    """Mask of the samples in the last `fraction` of the time span."""
    t = np.asarray(t, float)
    if t.size == 0:
        return np.zeros(0, bool)
    return t >= t[-1] - fraction * (t[-1] - t[0])


def mean_abs_error(t: np.ndarray, y: np.ndarray, ref: np.ndarray | float,
                   fraction: float = 0.1) -> float:
    """Mean |ref - y| over the last `fraction` of the run."""
    y = np.asarray(y, float)
    ref = np.broadcast_to(np.asarray(ref, float), y.shape)
    mask = final_window(t, fraction)
    return float(np.mean(np.abs(ref[mask] - y[mask]))) if mask.any() else math.nan


def window_mean(t: np.ndarray, y: np.ndarray, t_from: float) -> float:
    t, y = np.asarray(t, float), np.asarray(y, float)
    mask = t >= t_from
    return float(np.mean(y[mask])) if mask.any() else math.nan


def max_abs_deviation(t: np.ndarray, y: np.ndarray, ref: np.ndarray | float,
                      t_from: float) -> float:
    """max |y - ref| over t >= t_from."""
    t, y = np.asarray(t, float), np.asarray(y, float)
    ref = np.broadcast_to(np.asarray(ref, float), y.shape)
    mask = t >= t_from
    return float(np.max(np.abs(y[mask] - ref[mask]))) if mask.any() else math.nan


def cavity_settling_time(t: np.ndarray, length: np.ndarray, ref: np.ndarray | float,
                         band: float = 0.1) -> float:
    """Time from t[0] to the first sample after which |L - L_ref| <= band L_ref for good:
    0 when every sample is inside, NaN when the last one is outside (never settles)."""
    t, length = np.asarray(t, float), np.asarray(length, float)
    ref = np.broadcast_to(np.asarray(ref, float), length.shape)
    if t.size == 0:
        return math.nan
    outside = ~(np.abs(length - ref) <= band * np.abs(ref))  # NaN counts as outside
    if not outside.any():
        return 0.0
    last = int(np.flatnonzero(outside)[-1])
    if last == t.size - 1:
        return math.nan
    return float(t[last + 1] - t[0])


def cavity_max_dev_after_settling(t: np.ndarray, length: np.ndarray,
                                  ref: np.ndarray | float, settling: float,
                                  transient: float = 0.5) -> float:
    """max |L - L_ref| over t >= t[0] + max(transient, settling); over t >= t[0] +
    transient when the cavity never settles (settling NaN)."""
    t = np.asarray(t, float)
    if t.size == 0:
        return math.nan
    after = transient if not math.isfinite(settling) else max(transient, settling)
    return max_abs_deviation(t, length, ref, float(t[0]) + after)


def peak_magnitude(*components: np.ndarray) -> float:
    """max over time of sqrt(sum of squares of the components)."""
    if not components:
        return math.nan
    squares = sum(np.square(np.asarray(c, float)) for c in components)
    magnitude = np.sqrt(squares)
    if magnitude.size == 0 or np.all(np.isnan(magnitude)):
        return math.nan
    return float(np.nanmax(magnitude))


def step_of(t: np.ndarray, ref: np.ndarray) -> tuple[int, float] | None:
    """(index, final value) of a step command; None when `ref` is not one step.

    A command constant over the run counts as a step at the start time (a step at t = 0
    has already switched at the first sample).
    """
    ref = np.asarray(ref, float)
    if ref.size == 0:
        return None
    changes = np.flatnonzero(np.diff(ref) != 0)
    if changes.size == 0:
        return 0, float(ref[0])
    if changes.size == 1:
        return int(changes[0]) + 1, float(ref[-1])
    return None


def step_metrics(t: np.ndarray, y: np.ndarray, ref: np.ndarray | float,
                 band: float = 0.02, fraction: float = 0.1) -> dict[str, float]:
    """rise_time, settling_time, overshoot and steady_state_error of y following ref."""
    t, y = np.asarray(t, float), np.asarray(y, float)
    ref = np.broadcast_to(np.asarray(ref, float), y.shape)
    out = {"steady_state_error": mean_abs_error(t, y, ref, fraction)}
    step = step_of(t, ref)
    if step is None or t.size < 2:
        return out
    index, final = step
    initial = float(y[index - 1] if index > 0 else y[0])
    t_step = float(t[index])
    tt, yy = t[index:], y[index:]
    out["rise_time"] = rise_time(tt, yy, initial, final)
    out["settling_time"] = settling_time(tt, yy, initial, final, band, t_step)
    out["overshoot"] = overshoot(tt, yy, initial, final, t_step)
    return out


def compute_metrics(time: np.ndarray, get: Callable[[str], np.ndarray | None],
                    roles: dict[str, Any], options: dict[str, float] | None = None,
                    status: str = "ok") -> dict[str, Any]:
    """The scenario metrics from the recorded signals; roles not recorded are omitted.

    `get(name)` returns a recorded signal or None. NaN results (a response that never
    settles, a window with no samples) become None, so the dict is valid JSON.
    """
    opts = {**METRIC_OPTIONS, **(options or {})}
    t = np.asarray(time, float)
    out: dict[str, Any] = {}

    def signal(role: str) -> np.ndarray | float | None:
        value = roles.get(role)
        if value is None:
            return None
        if isinstance(value, (int, float)):
            return float(value)
        return get(value) if isinstance(value, str) else None

    def signals(role: str) -> list[np.ndarray] | None:
        value = roles.get(role)
        names = value if isinstance(value, list) else [value] if value else []
        arrays = [get(n) for n in names]
        return arrays if arrays and all(a is not None for a in arrays) else None

    depth, depth_ref = signal("depth"), signal("depth_ref")
    if isinstance(depth, np.ndarray) and depth_ref is not None and t.size:
        m = step_metrics(t, depth, depth_ref, opts["settling_band"], opts["final_fraction"])
        for key, name in (("rise_time", "depth_rise_time_s"),
                          ("settling_time", "depth_settling_time_s"),
                          ("overshoot", "depth_overshoot_m"),
                          ("steady_state_error", "depth_steady_state_error_m")):
            if key in m:
                out[name] = m[key]
    length = signal("cavity_length")
    if isinstance(length, np.ndarray) and t.size:
        t_from = float(t[0]) + opts["transient_s"]
        out["cavity_length_mean_m"] = window_mean(t, length, t_from)
        length_ref = signal("cavity_length_ref")
        if length_ref is not None:
            settle = cavity_settling_time(t, length, length_ref, opts["cavity_band"])
            out["cavity_settling_time_s"] = settle
            out["cavity_length_max_dev_m"] = cavity_max_dev_after_settling(
                t, length, length_ref, settle, opts["transient_s"])
    speed, speed_ref = signal("speed"), signal("speed_ref")
    if isinstance(speed, np.ndarray) and speed_ref is not None and t.size:
        out["speed_max_dev_m_s"] = max_abs_deviation(t, speed, speed_ref,
                                                     float(t[0]) + opts["transient_s"])
    heading, heading_ref = signal("heading"), signal("heading_ref")
    if isinstance(heading, np.ndarray) and heading_ref is not None and t.size:
        m = step_metrics(t, heading, heading_ref, opts["settling_band"],
                         opts["final_fraction"])
        deg = 180.0 / math.pi
        for key, name, scale in (("rise_time", "heading_rise_time_s", 1.0),
                                 ("settling_time", "heading_settling_time_s", 1.0),
                                 ("overshoot", "heading_overshoot_deg", deg),
                                 ("steady_state_error", "heading_steady_state_error_deg", deg)):
            if key in m:
                out[name] = m[key] * scale
    roll = signal("roll")
    if isinstance(roll, np.ndarray) and t.size:
        out["roll_max_abs_deg"] = float(np.max(np.abs(roll))) * 180.0 / math.pi
    force = signals("planing_force")
    if force is not None:
        out["planing_force_peak_N"] = peak_magnitude(*force)
    moment = signals("planing_moment")
    if moment is not None:
        out["planing_moment_peak_Nm"] = peak_magnitude(*moment)
    clean: dict[str, Any] = {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                             for k, v in out.items()}
    clean["status"] = status
    return clean


def magnitude_names(value: str | Sequence[str] | None) -> list[str]:
    if value is None:
        return []
    return [value] if isinstance(value, str) else list(value)
