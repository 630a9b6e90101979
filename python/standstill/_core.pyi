"""Type stubs of the compiled module ``standstill._core``."""

import os
from typing import Any, Callable, Optional, Sequence, Union

import numpy as np
import numpy.typing as npt

ArrayLike = npt.ArrayLike
FloatArray = npt.NDArray[np.float64]
# An input law for ``Model.simulate``: ``u(t, x)`` returns the input (nu numbers).
InputLaw = Callable[[float, FloatArray], ArrayLike]
ComplexArray = npt.NDArray[np.complex128]

__version__: str

class SolverError(ValueError):
    """A solver found no solution or did not converge (the message says why)."""

class DimensionError(ValueError):
    """An array argument has the wrong shape or number of dimensions.

    Defined in ``standstill._errors``. While python-control is imported, the instance
    raised also derives from ``control.ControlDimension``.
    """

class ArgumentError(ValueError):
    """An argument is not one of the accepted values or combinations.

    Defined in ``standstill._errors``. While python-control is imported, the instance
    raised also derives from ``control.ControlArgument`` (a ``TypeError``).
    """

class Model:
    """A continuous-time model ``x' = f(x, u)``: a bicycle or a linear model."""

    def __reduce__(self) -> Any: ...
    @property
    def nx(self) -> int: ...
    @property
    def nu(self) -> int: ...
    @property
    def name(self) -> str: ...
    @property
    def motor(self) -> bool: ...
    @property
    def is_linear(self) -> bool: ...
    @property
    def state_names(self) -> list[str]: ...
    @property
    def input_names(self) -> list[str]: ...
    @property
    def params(self) -> dict[str, float]: ...
    @property
    def preset(self) -> Optional[dict[str, Any]]: ...
    @property
    def A(self) -> FloatArray: ...
    @property
    def B(self) -> FloatArray: ...
    def f(self, x: ArrayLike, u: Optional[ArrayLike] = None) -> FloatArray: ...
    def jacobians(
        self, x: ArrayLike, u: Optional[ArrayLike] = None
    ) -> tuple[FloatArray, FloatArray]: ...
    def linearize(
        self, x0: Optional[ArrayLike] = None, u0: Optional[ArrayLike] = None
    ) -> tuple[FloatArray, FloatArray]: ...
    def energy(self, x: ArrayLike) -> float: ...
    def simulate(
        self,
        x0: ArrayLike,
        t_final: float,
        dt: float,
        u: Union[None, ArrayLike, InputLaw] = None,
        K: Optional[ArrayLike] = None,
        method: str = "rk4",
        rtol: float = 1e-9,
        atol: float = 1e-12,
    ) -> Trajectory:
        """``u`` may be a law ``u(t, x)``: called per grid time (rk4) or per stage (dopri5)."""
        ...
    def linear(
        self, x0: Optional[ArrayLike] = None, u0: Optional[ArrayLike] = None
    ) -> Model: ...
    def to_control(self, dt: Optional[float] = None) -> Any:
        """A ``control.StateSpace`` (C = I, D = 0); discretized by zero-order hold with ``dt``."""
        ...

class Trajectory:
    """A sampled trajectory: ``t`` (N,), ``x`` (nx, N), ``u`` (nu, N)."""

    @property
    def t(self) -> FloatArray: ...
    @property
    def x(self) -> FloatArray: ...
    @property
    def u(self) -> FloatArray: ...
    @property
    def state_names(self) -> list[str]: ...
    @property
    def input_names(self) -> list[str]: ...
    @property
    def stats(self) -> Optional[dict[str, int]]: ...
    def __len__(self) -> int: ...

def presets() -> list[str]: ...
def model(name: str, motor: bool = False) -> Model: ...
def linear_model(
    A: ArrayLike,
    B: ArrayLike,
    state_names: Optional[Sequence[str]] = None,
    input_names: Optional[Sequence[str]] = None,
) -> Model: ...
def dare(
    A: ArrayLike,
    B: ArrayLike,
    Q: ArrayLike,
    R: ArrayLike,
    S: Optional[ArrayLike] = None,
    E: Optional[ArrayLike] = None,
    *,
    N: Optional[ArrayLike] = None,
) -> FloatArray: ...
def dlqr(
    A: Union[ArrayLike, Any],
    B: Optional[ArrayLike] = None,
    Q: Optional[ArrayLike] = None,
    R: Optional[ArrayLike] = None,
    N: Optional[ArrayLike] = None,
    *,
    integral_action: Optional[ArrayLike] = None,
) -> tuple[FloatArray, FloatArray, ComplexArray]: ...
def care(
    A: ArrayLike,
    B: ArrayLike,
    Q: ArrayLike,
    R: Optional[ArrayLike] = None,
    S: Optional[ArrayLike] = None,
    E: Optional[ArrayLike] = None,
    *,
    N: Optional[ArrayLike] = None,
) -> FloatArray: ...
def lqr(
    A: Union[ArrayLike, Any],
    B: Optional[ArrayLike] = None,
    Q: Optional[ArrayLike] = None,
    R: Optional[ArrayLike] = None,
    N: Optional[ArrayLike] = None,
    *,
    integral_action: Optional[ArrayLike] = None,
) -> tuple[FloatArray, FloatArray, ComplexArray]: ...
def dlqe(
    A: Union[ArrayLike, Any],
    G: ArrayLike,
    C: ArrayLike,
    QN: Optional[ArrayLike] = None,
    RN: Optional[ArrayLike] = None,
    NN: Optional[ArrayLike] = None,
) -> tuple[FloatArray, FloatArray, ComplexArray]: ...
def lqe(
    A: Union[ArrayLike, Any],
    G: ArrayLike,
    C: ArrayLike,
    QN: Optional[ArrayLike] = None,
    RN: Optional[ArrayLike] = None,
    NN: Optional[ArrayLike] = None,
) -> tuple[FloatArray, FloatArray, ComplexArray]: ...
def place(A: ArrayLike, B: ArrayLike, poles: ArrayLike) -> FloatArray:
    """K (m, n) with eig(A - B K) = poles; several inputs by the robust KNV method 0."""
    ...

class PlacePolesResult:
    """The result of :func:`place_poles`: scipy's attributes and the conditioning."""

    @property
    def gain_matrix(self) -> FloatArray: ...
    @property
    def computed_poles(self) -> ComplexArray: ...
    @property
    def requested_poles(self) -> ComplexArray: ...
    @property
    def X(self) -> ComplexArray: ...
    @property
    def rtol(self) -> float: ...
    @property
    def nb_iter(self) -> int: ...
    @property
    def condition_number(self) -> float: ...
    @property
    def converged(self) -> bool: ...

def place_poles(
    A: ArrayLike,
    B: ArrayLike,
    poles: ArrayLike,
    method: str = "KNV0",
    rtol: float = 1e-3,
    maxiter: int = 30,
) -> PlacePolesResult:
    """Pole placement as ``scipy.signal.place_poles``, with the eigenvectors' condition number."""
    ...
def c2d(
    A: Union[ArrayLike, Any],
    B: Optional[Union[ArrayLike, float]] = None,
    dt: Optional[float] = None,
    method: str = "zoh",
    *,
    Ts: Optional[float] = None,
) -> tuple[FloatArray, FloatArray]: ...
def expm(A: ArrayLike) -> FloatArray: ...
def eigvals(A: ArrayLike) -> ComplexArray: ...

# A SISO loop for the margins: a control.StateSpace / control.TransferFunction (or any
# object with A, B, C, D and dt), or (A, B, C, D) / (A, B, C, D, dt) of arrays.
def stability_margins(
    sys: Any, returnall: bool = False, epsw: float = 0.0
) -> Union[
    tuple[float, float, float, float, float, float],
    tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray],
]: ...
def disk_margins(
    L: Any, omega: ArrayLike, skew: float = 0.0, returnall: bool = False
) -> Union[tuple[float, float, float], tuple[FloatArray, FloatArray, FloatArray]]: ...
def loop_at_plant_input(
    config: Optional[Union[str, os.PathLike[str]]] = None, sensors: str = "raw"
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, float]: ...
def is_controllable(A: ArrayLike, B: ArrayLike) -> bool: ...
def is_stabilizable(A: ArrayLike, B: ArrayLike, discrete: bool = False) -> bool: ...

class ClosedLoopResult:
    """The result of :func:`closed_loop`: trajectory, metrics, verdict."""

    @property
    def trajectory(self) -> Trajectory: ...
    @property
    def t(self) -> FloatArray: ...
    @property
    def x(self) -> FloatArray: ...
    @property
    def u(self) -> FloatArray: ...
    @property
    def metrics(self) -> dict[str, Optional[float]]: ...
    @property
    def recovered(self) -> bool: ...
    @property
    def outcome(self) -> str: ...
    @property
    def outcome_time_s(self) -> Optional[float]: ...
    @property
    def termination(self) -> str: ...

def closed_loop(
    model: Model,
    K: ArrayLike,
    x0: ArrayLike,
    dt: Optional[float] = None,
    duration: float = 5.0,
    internal_step: float = 1e-3,
    output_period: Optional[float] = None,
    input_limit: Optional[float] = None,
    noise_std: Optional[ArrayLike] = None,
    noise_seed: int = 0,
    delay_ticks: int = 0,
    max_roll_deg: Optional[float] = 45.0,
    max_pendulum_angle_deg: Optional[float] = None,
    recovery: Optional[dict[str, float]] = None,
) -> ClosedLoopResult: ...
def max_recoverable(
    model: Model,
    K: ArrayLike,
    direction: str = "roll_rate",
    base: Optional[ArrayLike] = None,
    dt: Optional[float] = None,
    duration: float = 5.0,
    internal_step: float = 1e-3,
    output_period: Optional[float] = None,
    input_limit: Optional[float] = None,
    noise_std: Optional[ArrayLike] = None,
    noise_seed: int = 0,
    delay_ticks: int = 0,
    max_roll_deg: Optional[float] = 45.0,
    max_pendulum_angle_deg: Optional[float] = None,
    recovery: Optional[dict[str, float]] = None,
    search: Optional[dict[str, float]] = None,
    criterion: str = "settled",
) -> dict[str, Any]: ...

class BatchTrajectory:
    """The result of :func:`simulate_batch`: N runs on one grid, time on the last axis."""

    @property
    def t(self) -> FloatArray: ...
    @property
    def x(self) -> FloatArray:
        """States, shape (N, nx, n)."""
        ...
    @property
    def u(self) -> FloatArray:
        """Inputs, shape (N, nu, n)."""
        ...
    @property
    def state_names(self) -> list[str]: ...
    @property
    def input_names(self) -> list[str]: ...
    @property
    def stats(self) -> Optional[dict[str, npt.NDArray[np.uint64]]]: ...
    def __len__(self) -> int: ...
    def __getitem__(self, k: int) -> Trajectory: ...

def simulate_batch(
    model: Model,
    x0s: ArrayLike,
    t_final: float,
    dt: float,
    u: Optional[ArrayLike] = None,
    K: Optional[ArrayLike] = None,
    method: str = "rk4",
    rtol: float = 1e-9,
    atol: float = 1e-12,
    threads: Optional[int] = None,
) -> BatchTrajectory:
    """``Model.simulate`` from every row of ``x0s`` (N, nx), with one gain K (nu, nx) or
    one per run (N, nu, nx), in parallel without the GIL; bit-identical on any pool."""
    ...

class RecoveryMap:
    """The result of :func:`recovery_map`: one cell per grid point, ``indexing="ij"``."""

    def __reduce__(self) -> Any: ...
    @property
    def axes(self) -> tuple[str, str]: ...
    @property
    def values(self) -> tuple[FloatArray, FloatArray]: ...
    @property
    def recovered(self) -> npt.NDArray[np.bool_]: ...
    @property
    def outcome(self) -> npt.NDArray[np.str_]: ...
    @property
    def outcome_time_s(self) -> FloatArray: ...
    @property
    def metrics(self) -> dict[str, FloatArray]: ...

def recovery_map(
    model: Model,
    K: ArrayLike,
    grid: dict[Union[str, int], ArrayLike],
    base: Optional[ArrayLike] = None,
    dt: Optional[float] = None,
    duration: float = 5.0,
    internal_step: float = 1e-3,
    output_period: Optional[float] = None,
    input_limit: Optional[float] = None,
    noise_std: Optional[ArrayLike] = None,
    noise_seed: int = 0,
    delay_ticks: int = 0,
    max_roll_deg: Optional[float] = 45.0,
    max_pendulum_angle_deg: Optional[float] = None,
    recovery: Optional[dict[str, float]] = None,
    threads: Optional[int] = None,
    executor: Optional[Any] = None,
    chunks: Optional[int] = None,
) -> RecoveryMap:
    """:func:`closed_loop` judged from every cell of a two-state grid, in parallel."""
    ...
def max_recoverable_batch(
    model: Model,
    Ks: ArrayLike,
    direction: str = "roll_rate",
    base: Optional[ArrayLike] = None,
    dt: Optional[float] = None,
    duration: float = 5.0,
    internal_step: float = 1e-3,
    output_period: Optional[float] = None,
    input_limit: Optional[float] = None,
    noise_std: Optional[ArrayLike] = None,
    noise_seed: int = 0,
    delay_ticks: int = 0,
    max_roll_deg: Optional[float] = 45.0,
    max_pendulum_angle_deg: Optional[float] = None,
    recovery: Optional[dict[str, float]] = None,
    search: Optional[dict[str, float]] = None,
    threads: Optional[int] = None,
    executor: Optional[Any] = None,
    chunks: Optional[int] = None,
) -> dict[str, Any]:
    """:func:`max_recoverable` of every gain of ``Ks`` (N, nu, nx), in parallel."""
    ...

class DesignProblem:
    """One of the paper's design problems, as an objective evaluated in Rust."""

    @property
    def variables(self) -> list[str]: ...
    @property
    def bounds(self) -> tuple[FloatArray, FloatArray]: ...
    @property
    def paper_design(self) -> FloatArray: ...
    def __call__(self, x: ArrayLike) -> float: ...
    def evaluate(self, x: ArrayLike) -> dict[str, Any]: ...

class OptimizeResult:
    """The result of an optimizer."""

    @property
    def x(self) -> FloatArray: ...
    @property
    def fun(self) -> float: ...
    @property
    def nfev(self) -> int: ...
    @property
    def stop(self) -> str: ...
    @property
    def history(self) -> dict[str, FloatArray]: ...

Objective = Union[DesignProblem, Callable[[FloatArray], float]]
Progress = Union[None, bool, Callable[[dict[str, float]], Optional[bool]]]

def pole_design_problem(
    preset: str = "small-bike-lateral", duration: float = 5.0, internal_step: float = 1e-3
) -> DesignProblem: ...
def dlqr_design_problem(duration: float = 5.0, internal_step: float = 1e-3) -> DesignProblem: ...
def ga(
    objective: Objective,
    bounds: Optional[tuple[ArrayLike, ArrayLike]] = None,
    settings: Optional[dict[str, Any]] = None,
    progress: Progress = None,
) -> OptimizeResult: ...
def pattern_search(
    objective: Objective,
    x0: ArrayLike,
    bounds: Optional[tuple[ArrayLike, ArrayLike]] = None,
    settings: Optional[dict[str, Any]] = None,
    progress: Progress = None,
) -> OptimizeResult: ...
def hybrid(
    objective: Objective,
    bounds: Optional[tuple[ArrayLike, ArrayLike]] = None,
    ga_settings: Optional[dict[str, Any]] = None,
    pattern_settings: Optional[dict[str, Any]] = None,
    progress: Progress = None,
) -> tuple[OptimizeResult, OptimizeResult]: ...
def ga_settings() -> dict[str, Any]: ...
def pattern_settings() -> dict[str, Any]: ...
def paper_claims(quick: bool = True) -> list[dict[str, Any]]: ...

class Log:
    """A decoded standstilld MCAP log."""

    @property
    def channels(self) -> dict[str, dict[str, npt.NDArray[Any]]]: ...
    @property
    def events(self) -> list[dict[str, Any]]: ...
    @property
    def recovery(self) -> dict[str, Any]: ...
    @property
    def clock_offset_ns(self) -> Optional[int]: ...
    @property
    def summary(self) -> str: ...
    @property
    def path(self) -> str: ...
    def __getitem__(self, topic: str) -> dict[str, npt.NDArray[Any]]: ...
    def keys(self) -> list[str]: ...
    def to_pandas(self, channel: Optional[str] = None) -> Any: ...

def read_log(path: Union[str, "os.PathLike[str]"]) -> Log: ...

class EstimateResult:
    """A log's raw samples through the deployed estimator again."""

    @property
    def stamp_ns(self) -> npt.NDArray[np.uint64]: ...
    @property
    def state(self) -> npt.NDArray[np.float64]: ...
    @property
    def gyro_bias_rad_s(self) -> npt.NDArray[np.float64]: ...
    @property
    def current_offset_a(self) -> npt.NDArray[np.float64]: ...
    @property
    def std(self) -> npt.NDArray[np.float64]: ...
    @property
    def innovation(self) -> npt.NDArray[np.float64]: ...
    @property
    def normalized_innovation(self) -> npt.NDArray[np.float64]: ...
    @property
    def nis(self) -> npt.NDArray[np.float64]: ...
    @property
    def nis_average(self) -> npt.NDArray[np.float64]: ...
    @property
    def converged(self) -> npt.NDArray[np.bool_]: ...
    @property
    def fault(self) -> npt.NDArray[np.uint32]: ...
    @property
    def logged_state(self) -> npt.NDArray[np.float64]: ...
    @property
    def mismatches(self) -> int: ...
    @property
    def first_mismatch(self) -> Optional[int]: ...
    @property
    def complete(self) -> bool: ...
    @property
    def source(self) -> str: ...

def estimate(
    log: Union[str, "os.PathLike[str]", Log],
    config: Optional[Union[str, "os.PathLike[str]"]] = None,
) -> EstimateResult: ...

def identify(
    logs: Union[str, "os.PathLike[str]", Sequence[Union[str, "os.PathLike[str]"]]],
    preset: Optional[str] = None,
    imu_height_m: Optional[float] = None,
) -> dict[str, Any]: ...
def _simulated_ride_log(
    path: Union[str, "os.PathLike[str]"],
    truth: str,
    gains_from: str,
    duration_s: float = 20.0,
    push_deg_s: float = 10.0,
    seed: int = 1,
) -> None: ...

class ReplayResult:
    """A log replayed through the deployed controller's step."""

    @property
    def tick(self) -> npt.NDArray[np.uint64]: ...
    @property
    def voltage_v(self) -> npt.NDArray[np.float64]: ...
    @property
    def voltage_unsaturated_v(self) -> npt.NDArray[np.float64]: ...
    @property
    def command_mode(self) -> npt.NDArray[np.uint32]: ...
    @property
    def mode(self) -> npt.NDArray[np.uint32]: ...
    @property
    def logged_voltage_v(self) -> npt.NDArray[np.float64]: ...
    @property
    def logged_command_mode(self) -> npt.NDArray[np.uint32]: ...
    @property
    def mismatches(self) -> int: ...
    @property
    def first_mismatch(self) -> Optional[int]: ...
    @property
    def params(self) -> dict[str, Any]: ...
    @property
    def source(self) -> str: ...

def replay(
    log: Union[str, "os.PathLike[str]", Log],
    config: Optional[Union[str, "os.PathLike[str]"]] = None,
) -> ReplayResult: ...

class Report:
    """A log's report: the page ``standstilld report`` writes, and its parts."""

    @property
    def html(self) -> str: ...
    @property
    def figures(self) -> dict[str, str]: ...
    @property
    def events(self) -> list[dict[str, Any]]: ...
    @property
    def timing(self) -> list[dict[str, Any]]: ...
    @property
    def missing(self) -> list[str]: ...
    @property
    def identity(self) -> list[dict[str, str]]: ...
    def save(self, path: Union[str, "os.PathLike[str]"]) -> None: ...

def report(
    log: Union[str, "os.PathLike[str]", Log],
    compare: Optional[Union[str, "os.PathLike[str]", Log]] = None,
) -> Report: ...

def _binding_floor(*arrays: ArrayLike) -> list[FloatArray]:
    """Benchmarks only: each argument converted as the design functions convert theirs
    and returned as a new array: the cost of a call through the binding."""
    ...

def _model_from_preset(preset_json: str, motor: bool) -> Model: ...
def _recovery_map_from_parts(
    axes: tuple[str, str],
    values0: FloatArray,
    values1: FloatArray,
    recovered: Any,
    outcome: Any,
    outcome_time_s: FloatArray,
    metrics: dict[str, FloatArray],
) -> RecoveryMap: ...
