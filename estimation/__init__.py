"""estimation: probabilistic state estimation for robots that share space with wheelchair users.

Nothing here imports :mod:`perception` or :mod:`decision`; import the modules you need:

* :mod:`estimation.beliefs`: belief value types, :class:`~estimation.beliefs.Gaussian` and
  :class:`~estimation.beliefs.Categorical`
* :mod:`estimation.discrete`: discrete Bayes filters over named states with control-dependent
  transition models (the freespace paper's BR filter), decision rules
* :mod:`estimation.kalman`: KF, EKF, UKF, IMM, a batched filter bank, RTS, NIS / NEES, and
  fitting motion noise to recorded trajectories
* :mod:`estimation.tracking`: multi-target tracking: detections in, tracks out (gating, GNN or
  JPDA, track management, heading and existence filters, JSON lines)
* :mod:`estimation.smoothing`: a GTSAM fixed-lag smoother of track kinematics, and RTS offline
* :mod:`estimation.metrics`: GOSPA, OSPA, CLEAR MOT, orientation accuracy, NEES
* :mod:`estimation.orientation`: the wheelchair orientation convention (relative classes,
  bearings)
* :mod:`estimation.errors`: the exceptions raised everywhere (all :class:`WheelsenseError`)

Example: a two-state Bayes update checked by hand in ``examples/01_bayes_filter_by_hand.ipynb``;
the API reference is ``docs/api.md``.
"""
