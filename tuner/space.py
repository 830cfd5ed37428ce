"""The search space: from an Optuna trial to the weights of the inner problem.

Σ wᵢJᵢ is invariant to scaling every weight (the NLP divides the objective by Σ wᵢsᵢ),
so a study samples one dimension fewer than it has criteria (Veerkamp et al. 2021, J
Biomech, §2.3, fixed the first criterion at 1 and added the others relative to it):

- ``fixed``: one criterion keeps w̃ = 1, each other one's normalised weight is an Optuna
  parameter named after the criterion, over its range (log-uniform by default);
- ``simplex``: the normalised weights sum to 1; k − 1 parameters ``stick/<criterion>``
  (the first k − 1 criteria) are stick-breaking fractions u ∈ (0, 1) that map uniform
  samples to a uniform distribution on the simplex (Dirichlet(1, …, 1)); they are not
  weights, so they do not carry the criteria's own names.

A normalised weight w̃ᵢ reads as a relative importance; the solver's weight is
wᵢ = w̃ᵢ / Jᵢ,ref (:func:`solver_weights`), with Jᵢ,ref the criterion's normalising value.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import optuna
from optuna.distributions import BaseDistribution, FloatDistribution

from tuner.definition import StudyDefinition, space_dimensions

#: Prefix of a simplex's stick-breaking parameters.
STICK = "stick/"


def distributions(definition: StudyDefinition) -> dict[str, BaseDistribution]:
    """The Optuna parameter of each search dimension, by name."""
    if definition.parametrisation == "simplex":
        return {STICK + k: FloatDistribution(0.0, 1.0) for k in space_dimensions(definition)}
    out: dict[str, BaseDistribution] = {}
    for key in definition.searched:
        r = definition.range_of(key)
        out[key] = FloatDistribution(r.low, r.high, log=r.log)
    return out


def _from_sticks(criteria: tuple[str, ...], sticks: Mapping[str, float]) -> dict[str, float]:
    """Stick-breaking: w₁ = 1 − (1 − u₁)^(1/(k−1)) of the stick, w₂ likewise of what is
    left with exponent 1/(k−2), …, the last criterion takes the rest."""
    k = len(criteria)
    left, out = 1.0, {}
    for i, key in enumerate(criteria[:-1]):
        share = 1.0 - (1.0 - sticks[STICK + key]) ** (1.0 / (k - 1 - i))
        out[key] = left * share
        left -= out[key]
    out[criteria[-1]] = left
    return out


def _to_sticks(criteria: tuple[str, ...], weights: Mapping[str, float]) -> dict[str, float]:
    """The inverse of :func:`_from_sticks` for weights of any positive sum."""
    total = sum(weights[k] for k in criteria)
    k = len(criteria)
    left, out = 1.0, {}
    for i, key in enumerate(criteria[:-1]):
        share = weights[key] / total / left
        out[STICK + key] = 1.0 - (1.0 - share) ** (k - 1 - i)
        left -= weights[key] / total
    return out


def weights_from_params(
    definition: StudyDefinition, params: Mapping[str, float]
) -> dict[str, float]:
    """Normalised weights w̃ of the study's criteria from a trial's parameters."""
    if definition.parametrisation == "simplex":
        return _from_sticks(definition.criteria, params)
    searched = {key: float(params[key]) for key in definition.searched}
    return {key: searched.get(key, 1.0) for key in definition.criteria}


def params_from_weights(
    definition: StudyDefinition, weights: Mapping[str, float]
) -> dict[str, float]:
    """The trial parameters that give the normalised ``weights`` (for enqueued points).

    ``fixed``: the searched criteria's weights as they are (relative to the fixed one's
    1); ``simplex``: the weights' shares (any positive sum) as stick fractions.
    """
    if definition.parametrisation == "simplex":
        return _to_sticks(definition.criteria, weights)
    return {key: float(weights[key]) for key in definition.searched}


def suggest(trial: optuna.Trial, definition: StudyDefinition) -> dict[str, float]:
    """Sample the trial's normalised weights (a retried or enqueued trial gets its fixed
    parameters back)."""
    params: dict[str, float] = {}
    for name, dist in distributions(definition).items():
        assert isinstance(dist, FloatDistribution)
        params[name] = trial.suggest_float(name, dist.low, dist.high, log=dist.log)
    return weights_from_params(definition, params)


def solver_weights(
    normalised: Mapping[str, float], scales: Mapping[str, float]
) -> dict[str, float]:
    """wᵢ = w̃ᵢ / Jᵢ,ref for each weighted criterion.

    Raises
    ------
    ValueError
        A criterion without a positive finite normalising value.
    """
    out = {}
    for key, w in normalised.items():
        scale = scales.get(key)
        if scale is None or not (math.isfinite(scale) and scale > 0):
            raise ValueError(f"criterion {key!r} has no positive normalising value ({scale!r})")
        out[key] = w / scale
    return out


def grid_space(definition: StudyDefinition) -> dict[str, list[float]]:
    """The grid sampler's search space (parameter name → values)."""
    return {key: list(values) for key, values in definition.grid.items()}
