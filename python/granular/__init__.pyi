"""Type stubs of the Python package granular (see the module docstring of
granular/__init__.py for the conventions: T = m<|v-u|^2>/d, z = E/T,
phi the probability density of z with integral 1, k_B = m = sigma = 1)."""

from typing import Any, Callable, Dict, Iterator, KeysView, List, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

__version__: str

F64 = npt.NDArray[np.float64]
U64 = npt.NDArray[np.uint64]
Progress = Union[None, bool, Callable[[float], Any]]

class Estimate:
    """A value with its standard error (one sigma); NaN where none exists."""

    value: float
    stderr: float
    def __init__(self, value: float, stderr: float) -> None: ...
    def to_dict(self) -> Dict[str, float]: ...
    def __iter__(self) -> Iterator[float]: ...

class Record:
    """A result: attribute access to its fields; to_dict() for plain data."""

    def __init__(self, d: Dict[str, Any]) -> None: ...
    def __getattr__(self, name: str) -> Any: ...
    def __getitem__(self, name: str) -> Any: ...
    def __contains__(self, name: str) -> bool: ...
    def keys(self) -> KeysView[str]: ...
    def to_dict(self) -> Dict[str, Any]: ...

class PhiArrays(Record):
    """A phi(z) table: one entry per non-empty bin, increasing z (shape (n,))."""

    z_lo: F64
    z_hi: F64
    z: F64
    """Mean of the samples in the bin."""
    count: U64
    phi: F64
    """phi averaged over the bin; sum(phi * (z_hi - z_lo)) == 1."""
    stderr: F64
    reduced: F64
    """f~ = Gamma(d/2) phi / z^(d/2-1) (e^(-z) for the Maxwellian)."""
    reduced_stderr: F64
    maxwell: F64
    """Bin average of phi_M."""
    ratio_to_maxwell: F64
    ratio_stderr: F64

class LocalSlopeArrays(Record):
    z: F64
    slope: F64
    """-d ln f~ / d sqrt(z)."""
    stderr: F64

class DeepTail(Record):
    phi: PhiArrays
    depth: Record
    z_max_resolved: float
    levels: F64
    partner_z: Optional[float]
    warmup: float
    tracers: Record
    stationary: bool
    stationarity: Record
    overlap: Optional[Record]
    max_replica_share: float
    short_blocks: bool

class Asymptote(Record):
    form: str
    quantity: str
    value: float
    stat_err: float
    sys_err: float
    total_err: float
    converged: bool
    summary: str
    checks: Record
    decades_per_window: float
    turning_point_c: Optional[float]
    approach_windows: int
    extrapolation: Optional[Record]
    second_order: Optional[Record]
    reduced_range: Optional[Record]
    turning_fit: Optional[Record]
    prefactor_exponent: Optional[Record]
    theory: Optional[Record]
    windows: List[Record]

class HcsResult(Record):
    parameters: Record
    samples: Record
    a2: Estimate
    a3: Estimate
    a2_moments: Estimate
    haff_a: Estimate
    haff_a_reduced: Estimate
    zeta_over_omega: Estimate
    omega_over_sqrt_t: Estimate
    temperature: Estimate
    zeta_t: Estimate
    injection: Estimate
    sonine_method: Record
    xi0_squared: float
    phi: PhiArrays
    local_slope: LocalSlopeArrays
    tail: Optional[Record]
    tail_error: Optional[str]
    depth: Record
    asymptote: Optional[Asymptote]
    asymptote_error: Optional[str]
    deep: Optional[DeepTail]
    theory: Record
    sampling_seconds: float

class CoolTrace(Record):
    t: F64
    collisions_per_particle: F64
    temperature: F64
    temperature_stderr: F64
    a2: F64
    a2_stderr: F64

class CoolResult(Record):
    parameters: Record
    trace: CoolTrace
    samples: Record
    fit: Optional[Record]
    fit_error: Optional[str]
    theory: Optional[Record]

class MdTrace(Record):
    t: F64
    temperature: F64
    collisions_per_particle: F64
    collisions: U64
    events: U64

class MdState(Record):
    positions: F64
    """Shape (N, d), by particle id."""
    velocities: F64
    """Shape (N, d)."""
    particle_collisions: U64
    window_collisions: U64

class PhaseTable(Record):
    restitution: F64
    one_minus_r: F64
    control: F64
    window: F64
    confidence: F64
    phase: List[str]
    """"gas", "cluster" or "collapse"; the points, then the elastic controls."""

class PhaseResult(Record):
    command: str
    version: str
    parameters: Record
    points: List[Record]
    boundaries: Optional[Record]
    boundaries_by_window: List[Record]
    threshold_sensitivity: List[Record]
    controls: Record
    runs: List[Record]
    samples: Record
    partial: bool
    timing: Record
    table: PhaseTable

class MdResult(Record):
    parameters: Record
    dim: int
    time: float
    temperature: float
    collisions: int
    events: int
    collisions_per_particle: float
    packing_fraction: float
    trace: MdTrace
    state: MdState
    window_collisions_per_particle: float
    collision_concentration: float
    capped: bool
    collapse: Optional[str]
    fit: Optional[Record]
    fit_error: Optional[str]

def estimate(
    dim: int = 3,
    restitution: float = 0.5,
    model: str = "hard-sphere",
    drive: str = "scaled",
    precision: str = "standard",
    seed: int = 1,
    threads: Optional[int] = None,
    *,
    particles: Optional[int] = None,
    replicas: Optional[int] = None,
    collisions: Optional[float] = None,
    warmup: float = 50.0,
    snapshot_interval: float = 1.0,
    blocks: int = 16,
    bin_width: float = 0.1,
    z_min: Optional[float] = None,
    z_max: Optional[float] = None,
    packing_fraction: float = 0.0,
    density: float = 1.0,
    diameter: float = 1.0,
    mass: float = 1.0,
    temperature: float = 1.0,
    clock: str = "mean",
    xi0_squared: Optional[float] = None,
    kick_interval: float = 0.25,
    deep: Union[None, bool, Dict[str, Any]] = None,
    progress: Progress = None,
) -> HcsResult: ...
def cool(
    dim: int = 2,
    restitution: float = 0.9,
    model: str = "hard-sphere",
    *,
    particles: int = 100_000,
    replicas: int = 4,
    init: str = "maxwell",
    v0: float = 1.0,
    temperature: float = 1.0,
    t_end: Optional[float] = None,
    collisions: Optional[float] = None,
    samples: int = 100,
    fit_start: Optional[float] = None,
    fit_end: Optional[float] = None,
    packing_fraction: float = 0.0,
    density: float = 1.0,
    diameter: float = 1.0,
    mass: float = 1.0,
    seed: int = 1,
    threads: Optional[int] = None,
    clock: str = "mean",
    progress: Progress = None,
) -> CoolResult: ...
def md(
    dim: int = 2,
    *,
    container: str = "circle",
    wall: str = "elastic",
    wall_temperature: float = 1.0,
    particles: int = 5000,
    packing_fraction: Optional[float] = None,
    container_radius: Optional[float] = None,
    radius: float = 1.0,
    restitution: float = 0.999,
    tc: float = 1e-5,
    init: str = "uniform",
    temperature: float = ...,
    t_end: Optional[float] = None,
    collisions: Optional[float] = None,
    samples: Optional[int] = None,
    fit_transient: float = 5.0,
    departure_threshold: float = 0.02,
    snapshot_window: float = 100.0,
    top_fraction: float = 0.05,
    collapse_threshold: float = 1e6,
    seed: int = 1,
    progress: Progress = None,
) -> MdResult: ...
def phase(
    preset: str = "quick",
    *,
    dim: Optional[int] = None,
    restitution_range: Optional[Tuple[float, float]] = None,
    control_range: Optional[Tuple[float, float]] = None,
    points: Union[None, int, Tuple[int, int]] = None,
    replicas: Optional[int] = None,
    windows: Optional[Sequence[float]] = None,
    collisions: Optional[float] = None,
    packing_fraction: Optional[float] = None,
    tc: float = 0.0,
    bootstrap: int = 200,
    elastic_controls: bool = True,
    seed: int = 1,
    threads: Optional[int] = None,
    progress: Progress = None,
) -> PhaseResult: ...
