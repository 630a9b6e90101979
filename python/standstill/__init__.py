"""standstill: a standing bicycle balanced by a lateral pendulum.

The paper's bicycle models, gain synthesis (``dlqr``, ``lqr``, ``place``, ``c2d``)
and steady-state Kalman filters (``dlqe``, ``lqe``) with python-control's arguments and
return order (a ``control.StateSpace`` or any object with ``A``, ``B`` in place of
``A, B``; indefinite weights, descriptor ``E`` and ``integral_action=`` as
python-control has them), the loop's ``stability_margins`` and ``disk_margins`` (python-control's
signatures and results), simulation, and the daemon's logs, all computed in Rust and returned as
numpy arrays; ``report(log)`` is the page ``standstilld report`` writes.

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
    ArgumentError,
    BatchTrajectory,
    ClosedLoopResult,
    DesignProblem,
    DimensionError,
    Log,
    Model,
    OptimizeResult,
    PlacePolesResult,
    RecoveryMap,
    EstimateResult,
    ReplayResult,
    Report,
    SolverError,
    Trajectory,
    __version__,
    c2d,
    care,
    closed_loop,
    dare,
    disk_margins,
    dlqe,
    dlqr,
    dlqr_design_problem,
    eigvals,
    estimate,
    expm,
    identify,
    ga,
    ga_settings,
    hybrid,
    is_controllable,
    is_stabilizable,
    linear_model,
    loop_at_plant_input,
    lqe,
    lqr,
    max_recoverable,
    max_recoverable_batch,
    model,
    paper_claims,
    pattern_search,
    pattern_settings,
    place,
    place_poles,
    pole_design_problem,
    presets,
    read_log,
    recovery_map,
    replay,
    report,
    simulate_batch,
    stability_margins,
)

__all__ = [
    "ArgumentError",
    "BatchTrajectory",
    "ClosedLoopResult",
    "DesignProblem",
    "DimensionError",
    "Log",
    "Model",
    "OptimizeResult",
    "PlacePolesResult",
    "RecoveryMap",
    "EstimateResult",
    "ReplayResult",
    "Report",
    "SolverError",
    "Trajectory",
    "__version__",
    "c2d",
    "care",
    "closed_loop",
    "dare",
    "disk_margins",
    "dlqe",
    "dlqr",
    "dlqr_design_problem",
    "eigvals",
    "estimate",
    "expm",
    "identify",
    "ga",
    "ga_settings",
    "hybrid",
    "is_controllable",
    "is_stabilizable",
    "linear_model",
    "loop_at_plant_input",
    "lqe",
    "lqr",
    "max_recoverable",
    "max_recoverable_batch",
    "model",
    "paper_claims",
    "pattern_search",
    "pattern_settings",
    "place",
    "place_poles",
    "pole_design_problem",
    "presets",
    "read_log",
    "recovery_map",
    "replay",
    "report",
    "simulate_batch",
    "stability_margins",
]
