"""The trapezoidal rest-to-rest profile of the supervisors' straight moves."""

import numpy as np
import pytest

from vhdrake.control.motion_profile import trapezoid_duration, trapezoid_travel


@pytest.mark.parametrize("length", [0.13, 0.09, 0.004, 0.0])  # cruise; cruise; triangle; none
def test_moves_rest_to_rest_within_its_bounds(length):
    speed, accel = 0.04, 0.1
    T = trapezoid_duration(length, speed, accel)
    t = np.linspace(-0.1, T + 0.1, 20001)
    s = np.array([trapezoid_travel(x, length, speed, accel) for x in t])
    assert s[0] == 0.0 and s[-1] == length
    assert np.all(np.diff(s) >= -1e-15)  # never back
    dt = t[1] - t[0]
    v = np.diff(s) / dt
    assert v.max() <= speed + 1e-9 and abs(v[0]) < 1e-9 and abs(v[-1]) < 1e-9
    a = np.diff(v) / dt
    assert np.abs(a).max() <= accel * (1 + 1e-3) + 1e-6
    if length >= speed**2 / accel:  # long enough to cruise: as long as at full speed + v/a
        assert T == pytest.approx(length / speed + speed / accel)
    elif length > 0:  # a triangle: its peak speed is below the bound
        assert v.max() < speed and T == pytest.approx(2 * np.sqrt(length / accel))


def test_bad_bounds_are_named():
    with pytest.raises(ValueError, match="speed"):
        trapezoid_travel(0.1, 0.1, 0.0, 0.1)
    with pytest.raises(ValueError, match="accel"):
        trapezoid_duration(0.1, 0.04, float("nan"))
    with pytest.raises(ValueError, match="length"):
        trapezoid_duration(-0.01, 0.04, 0.1)
