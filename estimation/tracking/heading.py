r"""Per-track heading belief: a discrete Bayes filter over world-heading bins.

The heading :math:`\psi` of a track lives on ``B`` bins centred on
:math:`\psi_b = 2\pi b / B` (world frame). Each scan:

* **predict** with a wrapped-Gaussian turning kernel whose width grows with the
  time step, :math:`\delta\psi \sim \mathcal N(0, \sigma^2 \Delta t)`
  (:class:`estimation.discrete.GaussianTurnTransition`);
* **update** with the orientation classifier. The classifier reports a relative
  orientation class :math:`z` (see :mod:`estimation.orientation`:
  :math:`\alpha = \operatorname{wrap}(\psi - \beta)`, :math:`\beta` the bearing from
  the chair to the sensor). With its confusion matrix measured on validation
  data, :math:`M_{zk} = P(z \mid k)`, and the class :math:`k(\alpha)` whose centre
  is nearest to :math:`\alpha`, the likelihood of heading bin ``b`` is

  .. math:: L_b = \sum_z q_z\, M_{z,\,k(\psi_b - \beta)},

  where :math:`q` is the classifier's probability vector (one-hot for a hard
  decision, which gives :math:`L_b = M_{z,k(\psi_b-\beta)}`). A floor
  :math:`\epsilon` keeps an outlier from zeroing the belief:
  :math:`L \leftarrow (1-\epsilon) L / \max L + \epsilon`;
* **update** with the velocity direction :math:`\theta_v = \operatorname{atan2}(v_y, v_x)`
  while the track moves faster than ``min_speed`` (wheelchairs drive forwards):
  a von Mises likelihood :math:`L_b \propto \exp(\kappa \cos(\psi_b - \theta_v))` with
  :math:`\kappa = \min(\kappa_{\max}, |v|^2 / \sigma^2_\perp)`, :math:`\sigma^2_\perp` the
  velocity variance across the direction of motion. The cap :math:`\kappa_{\max}`
  stands in for the correlation of successive filtered velocities.

The six-class scheme has no class for the back-45 orientations: those headings
take the class of the nearest centre (ties go to the first class in the scheme's
order), so the likelihood there is whatever the classifier does with such views.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from estimation._validation import (
    as_finite_array,
    check_int,
    check_symmetric_psd,
    is_finite_real,
    real_scalar,
    unwrap_0d,
)
from estimation.discrete import BatchDiscreteBayesFilter, ConfusionMatrixModel
from estimation.discrete.transition import GaussianTurnTransition
from estimation.errors import NegativeProbabilityError, ShapeError, ValidationError
from estimation.orientation import SIX_CLASS, OrientationScheme, wrap_angle
from estimation.orientation import scheme as orientation_scheme_named

__all__ = ["HeadingModel", "neighbour_confusion"]

Array = NDArray[np.float64]


def neighbour_confusion(scheme: OrientationScheme, accuracy: float) -> Array:
    r"""A confusion matrix that puts its errors on the angularly adjacent classes.

    Row ``k`` (truth) has ``accuracy`` on the diagonal and :math:`1 - \text{accuracy}`
    split equally over the classes whose centres are nearest to class ``k``'s,
    which is how orientation classifiers err (front vs. front-45...). A stand-in
    until a classifier's measured matrix is given.

    Parameters
    ----------
    scheme : OrientationScheme
        The ``C`` classes; adjacency is by the angular gap between their centres (classes
        tied for the nearest gap share the errors).
    accuracy : float
        Diagonal probability, in (0, 1].

    Returns
    -------
    ndarray, shape (C, C)
        Rows are the truth and sum to one.

    Raises
    ------
    ValidationError
        If ``accuracy`` is not in (0, 1].
    """
    if not 0.0 < accuracy <= 1.0:
        raise ValidationError(f"accuracy: expected a value in (0, 1], got {accuracy}")
    c = scheme.centres
    gap = np.abs(wrap_angle(c[:, None] - c[None, :]))
    np.fill_diagonal(gap, np.inf)
    near = np.isclose(gap, gap.min(axis=1, keepdims=True))
    m = np.where(near, (1.0 - accuracy) / near.sum(axis=1, keepdims=True), 0.0)
    np.fill_diagonal(m, accuracy)
    return m


def _refuse_transposed_rates(arr: Array) -> None:
    """Rates whose columns sum to one and whose rows do not are P(reported | true) laid out with
    the true class along the columns (``confusion_table``'s ``P_pred_given_true``,
    ``LaserDetector.orientation_confusion``): read by rows they swap truth and report (tracked
    accuracy 1.00 -> 0.80-0.90 on simulated parked chairs), so they are refused, not normalised."""
    if arr.shape[0] != arr.shape[1] or arr.size == 0 or arr.max() > 1.0 or np.all(arr == np.round(arr)):
        return  # counts (0 / 1 counts too), or not square
    cols, rows = np.abs(arr.sum(axis=0) - 1.0), np.abs(arr.sum(axis=1) - 1.0)
    if cols.max() <= 1e-6 and rows.max() > 1e-6:
        raise ValidationError(
            "confusion: expected rows = true class (each row of rates summing to 1); its columns sum to 1 "
            "and its rows do not, as P(reported | true) with the true class along the columns "
            "(confusion_table's P_pred_given_true, LaserDetector.orientation_confusion): pass its transpose")


@dataclass(frozen=True, eq=False)
class HeadingModel:
    r"""Models of the heading filter (one per object class).

    Parameters
    ----------
    n_bins : int
        Number of world-heading bins ``B`` (36 or 72 are typical). The turning kernel keeps up
        to 128 dense ``B x B`` matrices, one per ``dt`` seen: about 0.5 GB at ``B = 720`` with
        a jittering scan period, so keep ``B`` in the hundreds at most.
    turn_std : float
        Heading random-walk :math:`\sigma` in rad/sqrt(s).
    scheme : OrientationScheme or str
        Classes the classifier reports (or the name of a scheme, e.g. ``"six"``).
    confusion : ConfusionMatrixModel or array_like (T, C), optional
        The classifier's confusion on validation data (rows = truth, the ``T`` classes of
        ``truth_scheme``; columns = the ``C`` reported classes; counts or rates). Default:
        :func:`neighbour_confusion` at 87.6% (the paper's). Square rates whose columns sum to
        one and rows do not are refused as transposed (``confusion_table``'s
        ``P_pred_given_true`` and ``LaserDetector.orientation_confusion`` put the truth along
        the columns: pass ``.T``).
    truth_scheme : OrientationScheme or str, optional
        The classes the confusion's rows are measured over, when they are not the reported
        ones: a six-class classifier measured on eight-class truth (``"eight"``) says what it
        reports for the back-45 views the six classes leave out, and every heading bin takes
        the row of its nearest true class. Default ``scheme`` (a square confusion): a bin
        between two reported classes then takes the nearer one's row.
    likelihood_floor : float
        :math:`\epsilon` in [0, 1). 0 is for hand-worked examples: in a :class:`Tracker` a
        reading that the belief rules out (one misclassification after a few certain ones)
        then has zero evidence, and the scan raises ``ZeroEvidenceError`` (the tracker is left
        as it was before the scan).
    min_speed : float
        Speed (m/s) above which the velocity direction is used.
    max_kappa : float
        Cap :math:`\kappa_{\max}` of the velocity evidence.
    """

    n_bins: int = 72
    turn_std: float = 0.3
    scheme: OrientationScheme = SIX_CLASS
    confusion: ConfusionMatrixModel | ArrayLike | None = None
    likelihood_floor: float = 0.02
    min_speed: float = 0.3
    max_kappa: float = 2.0
    truth_scheme: OrientationScheme | None = None
    _m: Array = field(init=False, repr=False)
    _turn: GaussianTurnTransition = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if isinstance(self.scheme, str):  # a scheme's name, as Detection takes it
            object.__setattr__(self, "scheme", orientation_scheme_named(self.scheme))
        elif not isinstance(self.scheme, OrientationScheme):
            raise ValidationError(f"scheme: expected an OrientationScheme or its name, got {self.scheme!r}")
        for name in ("turn_std", "min_speed", "max_kappa"):
            v = unwrap_0d(getattr(self, name))
            if not (is_finite_real(v) and v >= 0):  # type: ignore[operator]
                raise ValidationError(f"{name}: expected a finite value >= 0, got {v!r}")
            object.__setattr__(self, name, v)
        object.__setattr__(self, "n_bins", check_int(self.n_bins, "n_bins", 4))  # 72.0 -> 72
        if not 0.0 <= real_scalar(self.likelihood_floor, "likelihood_floor") < 1.0:
            raise ValidationError(
                f"likelihood_floor: expected a value in [0, 1), got {self.likelihood_floor}"
            )
        truth = self.scheme if self.truth_scheme is None else self.truth_scheme
        if isinstance(truth, str):
            truth = orientation_scheme_named(truth)
        elif not isinstance(truth, OrientationScheme):
            raise ValidationError(f"truth_scheme: expected an OrientationScheme, its name or None, got {truth!r}")
        object.__setattr__(self, "truth_scheme", truth)
        conf = self.confusion
        if conf is None:
            if truth is not self.scheme and truth.name != self.scheme.name:
                raise ValidationError(f"confusion: required with truth_scheme {truth.name!r} (measured over it)")
            conf = neighbour_confusion(self.scheme, 0.876)
        if not isinstance(conf, ConfusionMatrixModel):
            arr = as_finite_array(conf, "confusion", (truth.n_classes, self.scheme.n_classes))
            _refuse_transposed_rates(arr)
            conf = ConfusionMatrixModel(arr, self.scheme.labels, truth.labels, alpha=0.0)
        elif tuple(conf.labels) != tuple(self.scheme.labels) or (
                conf.state_labels is not None and tuple(conf.state_labels) != tuple(truth.labels)):
            # the matrix is read by position: labels in another order would swap classes silently
            raise ValidationError(
                f"confusion: expected reported labels {list(self.scheme.labels)} and true labels "
                f"{list(truth.labels)} in that order, got {list(conf.labels)} and "
                f"{None if conf.state_labels is None else list(conf.state_labels)}"
            )
        m = np.asarray(conf.matrix, dtype=float)  # (Z, K): P(z | true k)
        if m.shape != (self.scheme.n_classes, truth.n_classes):
            raise ShapeError(
                f"confusion: expected a model of {truth.n_classes} true x {self.scheme.n_classes} reported "
                f"classes (truth {truth.name!r}, scheme {self.scheme.name!r}), got {m.shape[::-1]}"
            )
        object.__setattr__(self, "confusion", conf)
        object.__setattr__(self, "_m", m)
        object.__setattr__(self, "_turn", GaussianTurnTransition(int(self.n_bins), self.turn_std))

    @property
    def centres(self) -> Array:
        r"""Bin centres :math:`\psi_b = 2\pi b/B`, shape (B,)."""
        return 2.0 * np.pi * np.arange(self.n_bins) / self.n_bins

    def class_of_bins(self, bearing: ArrayLike, scheme: OrientationScheme | None = None) -> NDArray[np.int64]:
        r"""Relative class :math:`k(\psi_b - \beta_n)` of every bin, shape (N, B), for bearings (N,):
        the nearest class centre of ``scheme`` (default the reported ``scheme``).

        Parameters
        ----------
        bearing : array_like, shape (N,)
            World bearing :math:`\beta_n` from each chair to the sensor, rad (not validated).
        scheme : OrientationScheme, optional
            Classes to bin into; default the model's reported ``scheme``.

        Returns
        -------
        ndarray of int, shape (N, B)
            Index of the class centre nearest to :math:`\operatorname{wrap}(\psi_b - \beta_n)`
            (ties to the first class in the scheme's order); every bin gets a class.
        """
        beta = np.asarray(bearing, dtype=float)
        alpha = wrap_angle(self.centres[None, :] - beta[:, None])
        centres = (self.scheme if scheme is None else scheme).centres
        gap = np.abs(wrap_angle(alpha[..., None] - centres))
        return np.argmin(gap, axis=-1)

    def orientation_likelihood(self, bearing: ArrayLike, probs: ArrayLike) -> Array:
        r"""Heading likelihood :math:`L_{nb}` of orientation evidence, shape (N, B).

        .. math:: \ell_{nb} = \sum_z q_{nz}\, P(z \mid k_T(\psi_b - \beta_n)), \qquad
                  L_{nb} = (1 - \epsilon)\, \ell_{nb} / \max_{b'} \ell_{nb'} + \epsilon,

        with :math:`k_T` the nearest class of ``truth_scheme`` and :math:`\epsilon` the
        ``likelihood_floor``.

        Parameters
        ----------
        bearing : array_like, shape (N,)
            World bearing :math:`\beta_n` from each chair to the sensor.
        probs : array_like, shape (N, C)
            Classifier probabilities :math:`q_n` over the scheme's classes.

        Returns
        -------
        ndarray, shape (N, B)
            :math:`L_{nb}`, each row's largest entry 1, every entry at least :math:`\epsilon`.

        Raises
        ------
        ShapeError, NonFiniteError
            For a ``bearing`` not 1-D or ``probs`` not of shape ``(N, C)``, or NaN/inf entries.
        NegativeProbabilityError
            For a negative entry of ``probs`` (it made likelihoods below the floor, and negative).
        """
        beta = as_finite_array(bearing, "bearing", (None,))
        q = as_finite_array(probs, "orientation_probs", (beta.size, self.scheme.n_classes))
        if q.size and q.min() < 0.0:
            raise NegativeProbabilityError(f"orientation_probs: expected probabilities >= 0, got min {q.min():.3g}")
        per_class = q @ self._m  # (N, K): sum_z q_z P(z | true k)
        lik = np.take_along_axis(per_class, self.class_of_bins(beta, self.truth_scheme), axis=1)
        return self._floor(lik)

    def velocity_likelihood(self, velocity: ArrayLike, velocity_cov: ArrayLike) -> Array:
        r"""Von Mises heading likelihood of the velocity direction, shape (N, B).

        Rows of slow tracks (:math:`|v| <` ``min_speed``) are all ones.

        Parameters
        ----------
        velocity : array_like, shape (N, 2)
        velocity_cov : array_like, shape (N, 2, 2)

        Returns
        -------
        ndarray, shape (N, B)
            :math:`\exp(\kappa_n (\cos(\psi_b - \theta_n) - \max_{b'} \cos(\psi_{b'} - \theta_n)))`,
            so each row's largest entry is 1; rows with :math:`|v| \le` ``min_speed`` are ones.

        Raises
        ------
        ShapeError, NonFiniteError
            For ``velocity`` not (N, 2), ``velocity_cov`` not (N, 2, 2), or NaN/inf entries.
        ValidationError
            For a ``velocity_cov`` that is not symmetric positive semi-definite (``-I`` gave the
            most confident evidence, its negative variance floored at 1e-12).
        """
        v = as_finite_array(velocity, "velocity", (None, 2))
        pv = as_finite_array(velocity_cov, "velocity_cov", (v.shape[0], 2, 2))
        check_symmetric_psd(pv, "velocity_cov")
        return self._velocity_likelihood(v, pv)

    def _velocity_likelihood(self, v: Array, pv: Array) -> Array:
        """:meth:`velocity_likelihood` of checked arrays (the tracker's own, finite by construction)."""
        speed2 = np.einsum("ni,ni->n", v, v)
        # Variance across the direction of motion: u_perp^T P_v u_perp.
        perp = np.stack([-v[:, 1], v[:, 0]], axis=1) / np.sqrt(np.maximum(speed2, 1e-12))[:, None]
        var_perp = np.maximum(np.einsum("ni,nij,nj->n", perp, pv, perp), 1e-12)
        kappa = np.where(speed2 > self.min_speed * self.min_speed, np.minimum(self.max_kappa, speed2 / var_perp), 0.0)
        theta = np.arctan2(v[:, 1], v[:, 0])
        # shifted by each row's largest cosine, not by 1: the best bin gets exactly 1, so a large
        # kappa with theta between bins cannot underflow every bin to 0
        c = np.cos(self.centres[None, :] - theta[:, None])
        return np.exp(kappa[:, None] * (c - c.max(axis=1, keepdims=True)))

    def _floor(self, lik: Array) -> Array:
        eps = self.likelihood_floor
        top = np.maximum(lik.max(axis=1, keepdims=True), 1e-300)
        return (1.0 - eps) * lik / top + eps

    def predict(self, probs: Array, dt: float) -> Array:
        r"""Turning-kernel prediction :math:`\bar p_n = T(\Delta t)\, p_n` of beliefs (N, B).

        Parameters
        ----------
        probs : ndarray, shape (N, B)
            Heading beliefs, one per row, each summing to one.
        dt : float
            Time step in s, ``>= 0``.

        Returns
        -------
        ndarray, shape (N, B)
            The predicted beliefs; ``probs`` itself (not a copy) when ``N = 0`` or ``dt == 0``.
        """
        if probs.shape[0] == 0 or dt == 0.0:
            return probs
        bank = BatchDiscreteBayesFilter(probs, self._turn)
        return np.array(bank.predict(dt=dt))

    def update(self, probs: Array, likelihood: Array, mask: NDArray[np.bool_]) -> Array:
        r"""Bayes update :math:`p_{nb} \propto L_{nb} \bar p_{nb}` of the masked rows.

        Parameters
        ----------
        probs : ndarray, shape (N, B)
            Predicted heading beliefs :math:`\bar p_n`.
        likelihood : ndarray, shape (N, B)
            :math:`L_{nb}`, non-negative.
        mask : ndarray of bool, shape (N,)
            Rows to update; the others are returned unchanged.

        Returns
        -------
        ndarray, shape (N, B)
            The posteriors; ``probs`` itself (not a copy) when ``N = 0`` or no row is masked.

        Raises
        ------
        ZeroEvidenceError
            If an updated row has zero evidence (as
            :meth:`BatchDiscreteBayesFilter.update`).
        """
        mask = np.asarray(mask, dtype=bool)
        if probs.shape[0] == 0 or not mask.any():
            return probs
        bank = BatchDiscreteBayesFilter(probs)
        return np.array(bank.update(likelihood, mask=mask))

    def summary(self, probs: Array) -> tuple[Array, Array]:
        r"""Circular mean :math:`\bar\psi` and spread :math:`\sqrt{-2\ln R}` (radians) of beliefs (N, B).

        .. math:: R e^{i\bar\psi} = \sum_b p_b e^{i\psi_b}

        Parameters
        ----------
        probs : ndarray, shape (N, B)
            Heading beliefs.

        Returns
        -------
        mean : ndarray, shape (N,)
            :math:`\bar\psi` in rad, in :math:`[-\pi, \pi)`.
        spread : ndarray, shape (N,)
            :math:`\sqrt{-2\ln R}` in rad (:math:`R` clipped to :math:`[10^{-300}, 1]`).
        """
        c = probs @ np.cos(self.centres)
        s = probs @ np.sin(self.centres)
        r = np.clip(np.hypot(c, s), 1e-300, 1.0)
        return wrap_angle(np.arctan2(s, c)), np.sqrt(-2.0 * np.log(r))

    def class_probs(self, probs: ArrayLike, bearing: ArrayLike) -> Array:
        r"""Probability of each relative class as seen along ``bearing`` (N,), shape (N, C).

        .. math:: P(k \mid \beta_n) = \sum_b p_{nb}\,[k(\psi_b - \beta_n) = k]

        Parameters
        ----------
        probs : ndarray, shape (N, B)
            Heading beliefs.
        bearing : array_like, shape (N,)
            World bearing :math:`\beta_n` from each chair to the sensor, rad.

        Returns
        -------
        ndarray, shape (N, C)
            Probability of each class of the reported ``scheme``; rows sum as ``probs`` do.

        Raises
        ------
        ShapeError, NonFiniteError
            For ``probs`` not of shape ``(N, B)``, a ``bearing`` not of shape ``(N,)`` (one number
            raised a bare IndexError), or NaN/inf entries.
        """
        p = as_finite_array(probs, "probs", (None, self.n_bins))
        return self._class_probs(p, as_finite_array(bearing, "bearing", (p.shape[0],)))

    def _class_probs(self, probs: Array, bearing: Array) -> Array:
        """:meth:`class_probs` of checked arrays (the tracker's report: its own beliefs and means)."""
        cls = self.class_of_bins(bearing)
        out = np.zeros((probs.shape[0], self.scheme.n_classes))
        rows = np.repeat(np.arange(probs.shape[0]), self.n_bins)
        np.add.at(out, (rows, cls.ravel()), probs.ravel())
        return out
