"""Elementary functions that work on floats, numpy arrays and CasADi SX/MX/DM alike.

The physics in :mod:`solver` is written once and evaluated numerically (numpy) or
symbolically (CasADi). numpy's ufuncs on CasADi values are deprecated in CasADi 3.8, and
CasADi's functions turn numpy arrays into DM, so each function here dispatches on type.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

_CASADI_TYPES = (ca.SX, ca.MX, ca.DM)


def is_symbolic(x: Any) -> bool:
    """True for CasADi values (SX, MX, DM)."""
    return isinstance(x, _CASADI_TYPES)


def _dispatch(np_fn: Any, ca_fn: Any) -> Any:
    def fn(x: Any) -> Any:
        return ca_fn(x) if isinstance(x, _CASADI_TYPES) else np_fn(x)

    fn.__name__ = np_fn.__name__
    fn.__doc__ = f"``{np_fn.__name__}`` for floats, numpy arrays and CasADi values."
    return fn


sin = _dispatch(np.sin, ca.sin)
cos = _dispatch(np.cos, ca.cos)
sqrt = _dispatch(np.sqrt, ca.sqrt)
exp = _dispatch(np.exp, ca.exp)
log = _dispatch(np.log, ca.log)
tanh = _dispatch(np.tanh, ca.tanh)


def fmin(a: Any, b: Any) -> Any:
    """Elementwise minimum (not differentiable where a = b)."""
    return ca.fmin(a, b) if is_symbolic(a) or is_symbolic(b) else np.minimum(a, b)


def fmax(a: Any, b: Any) -> Any:
    """Elementwise maximum (not differentiable where a = b)."""
    return ca.fmax(a, b) if is_symbolic(a) or is_symbolic(b) else np.maximum(a, b)


def where_positive(cond: Any, if_positive: Any, otherwise: Any) -> Any:
    """``if_positive`` where ``cond > 0``, else ``otherwise`` (a hard switch)."""
    if is_symbolic(cond):
        return ca.if_else(cond > 0, if_positive, otherwise)
    return np.where(np.asarray(cond) > 0, if_positive, otherwise)


def smooth_step(x: Any, steepness: float) -> Any:
    """Smooth Heaviside ½ + ½ tanh(b x) [-]."""
    return 0.5 + 0.5 * tanh(steepness * x)


def huber_ramp(x: Any, steepness: float) -> Any:
    """Smooth ramp max(x, 0), convex and once differentiable (Huber's quadratic join).

    With y = b x + ½: 0 for y < 0, y²/(2b) for 0 ≤ y ≤ 1, x for y > 1 (b the steepness
    [1/unit of x]); the value is x's unit. Where OpenSim's smoothed Bhargava model with
    ``smoothing_type = "huber"`` switches a quantity on and off, its switch is this ramp.
    """
    y = steepness * x + 0.5
    quadratic = 0.5 * y * y / steepness
    return where_positive(y, where_positive(y - 1.0, x, quadratic), 0.0 * x)
