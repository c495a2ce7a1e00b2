"""Type stubs of the Python package granular (see the module docstring of
granular/__init__.py for the conventions: T = m<|v-u|^2>/d, z = E/T,
phi the probability density of z with integral 1, k_B = m = sigma = 1)."""

import os
from typing import Any, Callable, ClassVar, Dict, Iterator, KeysView, List, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

__version__: str

F64 = npt.NDArray[np.float64]
U64 = npt.NDArray[np.uint64]
Progress = Union[None, bool, Callable[[float], Any]]
PathLike = Union[str, os.PathLike[str]]

class Estimate:
    """A value with its standard error (one sigma); NaN where none exists."""

    value: float
    stderr: float
    def __init__(self, value: float, stderr: float) -> None: ...
    def to_dict(self) -> Dict[str, float]: ...
    def __iter__(self) -> Iterator[float]: ...
    def __eq__(self, other: object) -> bool: ...
    __hash__: ClassVar[None]  # type: ignore[assignment]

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
    min_resolved_phi: Optional[float]
    z_at_min_resolved_phi: Optional[float]
    z_max_resolved: float
    tracers: Record
    levels: Record
    """``z`` (float64 array) and ``targets``."""
    partner_z: Optional[float]
    warmup: float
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

class Tail(Record):
    kind: Optional[str]
    z_min: Optional[float]
    z_max: Optional[float]
    slope: Estimate
    exponent: Estimate
    asymptote: Asymptote
    """The asymptote, or a record with its ``error``."""

class HcsResult(Record):
    command: str
    version: str
    parameters: Record
    partial: bool
    samples: Record
    a2: Estimate
    a3: Estimate
    a2_moments: Estimate
    sonine_method: Record
    haff_a: Estimate
    haff_a_reduced: Estimate
    zeta_over_omega: Estimate
    omega_over_sqrt_t: Estimate
    temperature: Estimate
    zeta_t: Estimate
    injection: Estimate
    tail: Tail
    depth: Record
    local_slope: LocalSlopeArrays
    phi: PhiArrays
    deep: Optional[DeepTail]
    theory: Record
    timing: Record

class CoolTrace(Record):
    t: F64
    collisions_per_particle: F64
    temperature: F64
    temperature_stderr: F64
    a2: F64
    a2_stderr: F64

class CoolResult(Record):
    command: str
    version: str
    parameters: Record
    fit: Optional[Record]
    fit_error: Optional[str]
    theory: Record
    partial: bool
    samples: Record
    trace: CoolTrace
    timing: Record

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
    command: str
    version: str
    parameters: Record
    collisions: int
    events: int
    time: float
    collisions_per_particle: float
    temperature: float
    counters: Record
    trace: MdTrace
    fit: Record
    """The Haff fit on the homogeneous window, or a record with its ``error``."""
    collision_concentration: Record
    collapse: Record
    radial_profile: List[Record]
    pressure: Optional[Record]
    capped: bool
    partial: bool
    bytes_per_particle: float
    timing: Record
    state: MdState

def defaults(study: str) -> Dict[str, Any]: ...
def estimate(
    dim: Optional[int] = None,
    restitution: Optional[float] = None,
    model: Optional[str] = None,
    drive: Optional[str] = None,
    precision: Optional[str] = None,
    seed: Optional[int] = None,
    threads: Optional[int] = None,
    *,
    particles: Optional[int] = None,
    replicas: Optional[int] = None,
    collisions: Optional[float] = None,
    warmup: Optional[float] = None,
    snapshot_interval: Optional[float] = None,
    blocks: Optional[int] = None,
    bin_width: Optional[float] = None,
    z_min: Optional[float] = None,
    z_max: Optional[float] = None,
    packing_fraction: Optional[float] = None,
    density: Optional[float] = None,
    diameter: Optional[float] = None,
    mass: Optional[float] = None,
    temperature: Optional[float] = None,
    clock: Optional[str] = None,
    xi0_squared: Optional[float] = None,
    kick_interval: Optional[float] = None,
    deep: Union[None, bool, Dict[str, Any]] = None,
    checkpoint: Optional[PathLike] = None,
    checkpoint_every: Optional[float] = None,
    progress: Progress = None,
) -> HcsResult: ...
def cool(
    dim: Optional[int] = None,
    restitution: Optional[float] = None,
    model: Optional[str] = None,
    *,
    particles: Optional[int] = None,
    replicas: Optional[int] = None,
    init: Optional[str] = None,
    v0: Optional[float] = None,
    temperature: Optional[float] = None,
    t_end: Optional[float] = None,
    collisions: Optional[float] = None,
    samples: Optional[int] = None,
    fit_start: Optional[float] = None,
    fit_end: Optional[float] = None,
    packing_fraction: Optional[float] = None,
    density: Optional[float] = None,
    diameter: Optional[float] = None,
    mass: Optional[float] = None,
    seed: Optional[int] = None,
    threads: Optional[int] = None,
    clock: Optional[str] = None,
    checkpoint: Optional[PathLike] = None,
    checkpoint_every: Optional[float] = None,
    progress: Progress = None,
) -> CoolResult: ...
def md(
    dim: Optional[int] = None,
    *,
    container: Optional[str] = None,
    wall: Optional[str] = None,
    wall_temperature: Optional[float] = None,
    particles: Optional[int] = None,
    packing_fraction: Optional[float] = None,
    container_radius: Optional[float] = None,
    radius: Optional[float] = None,
    restitution: Optional[float] = None,
    tc: Optional[float] = None,
    init: Optional[str] = None,
    temperature: Optional[float] = None,
    t_end: Optional[float] = None,
    collisions: Optional[float] = None,
    samples: Optional[int] = None,
    fit_transient: Optional[float] = None,
    departure_threshold: Optional[float] = None,
    snapshot_window: Optional[float] = None,
    top_fraction: Optional[float] = None,
    profile_bins: Optional[int] = None,
    collapse_threshold: Optional[float] = None,
    seed: Optional[int] = None,
    checkpoint: Optional[PathLike] = None,
    checkpoint_every: Optional[float] = None,
    progress: Progress = None,
) -> MdResult: ...
def phase(
    preset: Optional[str] = None,
    *,
    dim: Optional[int] = None,
    restitution_range: Optional[Tuple[float, float]] = None,
    control_range: Optional[Tuple[float, float]] = None,
    points: Union[None, int, Tuple[int, int]] = None,
    replicas: Optional[int] = None,
    windows: Optional[Sequence[float]] = None,
    collisions: Optional[float] = None,
    packing_fraction: Optional[float] = None,
    tc: Optional[float] = None,
    bootstrap: Optional[int] = None,
    elastic_controls: Optional[bool] = None,
    seed: Optional[int] = None,
    adaptive_rounds: Optional[int] = None,
    adaptive_windows: Optional[Sequence[float]] = None,
    adaptive_replicas: Optional[int] = None,
    threads: Optional[int] = None,
    checkpoint: Optional[PathLike] = None,
    checkpoint_every: Optional[float] = None,
    progress: Progress = None,
) -> PhaseResult: ...
def resume(
    path: PathLike,
    *,
    threads: Optional[int] = None,
    checkpoint_every: Optional[float] = None,
    progress: Progress = None,
) -> Record: ...
