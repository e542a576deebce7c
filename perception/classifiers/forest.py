r"""Random forest detector with an exact, vectorised numpy evaluator.

scikit-learn's forest spends about 20 ms per ``predict_proba`` call on a
300-tree forest whatever the batch (thread start-up and one Python call per
tree). :class:`FlatForest` stores all trees in flat arrays and walks every
(sample, tree) pair one level per numpy step, so a scan's ten clusters cost a
few hundred microseconds and large batches a few microseconds per sample.

Exactness: scikit-learn casts inputs to float32 and tests
``x_f32 <= threshold_f64``. For a float32 ``x`` that test equals
``x <= t32`` where ``t32`` is the largest float32 not above the float64
threshold, so thresholds are stored as float32 with no change in any decision.
Leaf probabilities are the per-tree class fractions, averaged over trees in
float64 as scikit-learn does.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from estimation.errors import ModelFormatError, NonFiniteError, ShapeError, ValidationError
from perception.classifiers.base import ClassifierBase, _jsonable, check_X, check_y

__all__ = ["FlatForest", "RandomForestDetector"]


#: Largest number of (sample, tree) walks evaluated at once by :meth:`FlatForest.predict_proba` and
#: the boosted trees' decision values: a larger batch is cut into rows of this many walks.
CHUNK_WALKS = 1 << 16


def _f32_floor(t: NDArray[np.float64]) -> NDArray[np.float32]:
    """Largest float32 not above each float64 value."""
    f = t.astype(np.float32)
    over = f.astype(np.float64) > t
    f[over] = np.nextafter(f[over], np.float32(-np.inf))
    return f


class FlatForest:
    r"""A forest of binary decision trees in flat arrays, evaluated level by level.

    Node ``k`` tests ``X[:, feature[k]] <= threshold[k]`` and moves to
    ``left[k]`` if so, else to ``left[k] + 1``; a leaf points to itself with threshold
    :math:`+\infty`, so after ``depth`` steps every walk rests on its leaf. The
    forest probability is :math:`P(c \mid x) = \frac1T \sum_t v_{t,\ell_t(x),c}`
    with :math:`v` the leaf class fractions.

    Parameters
    ----------
    feature : ndarray of int32, shape (K,)
    threshold : ndarray of float32, shape (K,)
    left : ndarray of int32, shape (K,)
        Global index of the left child; the right child is ``left + 1``.
    leaf_row : ndarray of int32, shape (K,)
        Row of ``values`` for a leaf, -1 for an internal node.
    values : ndarray of float64, shape (L, C)
    roots : ndarray of int32, shape (T,)
    depth : int
        Largest root-to-leaf depth.

    Raises
    ------
    ShapeError
        Arrays of inconsistent shapes (the four node arrays of one length ``K``, ``values``
        2-D, ``roots`` 1-D and not empty).
    ValidationError
        Arrays that do not describe binary trees the walk can finish: a root, child, feature
        or leaf row out of range, a leaf that does not point to itself with threshold
        :math:`+\infty`, a NaN threshold, a node reached twice, a leaf deeper than ``depth``
        (the walk would stop on an internal node and read another leaf's values), or a ``depth``
        beyond the deepest leaf (every walk takes ``depth`` steps).
    """

    def __init__(
        self,
        feature: NDArray[np.int32],
        threshold: NDArray[np.float32],
        left: NDArray[np.int32],
        leaf_row: NDArray[np.int32],
        values: NDArray[np.float64],
        roots: NDArray[np.int32],
        depth: int,
    ) -> None:
        self.feature = np.ascontiguousarray(feature, dtype=np.int32)
        self.threshold = np.ascontiguousarray(threshold, dtype=np.float32)
        self.left = np.ascontiguousarray(left, dtype=np.int32)
        self.leaf_row = np.ascontiguousarray(leaf_row, dtype=np.int32)
        self.values = np.ascontiguousarray(values, dtype=np.float64)
        self.roots = np.ascontiguousarray(roots, dtype=np.int32)
        self.depth = int(depth)
        self._check_structure()
        # (K, 4) int32 rows (feature, left, threshold's float32 bits, padding): one gather per
        # level fetches all three from one cache line instead of three scattered reads, and
        # numpy's take copies 16-byte rows with a fixed-size move (twice as fast as 12 bytes).
        self._nodes = np.zeros((self.feature.size, 4), dtype=np.int32)
        self._nodes[:, 0] = self.feature
        self._nodes[:, 1] = self.left
        self._nodes[:, 2] = self.threshold.view(np.int32)
        # Columns a sample must have: the largest feature any node tests, plus one. Fewer
        # would make the walk read the next sample's features (no error, wrong leaves).
        self.min_features = int(self.feature.max()) + 1 if self.feature.size else 0

    def _check_structure(self) -> None:
        """Raise unless the arrays are binary trees whose walks all end on a leaf in ``depth`` steps.

        The walk itself checks nothing (``take`` with ``mode="clip"``, a leaf row of -1 reading
        the last row of ``values``): an inconsistent array gave wrong probabilities silently.
        Every node is visited at most once, so the check is O(K).
        """
        k = self.feature.size
        for name in ("feature", "threshold", "left", "leaf_row"):
            a = getattr(self, name)
            if a.ndim != 1 or a.size != k:
                raise ShapeError(f"{name}: expected shape ({k},) (one entry per node, as feature), got {a.shape}")
        if k == 0:
            raise ShapeError("feature: expected at least one node, got none")
        if self.values.ndim != 2 or self.values.shape[1] == 0:
            raise ShapeError(f"values: expected shape (L, C) with C >= 1, got {self.values.shape}")
        if self.roots.ndim != 1 or self.roots.size == 0:
            raise ShapeError(f"roots: expected shape (T,) with T >= 1 trees, got {self.roots.shape}")
        if self.depth < 0:
            raise ValidationError(f"depth: expected an int >= 0, got {self.depth}")
        if self.roots.min() < 0 or self.roots.max() >= k:
            raise ValidationError(f"roots: expected node indices in [0, {k}), got values in "
                                  f"[{self.roots.min()}, {self.roots.max()}]")
        # Whole-array tests (a boolean index of 4e5 nodes costs more than the comparisons).
        leaf = self.leaf_row >= 0
        if self.leaf_row.min() < -1 or self.leaf_row.max() >= self.values.shape[0]:
            raise ValidationError(f"leaf_row: expected -1 (internal node) or a row of values in "
                                  f"[0, {self.values.shape[0]}), got values in "
                                  f"[{self.leaf_row.min()}, {self.leaf_row.max()}]")
        if np.any(leaf & ((self.left != np.arange(k, dtype=np.int32)) | (self.threshold != np.inf))):
            raise ValidationError("left, threshold: expected every leaf to point to itself with threshold +inf")
        if np.any(~leaf & ((self.left < 0) | (self.left >= k - 1))):
            raise ValidationError(f"left: expected the children of internal nodes in [0, {k - 1}) "
                                  "(the right child is left + 1)")
        if np.any(~leaf & ((self.feature < 0) | np.isnan(self.threshold))):
            raise ValidationError("feature, threshold: expected feature indices >= 0 and thresholds that are "
                                  "not NaN at internal nodes")
        front = self.roots.astype(np.int64)
        seen = front.size
        levels = 0  # depth of the deepest leaf, as far as walked
        for _ in range(self.depth):
            up = self.left[front[~leaf[front]]].astype(np.int64)
            if up.size == 0:
                break
            front = np.concatenate((up, up + 1))
            levels += 1
            seen += front.size
            if seen > k:
                raise ValidationError("left: expected trees, but a node is reached twice")
        if not leaf[front].all():
            raise ValidationError(f"depth: {self.depth} steps do not reach every leaf (the trees are deeper); "
                                  "a walk would stop on an internal node")
        if levels != self.depth:
            # Every walk takes ``depth`` steps: a file's depth of 10**9 made each prediction hang.
            raise ValidationError(f"depth: expected the depth of the deepest leaf, {levels}, got {self.depth} "
                                  "(every prediction walks depth steps)")

    @property
    def n_trees(self) -> int:
        """Number of trees ``T``."""
        return int(self.roots.size)

    @property
    def n_nodes(self) -> int:
        """Total number of nodes ``K``."""
        return int(self.feature.size)

    @classmethod
    def from_sklearn(cls, forest: Any) -> FlatForest:
        """Flatten a fitted ``sklearn`` forest (or list of ``DecisionTreeClassifier``).

        Nodes are renumbered breadth-first so that every right child directly
        follows its left child (``right = left + 1``), which saves one lookup per
        level during evaluation.

        Parameters
        ----------
        forest : sklearn.ensemble.RandomForestClassifier or sequence of DecisionTreeClassifier
            A fitted single-output forest (its ``estimators_`` are read) or the fitted
            trees themselves.

        Returns
        -------
        FlatForest
            The trees in flat arrays, thresholds rounded down to float32 and leaf
            values as class fractions (counts of older scikit-learn trees normalised).

        Raises
        ------
        ValidationError
            A multi-output forest or tree, a regression tree, or trees of different numbers of
            classes.
        """
        trees = getattr(forest, "estimators_", forest)
        if getattr(forest, "n_outputs_", 1) != 1:
            raise ValidationError(f"forest: expected a single-output classifier, got {forest.n_outputs_} outputs "
                                  "(only the first would be kept)")
        from sklearn.base import is_classifier

        n_classes = None
        for est in trees:
            if getattr(est, "n_outputs_", 1) != 1:
                raise ValidationError("forest: expected single-output trees (only the first output would be kept)")
            # A regression tree's leaf means were "normalised" to 1 (or 0 / 0 = NaN): probabilities of nothing.
            if not is_classifier(est):
                raise ValidationError(f"forest: expected classification trees, got {type(est).__name__}")
            c = int(est.tree_.value.shape[2])
            if n_classes is not None and c != n_classes:
                raise ValidationError(f"forest: expected trees of one set of classes, got {n_classes} and {c} classes")
            n_classes = c
        feats, thrs, lefts, rows, vals, roots = [], [], [], [], [], []
        offset = 0
        n_leaves = 0
        depth = 0
        for est in trees:
            t = est.tree_
            cl, cr = t.children_left, t.children_right
            k = t.node_count
            order = [0]
            for node in order:
                if cl[node] != -1:
                    order.extend((int(cl[node]), int(cr[node])))
            old = np.asarray(order)
            new_of = np.empty(k, dtype=np.int64)
            new_of[old] = np.arange(k)
            leaf = cl[old] == -1
            left = np.where(leaf, np.arange(k), new_of[np.where(leaf, 0, cl[old])]) + offset
            feats.append(np.where(leaf, 0, t.feature[old]).astype(np.int32))
            thr = _f32_floor(np.asarray(t.threshold[old], dtype=np.float64))
            thr[leaf] = np.inf
            thrs.append(thr)
            lefts.append(left.astype(np.int32))
            row = np.full(k, -1, dtype=np.int32)
            row[leaf] = n_leaves + np.arange(int(leaf.sum()))
            rows.append(row)
            v = np.asarray(t.value[old[leaf]][:, 0, :], dtype=np.float64)
            # scikit-learn >= 1.4 stores the class fractions, and its predict_proba returns them
            # as stored: dividing again by their sum (1 - 1e-16 for some) moved the last bit.
            # Counts (older trees) are normalised.
            total = v.sum(axis=1, keepdims=True)
            vals.append(v if np.allclose(total, 1.0, rtol=0, atol=1e-9) else v / total)
            roots.append(offset)
            offset += k
            n_leaves += int(leaf.sum())
            depth = max(depth, int(t.max_depth))
        return cls(
            np.concatenate(feats), np.concatenate(thrs), np.concatenate(lefts),
            np.concatenate(rows), np.concatenate(vals), np.asarray(roots, dtype=np.int32), depth,
        )

    def apply(self, X: ArrayLike) -> NDArray[np.int32]:
        """Leaf node reached in every tree, shape (N, T).

        Parameters
        ----------
        X : array_like, shape (N, F)
            Features, cast to C-contiguous float32.

        Returns
        -------
        ndarray of int32, shape (N, T)
            Global node index (into ``feature``, ``leaf_row``, ...) of the leaf that
            sample ``n`` reaches in tree ``t``.

        Raises
        ------
        ShapeError, NonFiniteError
            ``X`` is not 2-D, has fewer columns than the forest tests, or holds NaN or inf
            (a NaN would always go left, where scikit-learn sends it down its learned side).
        """
        x = self._input(X)
        n, f = x.shape
        if n * f >= 2**31 - 1:
            half = n // 2
            return np.vstack((self.apply(x[:half]), self.apply(x[half:])))
        t = self.roots.size
        # Compaction pays for itself only when the arrays are large; a scan's clusters
        # are cheaper walked to the full depth.
        if n * t > 4096:
            return self._apply_compacting(x)
        return np.ascontiguousarray(self._walk(x).reshape(t, n).T)

    def _walk(self, x: NDArray[np.float32]) -> NDArray[np.int32]:
        """Leaves of every (tree, sample) walk of C-contiguous float32 ``x`` (N, F), shape (T * N,).

        Walks are tree-major (walk ``k`` is tree ``k // N``, sample ``k % N``). Every walk takes
        ``depth`` steps (a leaf has threshold +inf and left = itself, so a finished walk stays
        put). One step is five numpy calls writing into buffers made once, with the three node
        fields read by one gather of node rows: the per-call cost, not the arithmetic, is what
        a scan's few clusters pay.
        """
        n, f = x.shape
        flat = x.ravel()
        t = self.roots.size
        idx = self.roots.repeat(n)
        base = np.empty(t * n, dtype=np.int32)
        base.reshape(t, n)[:] = np.arange(n, dtype=np.int32) * np.int32(f)
        g = np.empty((idx.size, 4), dtype=np.int32)
        feat, left, thr = g[:, 0], g[:, 1], g[:, 2].view(np.float32)
        at = np.empty_like(idx)
        v = np.empty(idx.size, dtype=np.float32)
        right = np.empty(idx.size, dtype=bool)
        nodes = self._nodes
        for _ in range(self.depth):
            nodes.take(idx, axis=0, out=g, mode="clip")
            np.add(base, feat, out=at)
            flat.take(at, out=v, mode="clip")
            np.greater(v, thr, out=right)
            np.add(left, right, out=idx)
        return idx

    def _apply_compacting(self, x: NDArray[np.float32]) -> NDArray[np.int32]:
        """:meth:`apply` for large batches: finished walks leave the working set every third step.

        The cost is then the total path length rather than (samples x trees x deepest leaf).
        """
        n, f = x.shape
        flat = x.ravel()
        t = self.roots.size
        out = np.tile(self.roots, n)
        base = np.repeat(np.arange(n, dtype=np.int32) * np.int32(f), t)
        pos = np.arange(n * t)
        idx = out.copy()
        nodes = self._nodes
        is_leaf = self.leaf_row >= 0
        for step in range(self.depth):
            g = nodes.take(idx, axis=0)
            idx = g[:, 1] + (flat[base + g[:, 0]] > g[:, 2].view(np.float32))
            if step % 3 == 2:
                done = is_leaf[idx]
                if done.any():
                    out[pos[done]] = idx[done]
                    keep = ~done
                    idx, base, pos = idx[keep], base[keep], pos[keep]
                    if idx.size == 0:
                        break
        out[pos] = idx
        return out.reshape(n, t)

    def _input(self, X: ArrayLike) -> NDArray[np.float32]:
        """``X`` as C-contiguous float32 (N, F), checked finite (as the forest needs it)."""
        x = np.ascontiguousarray(X, dtype=np.float32)
        if x.ndim != 2:
            raise ShapeError(f"X: expected a 2-D array (n_samples, n_features), got shape {x.shape}")
        if x.shape[1] < self.min_features:
            raise ShapeError(
                f"X: expected at least {self.min_features} feature columns (the forest tests column "
                f"{self.min_features - 1}), got shape {x.shape}"
            )
        if not np.isfinite(x).all():
            raise NonFiniteError("X: expected finite features (NaN or inf would walk the trees wrongly)")
        return x

    def leaf_values(self, X: ArrayLike) -> NDArray[np.float64]:
        r"""The value row of the leaf each sample reaches in each tree, shape (T, N, C), tree-major.

        Parameters
        ----------
        X : array_like, shape (N, F)
            Features, cast to C-contiguous float32.

        Returns
        -------
        ndarray of float64, shape (T, N, C)
            :math:`v_{t,\ell_t(x_n),c}`: the class fractions of the leaf that sample ``n``
            reaches in tree ``t``.

        Raises
        ------
        ShapeError, NonFiniteError
            ``X`` is not 2-D or holds NaN or inf.
        """
        return self._leaf_values(self._input(X))

    def _leaf_values(self, x: NDArray[np.float32]) -> NDArray[np.float64]:
        """:meth:`leaf_values` of ``x`` already checked by :meth:`_input`."""
        n, f = x.shape
        t = self.roots.size
        # Leaves tree-major, shape (T * N,).
        leaves = (self.apply(x).T.ravel() if n * f >= 2**31 - 1 or n * t > 4096 else self._walk(x))
        c = self.values.shape[1]
        return np.asarray(self.values.take(self.leaf_row.take(leaves), axis=0).reshape(t, n, c))

    def predict_proba(self, X: ArrayLike) -> NDArray[np.float64]:
        r"""Mean leaf class fractions, shape (N, C).

        Parameters
        ----------
        X : array_like, shape (N, F)
            Features, cast to C-contiguous float32.

        Returns
        -------
        ndarray of float64, shape (N, C)
            :math:`P(c \mid x) = \frac1T \sum_t v_{t,\ell_t(x),c}`, the trees added in order.

        Raises
        ------
        ShapeError, NonFiniteError
            ``X`` is not 2-D or holds NaN or inf.
        """
        return self.by_row_chunks(self._mean_leaf_values, self._input(X))

    def _mean_leaf_values(self, x: NDArray[np.float32]) -> NDArray[np.float64]:
        v = self._leaf_values(x)
        # ``mean(axis=1)`` of the (N, T, C) fractions adds the trees one after the other, and so
        # does this sum over the leading axis of (T, N, C): the same floats, with long inner
        # loops instead of one of length C per (sample, tree) (about 7x faster at 13 x 100).
        return np.asarray(np.add.reduce(v, axis=0) / v.shape[0])

    def by_row_chunks(
        self, fn: Callable[[NDArray[np.float32]], NDArray[np.float64]], x: NDArray[np.float32]
    ) -> NDArray[np.float64]:
        """``fn(x)``, evaluated on consecutive row blocks of at most :data:`CHUNK_WALKS` (sample,
        tree) walks each (one row at least) and stacked.

        A batch's walks and leaf values are arrays of N x T entries: walked whole, 2e5 samples of
        a 100-tree forest held 1.2 GB and took 28 times scikit-learn's time (review round ten);
        in chunks of 65536 walks they stay in cache. ``fn`` must treat rows independently (each
        sample's sum over the trees is the same in any chunk), so the results are the same
        floats. A scan's clusters fit one block: ``fn(x)`` itself, without copies.

        Parameters
        ----------
        fn : callable
            Rows ``(n, F)`` to results ``(n, ...)``.
        x : ndarray of float32, shape (N, F)
            Checked rows.

        Returns
        -------
        ndarray, shape (N, ...)
        """
        step = max(1, CHUNK_WALKS // max(self.n_trees, 1))
        if x.shape[0] <= step:
            return fn(x)
        return np.concatenate([fn(x[s:s + step]) for s in range(0, x.shape[0], step)])

    def arrays(self) -> dict[str, NDArray[Any]]:
        """The flat arrays by name (for saving).

        Returns
        -------
        dict of str to ndarray
            ``feature``, ``threshold``, ``left``, ``leaf_row`` (each shape (K,)),
            ``values`` (L, C) and ``roots`` (T,); the arrays themselves, not copies.
        """
        return {
            "feature": self.feature, "threshold": self.threshold, "left": self.left,
            "leaf_row": self.leaf_row, "values": self.values,
            "roots": self.roots,
        }


class RandomForestDetector(ClassifierBase):
    """Random forest classifier (paper, Table I: 300 trees, no depth limit).

    Trained by :class:`sklearn.ensemble.RandomForestClassifier`, then flattened
    into a :class:`FlatForest` (``forest_``), which does all prediction.

    Parameters
    ----------
    n_estimators : int
        Number of trees (paper: 300).
    max_depth : int or None
        Depth limit (paper: none).
    min_samples_leaf : int
        Smallest leaf; larger values give a smaller forest to ship.
    max_features : str, int or float
        Features tried per split (scikit-learn's meaning).
    class_weight : None, "balanced", "balanced_subsample" or dict
        scikit-learn's meaning; a dict maps each label to its weight (saved as
        ``[label, weight]`` pairs, since JSON keys are text and an int label would come back
        as a string the loaded model could not be refitted with).
    random_state : int or None
    n_jobs : int or None
        Threads used for training only.
    """

    kind = "random_forest"

    def __init__(
        self,
        n_estimators: int = 300,
        max_depth: int | None = None,
        min_samples_leaf: int = 1,
        max_features: str | int | float = "sqrt",
        class_weight: str | dict[Any, float] | None = None,
        random_state: int | None = None,
        n_jobs: int | None = None,
    ) -> None:
        self.n_estimators = n_estimators
        self.max_depth = max_depth
        self.min_samples_leaf = min_samples_leaf
        self.max_features = max_features
        self.class_weight = class_weight
        self.random_state = random_state
        self.n_jobs = n_jobs

    def fit(self, X: Any, y: ArrayLike) -> RandomForestDetector:
        """Grow the forest on ``X`` (N, F) (dense or sparse) and ``y`` (N,).

        Parameters
        ----------
        X : array_like or scipy.sparse matrix, shape (N, F)
            Training features, one row per sample.
        y : array_like, shape (N,)
            Class labels, at least two classes.

        Returns
        -------
        RandomForestDetector
            ``self``, with the flattened forest in ``forest_``.
        """
        from sklearn.ensemble import RandomForestClassifier

        x = check_X(X)
        yy = check_y(y, x.shape[0])
        rf = RandomForestClassifier(
            n_estimators=self.n_estimators, max_depth=self.max_depth,
            min_samples_leaf=self.min_samples_leaf, max_features=self.max_features,
            class_weight=self.class_weight, random_state=self.random_state, n_jobs=self.n_jobs,
        ).fit(x, yy)
        self.classes_ = rf.classes_
        self.n_features_in_ = int(x.shape[1])
        self.forest_ = FlatForest.from_sklearn(rf)
        return self

    def predict_proba(self, X: Any) -> NDArray[np.float64]:
        """Forest class probabilities, shape (N, C).

        Parameters
        ----------
        X : array_like or scipy.sparse matrix, shape (N, F)
            Features, with the ``F = n_features_in_`` columns seen in ``fit``.

        Returns
        -------
        ndarray of float64, shape (N, C)
            :meth:`FlatForest.predict_proba` of ``forest_``, columns in ``classes_`` order.
        """
        x = self._dense_input(X)
        return self.forest_.predict_proba(x)

    def get_state(self) -> tuple[dict[str, Any], dict[str, NDArray[Any]]]:
        """Parameters and the flat forest arrays.

        Returns
        -------
        params : dict of str to object
            Hyper-parameters, classes, feature count and the forest ``depth``.
        arrays : dict of str to ndarray
            :meth:`FlatForest.arrays` of ``forest_``.
        """
        self._check_fitted()
        params = self._base_state()
        if isinstance(self.class_weight, dict):
            params["hyper"]["class_weight"] = [[_jsonable(k), _jsonable(w)] for k, w in self.class_weight.items()]
        params["depth"] = self.forest_.depth
        return params, self.forest_.arrays()

    @classmethod
    def from_state(
        cls, params: dict[str, Any], arrays: dict[str, NDArray[Any]]
    ) -> RandomForestDetector:
        """Rebuild from :meth:`get_state`.

        Parameters
        ----------
        params : dict of str to object
            JSON-able parameters from :meth:`get_state`.
        arrays : dict of str to ndarray
            Flat forest arrays from :meth:`get_state`.

        Returns
        -------
        RandomForestDetector
            A fitted detector.

        Raises
        ------
        ModelFormatError
            Leaf values with another number of columns than ``classes``, trees testing a
            column beyond ``n_features_in``, or a ``class_weight`` list that is not
            ``[label, weight]`` pairs.
        ValidationError
            Tree arrays that :class:`FlatForest` refuses (the file loader reports it as a
            ``ModelFormatError`` naming ``params``).
        """
        hyper = dict(params["hyper"])
        weights = hyper.get("class_weight")
        if isinstance(weights, list):  # a dict saved as [label, weight] pairs (get_state)
            if not all(isinstance(pair, list) and len(pair) == 2 for pair in weights):
                raise ModelFormatError(f"class_weight: expected [label, weight] pairs, got {weights!r}")
            hyper["class_weight"] = {label: w for label, w in weights}
        model = cls(**hyper)
        model._restore_base(params)
        model.forest_ = FlatForest(
            arrays["feature"], arrays["threshold"], arrays["left"],
            arrays["leaf_row"], arrays["values"], arrays["roots"], int(params["depth"]),
        )
        model._check_restored_outputs(model.forest_.values.shape[1], "the forest's leaf values")
        _check_restored_columns(model.forest_, model.n_features_in_)
        return model


def _check_restored_columns(forest: FlatForest, n_features: int) -> None:
    """Raise unless the trees of a file test only columns below its ``n_features_in``.

    Raises
    ------
    ModelFormatError
        A node tests column ``n_features`` or beyond: every prediction would fail (or, with more
        columns, read a column the model was not trained on).
    """
    if forest.min_features > n_features:
        raise ModelFormatError(f"feature: the trees test column {forest.min_features - 1}, but the model "
                               f"reads n_features_in = {n_features} columns")
