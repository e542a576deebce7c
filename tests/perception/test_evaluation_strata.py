"""Stratified detection scores: TPR at a precision, the 0.97 threshold, range / size strata, the paper table."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from sklearn.metrics import precision_recall_curve

from estimation.errors import ShapeError
from perception.classifiers.evaluation import (
    PAPER_STRATA,
    Evaluation,
    Stratum,
    precision_threshold,
    stratum_rates,
    tpr_at_precision,
)
from perception.classifiers.paper_tables import strata_tables
from perception.classifiers.train import orientation_rows


def test_precision_threshold_and_tpr_by_hand() -> None:
    # Scores sorted high to low with truth: 0.9 T, 0.8 T, 0.7 F, 0.6 T, 0.5 T, 0.4 F, 0.3 T (5 positives).
    y = np.array([1, 1, 0, 1, 1, 0, 1], dtype=bool)
    s = np.array([0.9, 0.8, 0.7, 0.6, 0.5, 0.4, 0.3])
    # Precision of "score >= t": t=0.9 1/1, 0.8 2/2, 0.7 2/3, 0.6 3/4, 0.5 4/5, 0.4 4/6, 0.3 5/7.
    # Reaching 0.8: lowest such t is 0.5 (4/5 = 0.8), TPR 4/5.
    assert precision_threshold(y, s, 0.8) == 0.5
    assert tpr_at_precision(y, s, 0.8) == pytest.approx(4 / 5)
    # Reaching 0.97: only t = 0.9 and 0.8 (precision 1), TPR 2/5.
    assert precision_threshold(y, s, 0.97) == 0.8
    assert tpr_at_precision(y, s, 0.97) == pytest.approx(2 / 5)


def test_tied_scores_are_cut_together() -> None:
    # Three clusters at 0.5 (one negative) cannot be split: "score >= 0.5" takes all three,
    # precision (1 + 2) / 4 = 0.75 < 0.97, so only t = 0.9 (precision 1, TPR 1/3) qualifies.
    y = np.array([1, 1, 1, 0])
    s = np.array([0.9, 0.5, 0.5, 0.5])
    assert precision_threshold(y, s, 0.97) == 0.9
    assert tpr_at_precision(y, s, 0.97) == pytest.approx(1 / 3)


def test_no_threshold_reaches_the_precision_and_no_positives() -> None:
    # The top score is a negative and the rest cannot recover 0.97: precision 0, 1/2, 2/3.
    y, s = np.array([0, 1, 1], dtype=bool), np.array([0.9, 0.5, 0.4])
    assert precision_threshold(y, s, 0.97) is None
    assert tpr_at_precision(y, s, 0.97) == 0.0
    assert precision_threshold([False, False], [0.1, 0.2]) is None
    assert np.isnan(tpr_at_precision([False, False], [0.1, 0.2]))


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.booleans(), st.integers(0, 20)), min_size=1, max_size=40),
       st.sampled_from([0.5, 0.8, 0.97]))
def test_tpr_at_precision_matches_sklearns_curve(rows: list[tuple[bool, int]], p_min: float) -> None:
    # Oracle: scikit-learn's precision-recall curve, best recall among points with precision >= p_min.
    y = np.array([r[0] for r in rows])
    s = np.array([r[1] for r in rows], dtype=float) / 20
    if not y.any():
        assert np.isnan(tpr_at_precision(y, s, p_min))
        return
    prec, rec, _ = precision_recall_curve(y, s)
    ok = (prec[:-1] >= p_min) & (rec[:-1] > 0)  # the last point (recall 0) is no threshold
    assert tpr_at_precision(y, s, p_min) == pytest.approx(rec[:-1][ok].max() if ok.any() else 0.0)


def test_stratum_mask_bounds() -> None:
    # Range [2, 4) m and 8+ points: 4.0 m is out (upper bound exclusive), 2.0 m in, 7 points out.
    st_ = Stratum("x", 2.0, 4.0, min_points=8)
    m = st_.mask([1.9, 2.0, 3.9, 4.0, 3.0], [10, 8, 20, 30, 7])
    np.testing.assert_array_equal(m, [False, True, True, False, False])
    assert [s.name for s in PAPER_STRATA][:2] == ["all clusters", "within 4 m (paper's condition)"]
    with pytest.raises(ShapeError, match="n_points"):
        st_.mask([1.0, 2.0], [3])


def test_stratum_rates_restrict_positives_and_negatives() -> None:
    # Six clusters; the stratum "within 4 m" keeps the first four.
    # truth     T    T    F    F    T    F
    # accepted  T    F    T    F    T    T
    # range     1    3    2    3.5  5    6
    pos = np.array([1, 1, 0, 0, 1, 0], dtype=bool)
    acc = np.array([1, 0, 1, 0, 1, 1], dtype=bool)
    score = np.array([0.9, 0.3, 0.6, 0.1, 0.8, 0.7])
    rng = np.array([1.0, 3.0, 2.0, 3.5, 5.0, 6.0])
    n = np.full(6, 10)
    # Orientation: three chairs at 1, 3, 5 m, correct / wrong / correct.
    ok, orng = np.array([True, False, True]), np.array([1.0, 3.0, 5.0])
    r = stratum_rates(Stratum("w4", 0.0, 4.0), pos, acc, score, rng, n, ok, orng, np.full(3, 10))
    # Within 4 m: positives 1, 2 -> TP 1 of 2, TPR 1/2; accepted 1, 3 -> precision 1/2.
    assert (r.n, r.n_positive, r.n_oriented) == (4, 2, 2)
    assert r.tpr == pytest.approx(0.5) and r.precision == pytest.approx(0.5)
    # Curve: scores 0.9 T, 0.6 F, 0.3 T, 0.1 F -> only t = 0.9 reaches 0.97: TPR 1/2.
    assert r.tpr_at_precision == pytest.approx(0.5)
    # Orientation within 4 m: 1 of 2 right; combined 0.5 x 0.5.
    assert r.orientation == pytest.approx(0.5) and r.combined == pytest.approx(0.25)
    full = stratum_rates(Stratum("all"), pos, acc, score, rng, n, ok, orng, np.full(3, 10))
    # All: TP 2 of 3 positives, 2 of 4 accepted.
    assert full.tpr == pytest.approx(2 / 3) and full.precision == pytest.approx(0.5)
    empty = stratum_rates(Stratum("far", 10.0), pos, acc, score, rng, n, ok, orng, np.full(3, 10))
    assert empty.n == 0 and np.isnan(empty.tpr) and np.isnan(empty.precision) and np.isnan(empty.orientation)


def test_stratum_rates_reject_mismatched_shapes() -> None:
    a = np.ones(3, dtype=bool)
    with pytest.raises(ShapeError, match="score"):
        stratum_rates(Stratum("a"), a, a, np.ones(2), np.ones(3), np.ones(3), a, np.ones(3), np.ones(3))
    with pytest.raises(ShapeError, match="accepted"):
        stratum_rates(Stratum("a"), a, a[:2], np.ones(3), np.ones(3), np.ones(3), a, np.ones(3), np.ones(3))
    with pytest.raises(ShapeError, match="ranges"):
        stratum_rates(Stratum("a"), a, a, np.ones(3), np.ones(2), np.ones(2), a, np.ones(3), np.ones(3))
    with pytest.raises(ShapeError, match="orient_ranges"):
        stratum_rates(Stratum("a"), a, a, np.ones(3), np.ones(3), np.ones(3), a, np.ones(2), np.ones(2))


class _Ds:
    """The four columns strata_tables reads from a ClusterDataset."""

    def __init__(self) -> None:
        self.labels = np.array(["wheelchair", "other", "wheelchair", "other", "wheelchair", "other"])
        self.orient6 = np.array([0, -1, 1, -1, 2, -1])
        self.ranges = np.array([1.0, 1.5, 3.0, 3.5, 5.0, 7.0])
        self.n_points = np.array([10, 10, 5, 10, 10, 4])


def test_strata_tables_by_hand() -> None:
    ds = _Ds()
    cls = np.array(["other", "wheelchair"])
    # Detection: test rows 0, 1 (calibrated chair, other; raw 0.8, 0.2); validation rows 2-5, raw 0.9 0.6 0.4 0.1.
    det = Evaluation(cls, np.zeros(4), 1.0,
                     np.array([[0.1, 0.9], [0.4, 0.6], [0.6, 0.4], [0.9, 0.1]]),
                     cls[[1, 0, 1, 0]], cls[[1, 0]], np.array([[0.2, 0.8], [0.7, 0.3]]),
                     np.array([[0.2, 0.8], [0.8, 0.2]]), np.array([2, 3, 4, 5]), np.array([0, 1]), 0.0, 0.0)
    # Orientation over the three chairs (dataset rows 0, 2, 4): test = chair 0 (right),
    # validation = chairs 1, 2 (right, wrong).
    lab = np.array(["front", "right45", "right"])
    ori = Evaluation(lab, np.zeros(4), 1.0, np.array([[0, 1, 0], [1, 0, 0]], dtype=float), lab[[1, 2]],
                     lab[[0]], np.array([[1.0, 0, 0]]), np.array([[1.0, 0, 0]]), np.array([1, 2]),
                     np.array([0]), 0.0, 0.0)
    t = strata_tables(ds, det, ori, (Stratum("all"), Stratum("within 4 m", 0.0, 4.0)))
    # Test, all: 1 chair accepted of 1, nothing else accepted -> TPR 100 %, precision 1; the
    # validation threshold for 0.97 on rows 2-5 (0.9 T, 0.6 F, 0.4 T, 0.1 F) is 0.9, and the test
    # raw 0.8 < 0.9 rejects the chair: TPR 0 %, no acceptance -> precision "-".
    # The curve columns (0.97 and the paper's 0.94): the single test chair tops the ranking, 100 %.
    assert t["test"][2] == ("| all | 2 | 1 | 100.00% | 1.000 | 100.00% | 100.00% | 0.00% / - | 1 | 100.00% "
                            "| 100.00% |")
    # Validation, all: raw >= 0.5 accepts rows 2 (T), 3 (F): TPR 1/2, precision 1/2; curve 1/2;
    # orientation 1 of 2 (0.5); combined 0.25. Curve at 0.94: also only t = 0.9 (next cut 0.6 has 1/2).
    assert t["validation"][2] == "| all | 4 | 2 | 50.00% | 0.500 | 50.00% | 50.00% | 2 | 50.00% | 25.00% |"
    # Within 4 m on the validation folds: rows 2 (T, 3 m) and 3 (F, 3.5 m), both accepted;
    # chair 1 at 3 m is right.
    assert t["validation"][3] == ("| within 4 m | 2 | 1 | 100.00% | 0.500 | 100.00% | 100.00% | 1 | 100.00% "
                                  "| 100.00% |")


def test_orientation_rows_are_the_oriented_chairs() -> None:
    # Chairs at rows 0, 2, 4 all carry a six-class orientation; a chair without one (-1) is left out.
    ds = _Ds()
    np.testing.assert_array_equal(orientation_rows(ds), [0, 2, 4])
    ds.orient6 = np.array([0, -1, -1, -1, 2, -1])
    np.testing.assert_array_equal(orientation_rows(ds), [0, 4])


def test_nan_scores_are_refused() -> None:
    # A NaN score is above no threshold and below none: precision_threshold returned a NaN
    # threshold that reached nothing it claimed.
    from estimation.errors import NonFiniteError

    with pytest.raises(NonFiniteError, match="score"):
        precision_threshold([False, True], [0.9, np.nan], 0.5)
    with pytest.raises(NonFiniteError, match="score"):
        tpr_at_precision([False, True], [0.9, np.nan], 0.5)
    assert tpr_at_precision([False, True], [0.9, np.inf], 0.5) == 1.0  # +-inf still allowed

