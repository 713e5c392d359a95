"""Rest-to-rest motion along a line with bounded speed and acceleration (a trapezoidal
velocity profile; triangular when the line is too short to reach full speed).

A supervisor's straight move that starts or stops with a velocity step shakes the hand, and
the wrist F/T feels the hand's mass times that acceleration as a force: a 4 cm/s step at the
start of the grasp's descent read 3.9 N, above the 3 N that means contact. Public API:
``trapezoid_travel(t, length, speed, accel)`` → m, ``trapezoid_duration(length, speed,
accel)`` → s. Units: m, s, m/s, m/s².
"""

from __future__ import annotations

import math


def _check(length: float, speed: float, accel: float) -> None:
    for name, value, low in (
        ("length", length, 0.0),
        ("speed", speed, None),
        ("accel", accel, None),
    ):
        ok = math.isfinite(value) and (value >= low if low is not None else value > 0)
        if not ok:
            what = "≥ 0" if low is not None else "> 0"
            raise ValueError(f"{name}: expected a finite number {what}, got {value!r}")


def _phases(length: float, speed: float, accel: float) -> tuple[float, float, float]:
    """(acceleration time s, cruise time s, peak speed m/s) of the move."""
    t_acc = speed / accel
    if accel * t_acc**2 >= length:  # no cruise: accelerate to half way, then brake
        t_acc = math.sqrt(length / accel)
        return t_acc, 0.0, accel * t_acc
    return t_acc, (length - accel * t_acc**2) / speed, speed


def trapezoid_duration(length: float, speed: float, accel: float) -> float:
    """Time (s) a rest-to-rest move of ``length`` m takes at most ``speed`` m/s and ``accel``
    m/s²."""
    _check(length, speed, accel)
    t_acc, t_cruise, _ = _phases(length, speed, accel)
    return 2.0 * t_acc + t_cruise


def trapezoid_travel(t: float, length: float, speed: float, accel: float) -> float:
    """Distance (m) travelled ``t`` s after the start of a rest-to-rest move of ``length`` m
    at most ``speed`` m/s and ``accel`` m/s²: 0 before the start, ``length`` after the end;
    continuous, with a continuous speed."""
    _check(length, speed, accel)
    t_acc, t_cruise, v = _phases(length, speed, accel)
    if t <= 0.0:
        return 0.0
    if t < t_acc:
        return 0.5 * accel * t * t
    if t < t_acc + t_cruise:
        return 0.5 * v * t_acc + v * (t - t_acc)
    left = 2.0 * t_acc + t_cruise - t
    return length if left <= 0.0 else length - 0.5 * accel * left * left
