"""The orientation convention, checked on geometry worked out by hand.

Sensor at the origin (REP-103: x forward, y left, angles counter-clockwise).
For a chair at (2, 0) the bearing from the chair to the sensor is
atan2(0 - 0, 0 - 2) = pi, so alpha = wrap(psi - pi).
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from estimation.errors import UnknownLabelError, ValidationError
from estimation.orientation import (
    EIGHT_CLASS,
    SIX_CLASS,
    OrientationScheme,
    relative_orientation,
    scheme,
    world_heading,
    wrap_angle,
)

PI = np.pi
CHAIR = (2.0, 0.0)


def six(psi: float, chair: tuple[float, float] = CHAIR) -> int:
    return int(SIX_CLASS.classify(relative_orientation(psi, chair)))


def eight(psi: float, chair: tuple[float, float] = CHAIR) -> int:
    return int(EIGHT_CLASS.classify(relative_orientation(psi, chair)))


def test_wrap_angle_half_open_interval() -> None:
    # [-pi, pi): pi itself maps to -pi; 3 pi = pi + 2 pi maps to -pi as well.
    np.testing.assert_allclose(wrap_angle([PI, 3 * PI, -PI, 2 * PI + 0.1, -0.1]),
                               [-PI, -PI, -PI, 0.1, -0.1], atol=1e-12)


def test_chair_facing_the_sensor_is_front() -> None:
    # psi = pi points from (2, 0) at the origin: alpha = wrap(pi - pi) = 0.
    assert relative_orientation(PI, CHAIR) == pytest.approx(0.0)
    assert SIX_CLASS.labels[six(PI)] == "front"


def test_turned_45_degrees_ccw_shows_the_right_side() -> None:
    # psi = pi + pi/4: alpha = pi/4 = +45 deg -> right45 (turning left shows the sensor the right side).
    assert relative_orientation(PI + PI / 4, CHAIR) == pytest.approx(PI / 4)
    assert SIX_CLASS.labels[six(PI + PI / 4)] == "right45"
    # psi = pi + pi/2 = -pi/2 (facing -y): alpha = +90 deg -> right
    assert SIX_CLASS.labels[six(-PI / 2)] == "right"
    # psi = pi - pi/4: alpha = -45 deg -> left45; psi = pi/2: alpha = -90 deg -> left
    assert SIX_CLASS.labels[six(PI - PI / 4)] == "left45"
    assert SIX_CLASS.labels[six(PI / 2)] == "left"


def test_facing_away_is_back() -> None:
    # psi = 0: alpha = wrap(0 - pi) = -pi, which is the back centre (180 deg).
    assert SIX_CLASS.labels[six(0.0)] == "back"
    assert EIGHT_CLASS.labels[eight(0.0)] == "back"


def test_back_45_orientations_are_excluded_in_six_and_named_in_eight() -> None:
    # psi = pi/4: alpha = pi/4 - pi = -135 deg; psi = -pi/4: alpha = -5pi/4 -> +135 deg.
    assert relative_orientation(PI / 4, CHAIR) == pytest.approx(-3 * PI / 4)
    assert relative_orientation(-PI / 4, CHAIR) == pytest.approx(3 * PI / 4)
    assert six(PI / 4) == -1 and six(-PI / 4) == -1
    assert EIGHT_CLASS.labels[eight(PI / 4)] == "back_left45"
    assert EIGHT_CLASS.labels[eight(-PI / 4)] == "back_right45"


def test_sensor_on_the_chairs_right_side() -> None:
    # Chair at (0, 3) facing +x (psi = 0): the sensor lies at -y from the chair, on its right.
    # bearing = atan2(-3, 0) = -pi/2, alpha = 0 - (-pi/2) = +pi/2 -> right.
    assert SIX_CLASS.labels[six(0.0, (0.0, 3.0))] == "right"
    # Same chair facing -y (psi = -pi/2) faces the sensor -> front.
    assert SIX_CLASS.labels[six(-PI / 2, (0.0, 3.0))] == "front"


def test_bin_edges_and_gaps() -> None:
    deg = np.deg2rad
    # six: the nearest centre within 22.5 deg wins; 112.5..157.5 deg has no class.
    got = SIX_CLASS.classify(deg(np.array([22.5, 22.6, 100.0, 120.0, 135.0, 160.0, -170.0])))
    assert got.tolist() == [0, 1, 2, -1, -1, 3, 3]
    # eight covers the circle: 120 deg is 15 deg from back_right45 (135).
    assert EIGHT_CLASS.labels[int(EIGHT_CLASS.classify(deg(120.0)))] == "back_right45"
    assert EIGHT_CLASS.classify(np.zeros((2, 3))).shape == (2, 3)


def test_sensor_elsewhere_and_world_heading_inverse() -> None:
    # Sensor at (1, 1), chair at (1, 4): bearing chair->sensor = atan2(-3, 0) = -pi/2.
    assert relative_orientation(0.0, (1.0, 4.0), (1.0, 1.0)) == pytest.approx(PI / 2)
    assert world_heading(PI / 2, (1.0, 4.0), (1.0, 1.0)) == pytest.approx(0.0)


@settings(max_examples=50, deadline=None)
@given(st.floats(-10, 10), st.floats(-5, 5), st.floats(-5, 5))
def test_world_heading_inverts_relative_orientation(psi: float, x: float, y: float) -> None:
    if abs(x) + abs(y) < 1e-3:
        return  # bearing undefined at the sensor itself
    alpha = relative_orientation(psi, (x, y))
    assert -PI <= alpha < PI
    back = world_heading(alpha, (x, y))
    assert abs(float(wrap_angle(back - psi))) < 1e-9


def test_scheme_lookup_and_validation() -> None:
    assert scheme("six") is SIX_CLASS and scheme("eight") is EIGHT_CLASS
    assert SIX_CLASS.n_classes == 6 and EIGHT_CLASS.n_classes == 8
    np.testing.assert_allclose(SIX_CLASS.centres, np.deg2rad([0, 45, 90, 180, -45, -90]))
    assert SIX_CLASS.index("back") == 3
    with pytest.raises(UnknownLabelError, match=r"scheme: 'nine' is not one of"):
        scheme("nine")
    with pytest.raises(UnknownLabelError, match=r"orientation class: 'up'"):
        SIX_CLASS.index("up")
    with pytest.raises(ValidationError, match=r"labels: expected one label per class centre"):
        OrientationScheme("bad", ("a", "b"), (0.0,))
    with pytest.raises(ValidationError, match=r"labels: expected unique names"):
        OrientationScheme("bad", ("a", "a"), (0.0, 90.0))
