"""Review round twelve, input types: what a robotics engineer has to hand, fed to the public API.

Python lists and tuples, float32 / int64 arrays, 0-d arrays, numpy scalars, Fractions,
read-only arrays (``np.frombuffer``, a ROS message), non-contiguous views, Fortran order and
big-endian arrays (``'>f8'`` from a file). The expected value of every variant is the same
call on a plain contiguous float64 (or Python float) input -- the same computation from clean
input -- or a closed form (the chi-square quantile of two degrees of freedom,
:math:`-2 \\ln(1 - p)`), never the library's own output for the variant itself.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable
from fractions import Fraction
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from estimation.beliefs import Gaussian
from estimation.errors import ValidationError
from estimation.kalman import ConstantVelocity, KalmanFilter, PositionMeasurement
from estimation.kalman.bank import KalmanFilterBank
from estimation.metrics import gospa
from estimation.tracking.gating import chi2_threshold, gate
from estimation.tracking.tracker import world_from_sensor

# --- the variants ---------------------------------------------------------------------------


def _read_only(a: np.ndarray) -> np.ndarray:
    out = np.frombuffer(a.tobytes(), dtype=a.dtype).reshape(a.shape)  # as a ROS message gives it
    assert not out.flags.writeable
    return out


def _strided(a: np.ndarray) -> np.ndarray:
    """The same values as a non-contiguous view (every other column of a wider buffer)."""
    if a.ndim == 0:
        return a.copy()
    buf = np.full(a.shape[:-1] + (2 * a.shape[-1],), 99, dtype=a.dtype)
    buf[..., ::2] = a
    view = buf[..., ::2]
    assert a.size <= 1 or not view.flags.c_contiguous
    return view


VARIANTS: dict[str, Callable[[np.ndarray], Any]] = {
    "list": lambda a: a.tolist(),
    "read-only": _read_only,
    "strided": _strided,
    "fortran": np.asfortranarray,
    "big-endian": lambda a: a.astype(a.dtype.newbyteorder(">")),
}


def _same(x: Any, y: Any) -> bool:
    """Bit-for-bit equality of nested results (arrays, tuples, dataclass fields)."""
    if isinstance(x, tuple | list):
        return len(x) == len(y) and all(_same(u, v) for u, v in zip(x, y, strict=True))
    if isinstance(x, Gaussian):
        return _same((x.mean, x.cov), (y.mean, y.cov))
    return bool(np.array_equal(np.asarray(x), np.asarray(y), equal_nan=True))


def _cov(rng: np.random.Generator, n: int, d: int) -> np.ndarray:
    a = rng.normal(size=(n, d, d))
    return a @ np.swapaxes(a, 1, 2) + 0.5 * np.eye(d)


# --- controls: array variants across the estimation API (pass before and after) -------------


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), variant=st.sampled_from(sorted(VARIANTS)), n=st.integers(0, 4))
def test_array_variants_give_the_float64_numbers_and_leave_the_input_alone(seed: int, variant: str, n: int) -> None:
    """Control: the Kalman bank, the single filter, gating, GOSPA and world_from_sensor give the
    same numbers for every variant of their array inputs as for a contiguous float64 array, and
    never write to the caller's array (a copy taken before compares equal after)."""
    if variant == "list" and n == 0:
        n = 1  # an empty list has no shape (N, 4): it is (0,)
    rng = np.random.default_rng(seed)
    bank = KalmanFilterBank(ConstantVelocity(0.3), PositionMeasurement(0.01 * np.eye(2)))
    kf = KalmanFilter(ConstantVelocity(0.3), PositionMeasurement(0.01 * np.eye(2)))
    m, c = rng.normal(size=(n, 4)), _cov(rng, n, 4)
    z, pose = rng.normal(size=(n, 2)), rng.normal(size=3)
    calls: list[tuple[Callable[[Any], Any], np.ndarray]] = [
        (lambda a: bank.update(*bank.predict(a, c, 0.1), z), m),
        (lambda a: bank.update(*bank.predict(m, a, 0.1), z), c),
        (lambda a: bank.update(m, c, a), z),
        (lambda a: world_from_sensor(z, c[:, :2, :2], a), pose),
        (lambda a: gospa(a, z[::-1]).distance, z),
        (lambda a: (lambda g: (g.rows, g.cols, g.d2))(gate(a, c[:, :2, :2] + 0.1 * np.eye(2), z, 9.21)), z),
    ]
    if n:
        calls.append((lambda a: kf.update(kf.predict(Gaussian(a, c[0]), 0.1), z[0]), m[0]))
    for fn, arg in calls:
        expected = fn(arg.copy())
        value = VARIANTS[variant](arg)
        before = copy.deepcopy(value)
        assert _same(fn(value), expected), variant
        assert _same(value, before), f"{variant}: input modified"


# --- finding: chi2_threshold of a Fraction ---------------------------------------------------


def test_chi2_threshold_takes_a_fraction_and_a_0d_array() -> None:
    """chi2_threshold(Fraction(99, 100)) raised scipy's bare TypeError ("ufunc 'gammaincinv' not
    supported for the input types"): the range check passed the Fraction on to chi2.ppf. Expected:
    the chi-square quantile of two degrees of freedom in closed form, :math:`-2 \\ln(1 - p)`
    (the CDF is :math:`1 - e^{-x/2}`), 9.2103... for p = 0.99, the value of the float 0.99."""
    expected = -2.0 * math.log(1.0 - 0.99)
    assert chi2_threshold(0.99) == pytest.approx(expected, rel=1e-12)  # control: the float
    assert chi2_threshold(Fraction(99, 100)) == pytest.approx(expected, rel=1e-12)
    assert chi2_threshold(np.array(0.99)) == pytest.approx(expected, rel=1e-12)
    with pytest.raises(ValidationError, match="gate_probability"):
        chi2_threshold("0.99")  # type: ignore[arg-type]  # text: named, not '<' not supported

