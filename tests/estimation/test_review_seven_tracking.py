"""Review round seven: tracking fixes, each with the case that showed the bug."""

from __future__ import annotations

import pickle

import numpy as np
import pytest

from estimation.errors import TimeOrderError, ValidationError
from estimation.tracking import Detection, ManagementPolicy, ObjectClass, Tracker


def _occluded_neighbour(perturb: float, seed: int) -> str:
    """Two still chairs 0.7 m apart; then A is hidden and only B is seen. Returns, per scan,
    which track took B's detection ("A", "B" or "-")."""
    rng = np.random.default_rng(seed)
    cls = ObjectClass("chair", policy=ManagementPolicy(max_coast_time=5.0, max_position_std=5.0))
    tr = Tracker([cls])
    sd = 0.05
    r = sd**2 * np.eye(2)
    a, b = np.array([3.0, 0.0]), np.array([3.0, 0.7])
    for k in range(10):
        t = 0.1 * k
        tr.step([Detection(t, a + sd * rng.standard_normal(2), r, label="chair"),
                 Detection(t, b + sd * rng.standard_normal(2), r, label="chair")], t)
    rep = tr.report()
    id_a = int(rep.ids[np.argmin(np.hypot(*(rep.positions - a).T))])
    id_b = int(rep.ids[np.argmin(np.hypot(*(rep.positions - b).T))])
    takers = []
    for k in range(10, 40):
        t = 0.1 * k
        far = Detection(t, [-8.0, -8.0], r + perturb * np.eye(2), label="chair")
        rep = tr.step([Detection(t, b + sd * rng.standard_normal(2), r, label="chair"), far], t)
        took_a = id_a in rep.ids and rep.by_id(id_a).last_seen == t
        takers.append("A" if took_a else "B" if rep.by_id(id_b).last_seen == t else "-")
    return "".join(takers)


@pytest.mark.parametrize("seed", range(3))
def test_gnn_weighs_each_track_by_its_own_innovation_covariance(seed: int) -> None:
    # The pair cost is d2 + ln|S|, the likelihood's -2 ln N(z; z_hat, S) up to a constant. With
    # d2 alone (what a scan of one shared R used) the coasting track A, whose S grows every scan,
    # had the smaller d2 and took B's detection in about a third of the scans; one far detection
    # with R + 1e-9 I switched the scan to the per-pair costs and gave every scan to B.
    shared, mixed = _occluded_neighbour(0.0, seed), _occluded_neighbour(1e-9, seed)
    assert shared == mixed == "B" * 30


def _duplicate_run(mode: str) -> tuple[Tracker, object]:
    tr = Tracker(repeated_stamp=mode)  # type: ignore[arg-type]
    det = Detection(5.0, [2.0, 0.5], 0.0025 * np.eye(2), class_probability=0.9)
    tr.step([det], 5.0)
    return tr, tr.step([det], 5.0)


def test_a_repeated_stamp_is_one_more_update_unless_told_otherwise() -> None:
    # "update": the duplicate is a second measurement: P = (1/R + 1/R0-ish)^-1 < R, age 2
    tr, rep = _duplicate_run("update")
    rep_all = tr.report(include_tentative=True)
    assert rep_all.age[0] == 2 and rep_all.covs[0][0, 0] < 0.0025
    # "skip": dropped unread, the first scan's state is kept: P_xx = R = 0.0025 after one birth
    tr, rep = _duplicate_run("skip")
    rep_all = tr.report(include_tentative=True)
    assert tr.n_repeated == 1 and rep_all.age[0] == 1
    assert rep_all.covs[0][0, 0] == pytest.approx(0.0025, rel=1e-12)
    with pytest.raises(TimeOrderError, match="repeats the previous scan's stamp"):
        _duplicate_run("raise")
    with pytest.raises(ValidationError, match="repeated_stamp"):
        Tracker(repeated_stamp="drop")  # type: ignore[arg-type]


def test_a_tracker_with_a_heading_filter_pickles() -> None:
    # HeadingModel's transition kept an lru_cache closure: PicklingError for Tracker()
    tr = Tracker()
    for k in range(4):
        tr.step([Detection(0.1 * k, [2.0, 0.1 * k], 0.0025 * np.eye(2))], 0.1 * k)
    back = pickle.loads(pickle.dumps(tr))
    a = tr.step([Detection(0.4, [2.0, 0.4], 0.0025 * np.eye(2))], 0.4)
    b = back.step([Detection(0.4, [2.0, 0.4], 0.0025 * np.eye(2))], 0.4)
    np.testing.assert_array_equal(a.means, b.means)
    np.testing.assert_array_equal(np.stack(a.heading_probs), np.stack(b.heading_probs))


def test_skip_checks_the_repeated_scan_before_dropping_it() -> None:
    tr, _ = _duplicate_run("skip")
    with pytest.raises(ValidationError):
        tr.step(["not a detection"], 5.0)  # type: ignore[list-item]
    with pytest.raises(Exception, match="positions"):
        tr.step_arrays([[1.0, 2.0, 3.0]], 5.0, 0.0025 * np.eye(2))
    assert tr.n_repeated == 1


def test_a_tracker_pickled_before_the_option_reads_as_update() -> None:
    tr = Tracker()
    state = tr.__dict__.copy()
    del state["repeated_stamp"], state["n_repeated"]
    old = Tracker.__new__(Tracker)
    old.__dict__.update(state)
    assert old.repeated_stamp == "update" and old.n_repeated == 0


def test_step_arrays_per_class_at_one_stamp_observes_only_its_class() -> None:
    # A wheelchair and a person, each from its own detector, fed as one step_arrays call per
    # class at each stamp. Each call stepped every class, so the other class's tracks missed:
    # after 6 scans the person track was still tentative (3 of 4 needs 3 hits in 4 "scans").
    r = 0.0025 * np.eye(2)
    tr = Tracker([ObjectClass.wheelchair(), ObjectClass.person()], include_tentative=True)
    for k in range(6):
        t = 0.1 * k
        tr.step_arrays([[2.0, 0.0]], t, r, label="wheelchair")
        rep = tr.step_arrays([[0.0, 3.0]], t, r, label="person")
    assert sorted((tk.label, tk.status.value, tk.hits, tk.misses) for tk in rep) == [
        ("person", "confirmed", 6, 0), ("wheelchair", "confirmed", 6, 0)]
    # and the same tracks as one step() of both classes per stamp
    from estimation.tracking import Detection

    both = Tracker([ObjectClass.wheelchair(), ObjectClass.person()], include_tentative=True)
    for k in range(6):
        t = 0.1 * k
        ref = both.step([Detection(t, [2.0, 0.0], r, label="wheelchair"),
                         Detection(t, [0.0, 3.0], r, label="person")], t)
    np.testing.assert_allclose(np.sort(rep.positions, axis=0), np.sort(ref.positions, axis=0), atol=1e-12)
    np.testing.assert_allclose(np.sort(rep.covs.reshape(2, -1), axis=0), np.sort(ref.covs.reshape(2, -1), axis=0),
                               atol=1e-12)
    # a label no class tracks observes nothing: every track predicted, none missed
    before = tr.report(include_tentative=True)
    after = tr.step_arrays([[1.0, 1.0]], 0.7, r, label="bin")
    assert tr.n_ignored == 1 and list(after.misses) == list(before.misses)
