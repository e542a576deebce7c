r"""People from leg detections: pair legs closer than ``max_distance`` into one person.

As in the laser people-tracking literature (Arras et al. 2008; Leigh et al. 2015)
a person shows up as one or two leg clusters. Legs are paired greedily by
increasing distance while the distance is below ``max_distance`` (0.8 m by
default); a pair becomes a person detection at the midpoint,

.. math:: z = \tfrac12 (z_1 + z_2), \qquad R = \tfrac14 (R_1 + R_2) + \sigma_c^2 I,

with :math:`\sigma_c` the spread of the person's centre about the legs' midpoint.
An unpaired leg (the other one occluded or missed) becomes a person detection at
the leg with :math:`R = R_1 + \sigma_s^2 I`, :math:`\sigma_s` about half a step.
The class probability of a person is the larger of its legs'.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.spatial.distance import pdist, squareform

from estimation.errors import ValidationError
from estimation.tracking.detection import Detection

__all__ = ["pair_legs"]


def pair_legs(
    legs: Sequence[Detection],
    max_distance: float = 0.8,
    centre_std: float = 0.1,
    single_leg_std: float = 0.2,
    label: str = "person",
) -> list[Detection]:
    """Turn leg detections into person detections.

    Parameters
    ----------
    legs : sequence of Detection
        Leg detections of one scan, all in one frame.
    max_distance : float
        Largest distance (m) between two legs of one person.
    centre_std : float
        :math:`\\sigma_c` (m).
    single_leg_std : float
        :math:`\\sigma_s` (m).
    label : str
        Label of the detections made.

    Returns
    -------
    list of Detection
        Pairs first (by increasing leg distance), then single legs; each has
        ``extras["legs"]`` = the number of legs it was made from.
    """
    if not max_distance > 0:
        raise ValidationError(f"max_distance: expected metres > 0, got {max_distance}")
    n = len(legs)
    if n == 0:
        return []
    xy = np.array([d.position for d in legs])
    used = np.zeros(n, dtype=bool)
    out: list[Detection] = []
    if n > 1:
        dist = squareform(pdist(xy))
        iu, ju = np.triu_indices(n, 1)
        close = dist[iu, ju] < max_distance
        order = np.argsort(dist[iu, ju][close], kind="stable")
        for i, j in zip(iu[close][order], ju[close][order], strict=True):
            if used[i] or used[j]:
                continue
            used[i] = used[j] = True
            a, b = legs[i], legs[j]
            out.append(
                Detection(
                    stamp=a.stamp,
                    position=0.5 * (a.position + b.position),
                    covariance=0.25 * (a.covariance + b.covariance) + centre_std**2 * np.eye(2),
                    label=label,
                    class_probability=max(a.class_probability, b.class_probability),
                    frame=a.frame,
                    n_points=a.n_points + b.n_points,
                    extras={"legs": 2},
                )
            )
    for i in np.flatnonzero(~used):
        a = legs[int(i)]
        out.append(
            Detection(
                stamp=a.stamp,
                position=a.position,
                covariance=a.covariance + single_leg_std**2 * np.eye(2),
                label=label,
                class_probability=a.class_probability,
                frame=a.frame,
                n_points=a.n_points,
                extras={"legs": 1},
            )
        )
    return out
