"""Mirror test-time augmentation helpers of tools/detection_validation_sweep.py: class permutation and average."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from estimation.errors import UnknownLabelError, ValidationError
from estimation.orientation import SIX_CLASS

_TOOL = Path(__file__).resolve().parents[2] / "tools" / "detection_validation_sweep.py"
_spec = importlib.util.spec_from_file_location("detection_validation_sweep", _TOOL)
assert _spec is not None and _spec.loader is not None
sweep = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(sweep)

# Mirroring sends alpha -> -alpha. By hand, with the SIX_CLASS centres
# front 0, right45 45, right 90, back 180, left45 -45, left -90 (degrees):
#   front 0 -> -0 = 0 front;        back 180 -> -180 = 180 (wrapped) back;
#   right45 45 -> -45 left45;       left45 -45 -> 45 right45;
#   right 90 -> -90 left;           left -90 -> 90 right.
HAND_MIRROR = {"front": "front", "back": "back", "right45": "left45", "left45": "right45",
               "right": "left", "left": "right"}


def test_six_class_order_permutation_by_hand() -> None:
    # SIX_CLASS order (front, right45, right, back, left45, left) = indices 0..5, so
    # front->0, right45->left45 = 4, right->left = 5, back->3, left45->right45 = 1, left->right = 2.
    assert sweep.mirror_class_permutation(SIX_CLASS.labels).tolist() == [0, 4, 5, 3, 1, 2]


def test_sorted_order_permutation_by_hand() -> None:
    # A model's classes_ come sorted: back 0, front 1, left 2, left45 3, right 4, right45 5, so
    # back->0, front->1, left->right = 4, left45->right45 = 5, right->left = 2, right45->left45 = 3.
    assert sweep.mirror_class_permutation(sorted(SIX_CLASS.labels)).tolist() == [0, 1, 4, 5, 2, 3]


@given(st.permutations(list(SIX_CLASS.labels)))
def test_permutation_is_involution_mapping_to_mirrored_class(order: list[str]) -> None:
    perm = sweep.mirror_class_permutation(order)
    assert np.array_equal(perm[perm], np.arange(6))
    assert [order[j] for j in perm] == [HAND_MIRROR[n] for n in order]


@given(st.floats(-np.pi, np.pi, allow_nan=False))
def test_permutation_matches_classifying_mirrored_angles(alpha: float) -> None:
    # Not only the centres: any classified angle's mirror falls in the permuted class
    # (the bins are symmetric about 0, so c(-alpha) = m(c(alpha)) wherever c(alpha) exists).
    k = int(SIX_CLASS.classify(alpha))
    if k < 0:
        assert int(SIX_CLASS.classify(-alpha)) == -1
        return
    perm = sweep.mirror_class_permutation(SIX_CLASS.labels)
    assert int(SIX_CLASS.classify(sweep.mirror_alpha(np.array(alpha)))) == perm[k]


def test_tta_average_by_hand() -> None:
    # Columns in SIX_CLASS order, perm = [0, 4, 5, 3, 1, 2].
    # p      = (0.40, 0.30, 0.10, 0.10, 0.05, 0.05)
    # p_m    = (0.20, 0.10, 0.00, 0.10, 0.50, 0.10)   (mirror image: mostly left45)
    # p_m[perm] = (p_m0, p_m4, p_m5, p_m3, p_m1, p_m2) = (0.20, 0.50, 0.10, 0.10, 0.10, 0.00)
    # average   = (0.30, 0.40, 0.10, 0.10, 0.075, 0.025): right45 wins after TTA, front before.
    p = np.array([[0.40, 0.30, 0.10, 0.10, 0.05, 0.05]])
    pm = np.array([[0.20, 0.10, 0.00, 0.10, 0.50, 0.10]])
    out = sweep.mirror_tta(p, pm, sweep.mirror_class_permutation(SIX_CLASS.labels))
    np.testing.assert_allclose(out, [[0.30, 0.40, 0.10, 0.10, 0.075, 0.025]], atol=1e-15)
    assert int(np.argmax(p)) == 0 and int(np.argmax(out)) == 1


def test_labels_without_their_mirror_class_are_refused() -> None:
    with pytest.raises(ValidationError, match="labels"):
        sweep.mirror_class_permutation(["front", "right"])


def test_unknown_label_is_refused() -> None:
    with pytest.raises(UnknownLabelError, match="sideways"):
        sweep.mirror_class_permutation(["front", "sideways"])
