"""wrap_angle (estimation.orientation's, re-exported by decision.avoidance): a float takes a short path."""

from __future__ import annotations

import numpy as np

from decision.avoidance import wrap_angle
from estimation.orientation import wrap_angle as wrap_heading


def test_a_float_wraps_as_the_array_path_does_bit_for_bit() -> None:
    """Random angles, tiny ones, multiples of pi and one rounding step below them: the float
    path (the controllers call it per ray and per step) gives the array path's value, and
    -pi for an angle just below -pi (the half-open interval [-pi, pi))."""
    rng = np.random.default_rng(3)
    k = np.arange(-20, 21) * np.pi
    x = np.concatenate([rng.uniform(-50, 50, 2000), rng.normal(0, 1e-300, 50), k,
                        np.nextafter(k, -np.inf), np.nextafter(k, np.inf)])
    by_array = wrap_angle(x)
    by_float = np.array([float(wrap_angle(float(v))) for v in x])
    assert np.array_equal(by_array, by_float)
    assert float(wrap_angle(float(np.nextafter(-np.pi, -np.inf)))) == -np.pi
    assert np.all((by_array >= -np.pi) & (by_array < np.pi))
    assert wrap_angle(0.5).shape == ()  # an ndarray, as for any input


def test_the_controllers_wrap_angle_is_the_orientation_modules() -> None:
    """One function, not two copies that drift apart (they once differed at -pi)."""
    assert wrap_angle is wrap_heading
