r"""Discrete Bayes filtering over named states: models, filters and decision rules.

Conventions (see ``docs/concepts/discrete_bayes.md``):

* transition matrices are column-stochastic,
  :math:`T_{ij} = P(x_t = i \mid u_t, x_{t-1} = j)`, so :math:`\bar p = T p`;
* measurement tables are :math:`M_{zi} = P(z \mid x = i)`;
* beliefs are :class:`estimation.beliefs.Categorical`; Fraction entries keep
  the arithmetic exact.

Modules: :mod:`~estimation.discrete.transition` (Markov, controlled, kernel and
dt-scaled Gaussian-turn models), :mod:`~estimation.discrete.measurement`
(likelihood tables, confusion-matrix models), :mod:`~estimation.discrete.filter`
(linear and log-space filters, step records), :mod:`~estimation.discrete.batch`
(N filters as arrays), :mod:`~estimation.discrete.decision` (averaged and last
posterior rules, SPRT).
"""

from estimation.discrete.batch import BatchDiscreteBayesFilter
from estimation.discrete.decision import (
    SPRT,
    AveragedPosteriorDecision,
    LastPosteriorDecision,
    averaged_posterior_decision,
    last_posterior_decision,
    sprt_decision,
)
from estimation.discrete.filter import DiscreteBayesFilter, LogDiscreteBayesFilter, StepRecord
from estimation.discrete.measurement import ConfusionMatrixModel, LikelihoodTable
from estimation.discrete.transition import (
    ControlledTransition,
    GaussianTurnTransition,
    KernelTransition,
    MarkovTransition,
    Transition,
)

__all__ = [
    "Transition",
    "MarkovTransition",
    "ControlledTransition",
    "KernelTransition",
    "GaussianTurnTransition",
    "LikelihoodTable",
    "ConfusionMatrixModel",
    "StepRecord",
    "DiscreteBayesFilter",
    "LogDiscreteBayesFilter",
    "BatchDiscreteBayesFilter",
    "AveragedPosteriorDecision",
    "LastPosteriorDecision",
    "SPRT",
    "averaged_posterior_decision",
    "last_posterior_decision",
    "sprt_decision",
]
