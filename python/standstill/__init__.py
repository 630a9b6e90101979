"""standstill: a standing bicycle balanced by a lateral pendulum.

The paper's bicycle models, gain synthesis (``dlqr``, ``lqr``, ``place``, ``c2d``)
with python-control's arguments and return order, simulation, and the daemon's logs,
all computed in Rust and returned as numpy arrays.

Examples
--------
>>> import numpy as np
>>> import standstill as ss
>>> bike = ss.model("small-bike-lateral", motor=True)
>>> A, B = bike.linearize()
>>> Ad, Bd = ss.c2d(A, B, 0.01)
>>> K, S, E = ss.dlqr(Ad, Bd, np.eye(5), 1.0)
>>> bool(np.all(np.abs(E) < 1))
True
"""

from ._core import (
    Model,
    SolverError,
    Trajectory,
    __version__,
    c2d,
    care,
    dare,
    dlqr,
    eigvals,
    expm,
    is_controllable,
    is_stabilizable,
    linear_model,
    lqr,
    model,
    place,
    presets,
)

__all__ = [
    "Model",
    "SolverError",
    "Trajectory",
    "__version__",
    "c2d",
    "care",
    "dare",
    "dlqr",
    "eigvals",
    "expm",
    "is_controllable",
    "is_stabilizable",
    "linear_model",
    "lqr",
    "model",
    "place",
    "presets",
]
