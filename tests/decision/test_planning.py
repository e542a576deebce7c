"""Keep-out costmap and path prediction against values worked by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from decision.planning import GridSpec, KeepOutCostmap, KeepOutShape, TrackView, predict_paths
from estimation.errors import ValidationError

WHEELCHAIR = KeepOutShape(front=1.2, rear=0.45, side=0.5)


def chair(x=0.0, y=0.0, heading=0.0, existence=1.0, heading_probs=None, centres=None, track_id=1):
    if heading_probs is None:
        heading_probs, centres = [1.0], [heading]
    return TrackView(track_id, "wheelchair", [x, y], [0.0, 0.0], np.zeros((4, 4)),
                     heading_probs, centres, existence)


def test_front_costs_more_than_back_by_hand():
    cm = KeepOutCostmap({"wheelchair": WHEELCHAIR})
    c = cm.cost_at([chair()], [[1.0, 0.0], [-1.0, 0.0], [1.2, 0.0], [-0.45, 0.0], [0.0, 0.5]])
    # u = +1: exp(-0.5 * 1 / 1.2^2) = exp(-0.347222) = 0.706648
    # u = -1: exp(-0.5 * 1 / 0.45^2) = exp(-2.469136) = exp(-2.5) * exp(0.030864) = 0.082085 * 1.031345 = 0.084658
    # one sigma ahead, behind and aside: exp(-0.5) = 0.606531
    np.testing.assert_allclose(c, [0.706648, 0.084658, 0.606531, 0.606531, 0.606531], atol=1e-6)


def test_heading_is_rotated_counter_clockwise():
    cm = KeepOutCostmap({"wheelchair": WHEELCHAIR})
    # facing +y (psi = pi/2): the point (0, 1) is ahead, (0, -1) behind
    c = cm.cost_at([chair(heading=math.pi / 2)], [[0.0, 1.0], [0.0, -1.0]])
    np.testing.assert_allclose(c, [math.exp(-0.5 / 1.44), math.exp(-0.5 / 0.2025)], atol=1e-12)


def test_expectation_over_heading_belief_and_existence():
    cm = KeepOutCostmap({"wheelchair": WHEELCHAIR})
    t = chair(heading_probs=[0.5, 0.5], centres=[0.0, math.pi], existence=0.5)
    c = cm.cost_at([t], [[1.0, 0.0]])
    # 0.5 * (0.5 * 0.706648 + 0.5 * 0.084658) = 0.197827
    np.testing.assert_allclose(c, [0.5 * (0.5 * math.exp(-0.5 / 1.44) + 0.5 * math.exp(-0.5 / 0.2025))])


def test_two_tracks_combine_as_probabilistic_union():
    cm = KeepOutCostmap({"wheelchair": WHEELCHAIR})
    a, b = chair(x=-1.2, track_id=1), chair(x=2.0, heading=math.pi, track_id=2)
    # point (0, 0): 1.2 m ahead of a -> exp(-0.5); 2 m ahead of b -> exp(-0.5 * 4 / 1.44)
    ca, cb = math.exp(-0.5), math.exp(-2.0 / 1.44)
    np.testing.assert_allclose(cm.cost_at([a, b], [[0.0, 0.0]]), [1 - (1 - ca) * (1 - cb)], atol=1e-12)


def test_position_uncertainty_widens_the_zone():
    cm = KeepOutCostmap({"wheelchair": WHEELCHAIR})
    cov = np.diag([0.09, 0.04, 0.0, 0.0])  # largest position variance 0.09 m^2
    t = TrackView(1, "wheelchair", [0, 0], [0, 0], cov, [1.0], [0.0])
    # behind at 0.45 m: exp(-0.5 * 0.2025 / (0.2025 + 0.09))
    np.testing.assert_allclose(cm.cost_at([t], [[-0.45, 0.0]]), [math.exp(-0.5 * 0.2025 / 0.2925)], atol=1e-12)


def test_grid_matches_point_queries():
    cm = KeepOutCostmap()
    spec = GridSpec(origin=(-2.0, -1.0), shape=(4, 8), resolution=0.5)
    g = cm.grid([chair()], spec)
    assert g.shape == (4, 8)
    # cell (row 2, col 6) has centre (-2 + 6.5 * 0.5, -1 + 2.5 * 0.5) = (1.25, 0.25)
    np.testing.assert_allclose(g[2, 6], cm.cost_at([chair()], [[1.25, 0.25]])[0])


@settings(max_examples=50, deadline=None)
@given(st.floats(-3, 3), st.floats(-3, 3), st.floats(-math.pi, math.pi), st.floats(0, 1))
def test_cost_is_a_probability(x, y, psi, existence):
    cm = KeepOutCostmap()
    c = cm.cost_at([chair(heading=psi, existence=existence), chair(x=1.0)], [[x, y]])
    assert 0.0 <= c[0] <= 1.0


def test_predicted_paths_by_hand():
    t = TrackView(7, "wheelchair", [0.0, 0.0], [1.0, 0.0], np.zeros((4, 4)))
    (path,) = predict_paths([t], horizon=1.0, dt=0.5, accel_psd=0.5)
    np.testing.assert_allclose(path.times, [0.5, 1.0])
    np.testing.assert_allclose(path.means, [[0.5, 0.0], [1.0, 0.0]])
    # white-noise acceleration from a certain start: var_x(t) = q t^3 / 3, exactly, at every step
    np.testing.assert_allclose(path.covs[:, 0, 0], [0.5 * 0.125 / 3, 0.5 / 3], rtol=1e-12)
    assert path.track_id == 7


def test_bad_input_is_named():
    with pytest.raises(ValidationError, match="front"):
        KeepOutShape(front=-1.0, rear=0.4, side=0.4)
    with pytest.raises(ValidationError, match="position"):
        TrackView(1, "wheelchair", [np.nan, 0.0], [0, 0], np.zeros((4, 4)))
    with pytest.raises(ValidationError, match="heading_probs"):
        TrackView(1, "wheelchair", [0, 0], [0, 0], np.zeros((4, 4)), [0.3, 0.3], [0.0, 1.0])
    with pytest.raises(ValidationError, match="horizon"):
        predict_paths([], horizon=0.0)
    with pytest.raises(ValidationError, match="resolution"):
        GridSpec((0.0, 0.0), (2, 2), 0.0)


def test_cov_must_be_symmetric_psd():
    # -I is symmetric with eigenvalue -1; the second is PSD in its diagonal but not symmetric.
    with pytest.raises(ValidationError, match="cov.*positive semi-definite"):
        TrackView(1, "wheelchair", [0, 0], [0, 0], -np.eye(4))
    skew = np.eye(4) * 0.01
    skew[0, 1] = 5.0
    with pytest.raises(ValidationError, match="cov.*symmetric"):
        TrackView(1, "wheelchair", [0, 0], [0, 0], skew)
    TrackView(1, "wheelchair", [0, 0], [0, 0], np.diag([0.01, 0.01, 0.0, 0.0]))  # PSD, singular: fine


@pytest.mark.parametrize("q", [-5.0, float("nan"), float("inf")])
def test_accel_psd_must_be_finite_and_non_negative(q):
    t = TrackView(7, "wheelchair", [0.0, 0.0], [1.0, 0.0], np.zeros((4, 4)))
    with pytest.raises(ValidationError, match="accel_psd"):
        predict_paths([t], horizon=1.0, dt=0.5, accel_psd=q)
    # q = 0: no process noise, a certain start stays certain
    (path,) = predict_paths([t], horizon=1.0, dt=0.5, accel_psd=0.0)
    np.testing.assert_array_equal(path.covs, 0.0)


def test_a_flat_heading_belief_over_many_bins_still_costs():
    # K = 20001 bins, each 1/K < 1e-4 (the old absolute filter dropped them all: cost 0). At
    # q = (1, 0) a chair at the origin facing psi has u = cos(psi), v = -sin(psi); q is ahead
    # (sigma_u = 1.2) for cos(psi) >= 0, else behind (0.45); side 0.5. The cost is the mean of
    #   exp(-1/2 [cos^2 psi / sigma_u^2 + sin^2 psi / 0.25])
    # over the K equally likely centres psi_k = 2 pi k / K.
    K = 20001
    psi = 2 * np.pi * np.arange(K) / K
    cm = KeepOutCostmap({"wheelchair": WHEELCHAIR})
    t = TrackView(1, "wheelchair", [0, 0], [0, 0], np.zeros((4, 4)), np.full(K, 1.0 / K), psi)
    su2 = np.where(np.cos(psi) >= 0, 1.44, 0.2025)
    fine = np.exp(-0.5 * (np.cos(psi) ** 2 / su2 + np.sin(psi) ** 2 / 0.25)).mean()
    assert 0.1 < fine < 0.5  # a real cost, not the 0 the absolute 1e-4 filter gave
    np.testing.assert_allclose(cm.cost_at([t], [[1.0, 0.0]]), [fine], rtol=1e-9)


@pytest.mark.parametrize(("spec", "field"), [
    (((0, 0), (2.5, 3), 0.5), "shape"), (((0, 0), (2, 3, 4), 0.5), "shape"), (((0, 0), (0, 3), 0.5), "shape"),
    (((0, 0), (True, 3), 0.5), "shape"), (((np.nan, 0), (2, 3), 0.5), "origin"), (((0,), (2, 3), 0.5), "origin"),
    (((0, 0), (2, 3), "a"), "resolution"), (((0, 0), (2, 3), np.nan), "resolution"),
])
def test_gridspec_bad_fields_are_named(spec, field):
    with pytest.raises(ValidationError, match=f"^{field}:"):
        GridSpec(*spec)
    # integers of numpy type are integers
    assert GridSpec((0, 0), (np.int64(2), 3), np.float32(0.5)).shape == (2, 3)


def test_a_track_view_keeps_its_own_read_only_arrays() -> None:
    # The view held the caller's arrays: changing them afterwards made a checked covariance
    # indefinite and the heading probabilities non-stochastic.
    c = np.diag([0.04, 0.01, 0.1, 0.1])
    pos, cov, hp = np.array([1.0, 2.0]), c.copy(), np.array([0.5, 0.5])
    tv = TrackView(1, "wheelchair", pos, [0.0, 0.0], cov, heading_probs=hp, heading_centres=np.array([0.0, np.pi]))
    pos[0], cov[0, 0], hp[0] = 50.0, -5.0, 7.0
    assert tv.position.tolist() == [1.0, 2.0] and tv.cov[0, 0] == 0.04 and tv.heading_probs.tolist() == [0.5, 0.5]
    assert not tv.position.flags.writeable and not tv.cov.flags.writeable
    for bad in ("0.5", None, np.array([0.5])):
        with pytest.raises(ValidationError, match="existence: expected a real number"):
            TrackView(1, "wheelchair", [1.0, 2.0], [0.0, 0.0], c, existence=bad)  # type: ignore[arg-type]


def test_a_horizon_below_one_step_predicts_one_step() -> None:
    c = np.diag([0.04, 0.01, 0.1, 0.1])
    paths = predict_paths([TrackView(1, "wheelchair", [1.0, 2.0], [0.0, 0.0], c)], horizon=1e-10, dt=1.0)
    assert len(paths[0].times) == 1  # ceil(1e-10 / 1) = 1; it made none
    with pytest.raises(ValidationError, match="horizon: expected a real number"):
        predict_paths([], horizon="3")  # type: ignore[arg-type]


def test_keep_out_shapes_and_track_lists_are_checked() -> None:
    from decision.planning import KeepOutCostmap, KeepOutShape, TrackView

    with pytest.raises(ValidationError, match="front: expected a real number"):
        KeepOutShape("1.2", 0.45, 0.5)  # type: ignore[arg-type]
    with pytest.raises(ValidationError, match=r"shapes\['wheelchair'\]: expected a KeepOutShape"):
        KeepOutCostmap(shapes={"wheelchair": (1.2, 0.45, 0.5)})  # type: ignore[dict-item]
    view = TrackView(1, "wheelchair", [0.0, 0.0], [0.5, 0.0], np.zeros((4, 4)))
    with pytest.raises(ValidationError, match="one TrackView; pass"):
        KeepOutCostmap().cost_at(view, [[0.9, 0.0]])  # type: ignore[arg-type]
    # no heading belief and 0.5 m/s: the velocity's direction is taken as certain (documented):
    # by hand exp(-0.5 0.81 / 1.2^2) = 0.755 ahead and exp(-0.5 0.81 / 0.45^2) = 0.135 behind
    ahead, behind = KeepOutCostmap().cost_at([view], [[0.9, 0.0], [-0.9, 0.0]])
    assert ahead == pytest.approx(np.exp(-0.5 * 0.81 / 1.44), abs=1e-3)
    assert behind == pytest.approx(np.exp(-0.5 * 0.81 / 0.2025), abs=1e-3)
