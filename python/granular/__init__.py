"""granular: kinetic theory of granular gases from Python.

The library of the ``granular`` Rust workspace (exact DSMC of the inelastic
Boltzmann–Enskog equation, the scaled homogeneous cooling state and its deep
high-energy tail, event-driven MD) with its results as numpy arrays. It
wraps the library, not the command line; the same seed and parameters give
the same numbers as the ``granular`` command, bit for bit.

Conventions (the repository's docs/CONVENTIONS.md):

* temperature T = m <|v - u|^2> / d (in 2D the mean kinetic energy);
  thermal speed v_T = sqrt(2T/m); k_B = 1;
* scaled energy z = E/T = m v^2 / (2T) = c^2, mean d/2;
* phi(z) is the probability density of z: integral phi dz = 1, i.e.
  ``sum(phi * (z_hi - z_lo)) == 1`` over a table's bins; the Maxwellian is
  phi_M = z^(d/2-1) e^(-z) / Gamma(d/2); the reduced distribution
  f~ = Gamma(d/2) phi / z^(d/2-1) (``reduced``) is e^(-z) for the Maxwellian;
* Haff's law dT/dt = -A T^(3/2), A = zeta/sqrt(T) in units 1/(sqrt(T) time);
  Sonine a2 = d/(d+2) <v^4>/<v^2>^2 - 1;
* units: m = sigma = 1 and n = 1 by default (DSMC), particle radius a = 1
  (sigma = 2) in ``md``.

Each function runs the library's study of the command of the same
purpose, with the same inputs (the keyword arguments are the command's
flags with ``_`` for ``-``; what is not given takes the library's default,
the same as the command's: :func:`defaults`), and returns its JSON
document (the user guide, docs/guide, documents it; ``granular tail --json`` and so on) as
a :class:`Record`, its tables as numpy arrays (those of the command's
``--npz``). Every estimate is an :class:`Estimate` (value and one standard
error; NaN where none exists); other numbers that do not exist for a model
are None (JSON null). Bad input raises ``ValueError`` with the message the
command prints (parameters are named as the command spells them, e.g.
``snapshot-interval``). Runs release the GIL and check for Ctrl-C about
every 0.2 s (``KeyboardInterrupt``); with ``checkpoint=FILE`` they write a
checkpoint every ``checkpoint_every`` seconds (default 300) and when
interrupted, which :func:`resume` (or ``granular resume FILE``) continues
bit for bit, and the command's checkpoints resume here too.

Functions: :func:`estimate` (scaled HCS / white noise, ``granular tail``),
:func:`cool` (free cooling and the Haff fit, ``granular cool``), :func:`md`
(event-driven MD, ``granular md``), :func:`phase` (the phase diagram,
``granular phase``), :func:`resume`, :func:`defaults`.
"""

from __future__ import annotations

import copy
import sys
from typing import Any, Callable, Dict, Optional, Sequence, Tuple, Union

from . import _granular

__all__ = [
    "Estimate",
    "Record",
    "HcsResult",
    "CoolResult",
    "MdResult",
    "PhaseResult",
    "estimate",
    "cool",
    "md",
    "phase",
    "resume",
    "defaults",
    "__version__",
]

__version__: str = _granular.__version__

Progress = Union[None, bool, Callable[[float], Any]]


class Estimate:
    """A value with its standard error (one sigma); NaN where none exists."""

    __slots__ = ("value", "stderr")

    def __init__(self, value: float, stderr: float) -> None:
        self.value = value
        self.stderr = stderr

    def to_dict(self) -> Dict[str, float]:
        """``{"value": ..., "stderr": ...}``."""
        return {"value": self.value, "stderr": self.stderr}

    def __iter__(self):
        return iter((self.value, self.stderr))

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Estimate) and tuple(self) == tuple(other)

    def __repr__(self) -> str:
        return f"Estimate({self.value!r} ± {self.stderr!r})"


class Record:
    """A result: attribute access to its fields (nested records, numpy
    arrays, numbers, strings); ``to_dict()`` gives plain dicts and arrays.

    A field ``{"value": v, "stderr": s}`` is returned as an :class:`Estimate`.
    """

    __slots__ = ("_d",)

    def __init__(self, d: Dict[str, Any]) -> None:
        object.__setattr__(self, "_d", d)

    def __getattr__(self, name: str) -> Any:
        try:
            v = self._d[name]
        except KeyError:
            raise AttributeError(
                f"{type(self).__name__} has no field {name!r} (fields: {', '.join(self._d)})"
            ) from None
        return _wrap(v)

    def __getitem__(self, name: str) -> Any:
        return _wrap(self._d[name])

    def __contains__(self, name: str) -> bool:
        return name in self._d

    def keys(self):
        """The field names."""
        return self._d.keys()

    def __dir__(self):
        return list(self._d) + ["to_dict", "keys"]

    def to_dict(self) -> Dict[str, Any]:
        """A deep copy as plain dicts, lists, numbers and numpy arrays."""
        return copy.deepcopy(self._d)

    def __repr__(self) -> str:
        return f"{type(self).__name__}({', '.join(self._d)})"


def _nan(x: Any) -> Any:
    return float("nan") if x is None else x


def _wrap(v: Any) -> Any:
    if isinstance(v, dict):
        if set(v) == {"value", "stderr"}:
            return Estimate(_nan(v["value"]), _nan(v["stderr"]))
        return Record(v)
    return v


class HcsResult(Record):
    """Result of :func:`estimate`: the document of ``granular tail --json``.

    Fields: ``parameters`` (every input), ``samples``, ``a2``, ``a3``,
    ``a2_moments``, ``haff_a`` (A = zeta/sqrt(T)), ``haff_a_reduced``
    (A/(n chi sigma^(d-1))), ``zeta_over_omega``, ``omega_over_sqrt_t``,
    ``temperature``, ``zeta_t``, ``injection`` (:class:`Estimate` each),
    ``sonine_method``; ``tail`` (the fit: ``kind``, ``z_min``, ``z_max``,
    ``slope``, ``exponent``, ..., or ``error``; and ``asymptote``: beta,
    beta' or a extrapolated beyond the turning point of the local slope, of
    the deep phi if there is one: ``value``, ``stat_err``, ``sys_err``,
    ``total_err``, ``converged``, ``summary``, ``checks``,
    ``extrapolation``, ..., ``theory``, ``windows``; or ``error``);
    ``depth`` (``z``, ``phi`` of the smallest phi resolved to 10 %);
    ``phi`` (arrays ``z_lo``, ``z_hi``, ``z``, ``count``, ``phi``,
    ``stderr``, ``reduced``, ``reduced_stderr``, ``maxwell``,
    ``ratio_to_maxwell``, ``ratio_stderr``: one entry per non-empty bin,
    increasing z; float64, ``count`` uint64); ``local_slope`` (``z``,
    ``slope``, ``stderr``: -d ln f~/d sqrt(z)); ``deep`` (None, or the
    deep-tail sampler's ``phi`` arrays, ``levels`` (``z`` as an array),
    ``stationary``, ``stationarity``, ``overlap``, ``tracers``,
    ``short_blocks``: True if the deep blocks are shorter than four
    relaxation times, errors then possibly underestimated); ``theory``;
    ``timing``.
    """


class CoolResult(Record):
    """Result of :func:`cool`: the document of ``granular cool --json``.

    Fields: ``parameters``; ``fit`` (``haff_a``, ``t0_temperature``,
    ``cooling_rate`` as :class:`Estimate`, ``t_min``, ``t_max``,
    ``error_kind``, ``a2_window``, ``a3_window``; None if the fit failed,
    then ``fit_error``); ``theory``; ``samples``; ``trace`` (arrays ``t``,
    ``collisions_per_particle``, ``temperature``, ``temperature_stderr``,
    ``a2``, ``a2_stderr``: the replica average at the sample points,
    float64); ``timing``.
    """


class PhaseResult(Record):
    """Result of :func:`phase`: the document of ``granular phase --json``.

    Fields: ``points`` (one record per inelastic grid point and window:
    ``restitution``, ``one_minus_r``, ``control``, ``particles``, ``box``,
    ``window``, ``phase``, ``confidence``, ``replicas`` (counts per phase),
    ``order`` (the order parameters' replica means as :class:`Estimate`));
    ``boundaries`` (the last window's) and ``boundaries_by_window``
    (``gas_cluster`` and ``cluster_collapse``: ``exponent``, ``prefactor``
    as :class:`Estimate`, ``paper_exponent``, ``sigmas_from_paper``; None
    where a boundary could not be fitted, see ``notes``);
    ``threshold_sensitivity``; ``controls`` (``elastic`` points,
    ``linear_stability``); ``runs`` (every run and window); ``samples``;
    ``parameters``; ``timing``; and ``table`` (arrays ``restitution``,
    ``one_minus_r``, ``control``, ``window``, ``confidence``, float64, and
    the list ``phase``: the points, then the elastic controls).
    """


class MdResult(Record):
    """Result of :func:`md`: the document of ``granular md --json``.

    Fields: ``parameters``; ``collisions``, ``events``, ``time``,
    ``collisions_per_particle``, ``temperature``, ``counters``; ``fit``
    (the Haff fit on the homogeneous window: ``haff_a``, ``haff_a_total``,
    ``regime``, ``departure_time``, ..., ``theory``; or ``error`` for a
    thermal wall or a short run); ``collision_concentration`` (``share``
    of the ``top_fraction``, ``window_collisions_per_particle``);
    ``collapse``; ``radial_profile``; ``pressure``; ``capped``;
    ``timing``; ``trace`` (arrays ``t``, ``temperature``,
    ``collisions_per_particle``, float64, and ``collisions``, ``events``,
    uint64); ``state`` (``positions`` and ``velocities`` of shape (N, d),
    ``particle_collisions`` (N,), ``window_collisions`` (N,): collisions of
    each particle in the last ``snapshot_window`` collisions per particle,
    the snapshot's gray scale). Units: m = 1, particle radius a
    (sigma = 2a).
    """


_RESULTS = {"tail": HcsResult, "cool": CoolResult, "md": MdResult, "phase": PhaseResult}


def _progress(progress: Progress) -> Optional[Callable[[float], Any]]:
    if progress is None or progress is False:
        return None
    if progress is True:

        def bar(f: float) -> None:
            n = int(40 * f)
            sys.stderr.write(f"\r[{'=' * n}{' ' * (40 - n)}] {100 * f:5.1f} %")
            if f >= 1.0:
                sys.stderr.write("\n")
            sys.stderr.flush()

        return bar
    if callable(progress):
        return progress
    raise ValueError("invalid progress: must be None, True, False or a callable(fraction)")


def _given(**kwargs: Any) -> Dict[str, Any]:
    """The arguments given (None: the library's default)."""
    return {k: v for k, v in kwargs.items() if v is not None}


def _deep(deep: Union[None, bool, Dict[str, Any]]) -> Optional[Dict[str, Any]]:
    if deep is None or deep is False:
        return None
    if deep is True:
        return {}
    if isinstance(deep, dict):
        return dict(deep)
    raise ValueError("invalid deep: must be None, True, False or a dict of options")


def defaults(study: str) -> Dict[str, Any]:
    """The defaults of the inputs of ``study`` ("estimate", "cool", "md" or
    "phase"): the library's, the same as the command's (``granular tail
    --help`` and so on). A value None there is chosen by the study (e.g.
    ``collisions`` 3000, 1000 with the deep sampler; ``threads`` all cores)."""
    return _granular.defaults(study)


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
    checkpoint: Optional[str] = None,
    checkpoint_every: Optional[float] = None,
    progress: Progress = None,
) -> HcsResult:
    """The scaled homogeneous cooling state (``drive="scaled"``, the
    default) or the white-noise steady state (``drive="white-noise"``) by
    exact DSMC: a2, a3, A = zeta/sqrt(T), zeta/omega, phi(z) with
    batch-means errors, the tail fit and its asymptote (``granular tail``;
    the same defaults, :func:`defaults`).

    ``precision`` sets particles x replicas x sampled collisions per
    particle: ``"quick"`` 1e4 x 4 x 400, ``"standard"`` 2e4 x 4 x 3000 (the
    command's sizes), ``"deep"`` 5e4 x 8 x 4000; ``particles``,
    ``replicas``, ``collisions`` override it. ``deep=True`` (or a dict of
    ``depth``, ``tracers``, ``levels`` ("auto", "none" or a list of z),
    ``split``, ``partner_z`` ("auto", "off" or z), ``pilot``, ``warmup``,
    ``max_population``) adds the deep-tail sampler (weighted tracers split
    on energy levels) down to phi ~ ``depth`` (default 1e-15). ``threads``
    (default: all cores) does not change the result. ``progress``: True
    for a bar on stderr, or a callable receiving the fraction done.
    ``checkpoint``: a file for checkpoints (see the module docs).
    """
    spec = _given(
        dim=dim, restitution=restitution, model=model, drive=drive, seed=seed,
        threads=threads, particles=particles, replicas=replicas, collisions=collisions,
        warmup=warmup, snapshot_interval=snapshot_interval, blocks=blocks,
        bin_width=bin_width, z_min=z_min, z_max=z_max, packing_fraction=packing_fraction,
        density=density, diameter=diameter, mass=mass, temperature=temperature, clock=clock,
        xi0_squared=xi0_squared, kick_interval=kick_interval, deep=_deep(deep),
    )
    return HcsResult(
        _granular.estimate(
            spec,
            precision=precision,
            checkpoint=checkpoint,
            checkpoint_every=checkpoint_every,
            progress=_progress(progress),
        )
    )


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
    checkpoint: Optional[str] = None,
    checkpoint_every: Optional[float] = None,
    progress: Progress = None,
) -> CoolResult:
    """A free-cooling DSMC run, T(t) and a2(t) averaged over replicas, and
    Haff's law fitted to T^(-1/2) = T0^(-1/2) + (A/2) t (``granular cool``;
    the same defaults, :func:`defaults`). Stops at ``t_end`` (samples
    equally spaced in time) or after ``collisions`` collisions per particle
    (default 50). Errors: the scatter of the replicas' fits over sqrt(K).
    """
    spec = _given(
        dim=dim, restitution=restitution, model=model, particles=particles,
        replicas=replicas, init=init, v0=v0, temperature=temperature, t_end=t_end,
        collisions=collisions, samples=samples, fit_start=fit_start, fit_end=fit_end,
        packing_fraction=packing_fraction, density=density, diameter=diameter, mass=mass,
        seed=seed, threads=threads, clock=clock,
    )
    return CoolResult(
        _granular.cool(
            spec,
            checkpoint=checkpoint,
            checkpoint_every=checkpoint_every,
            progress=_progress(progress),
        )
    )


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
    checkpoint: Optional[str] = None,
    checkpoint_every: Optional[float] = None,
    progress: Progress = None,
) -> MdResult:
    """Event-driven MD of inelastic hard disks (d = 2) or spheres (d = 3):
    the paper's circle with an elastic or thermal wall, or the periodic box
    (``granular md``; the same defaults, :func:`defaults`: 5000 disks of
    radius 1 at eta = 50/169, r = 0.999, t_end = 1e4). Samples of T(t) are
    log-spaced over three decades up to ``t_end``, or equally spaced in
    collisions with ``collisions`` alone. Returns the document with the
    trace and the final state as arrays.
    """
    spec = _given(
        dim=dim, container=container, wall=wall, wall_temperature=wall_temperature,
        particles=particles, packing_fraction=packing_fraction,
        container_radius=container_radius, radius=radius, restitution=restitution, tc=tc,
        init=init, temperature=temperature, t_end=t_end, collisions=collisions,
        samples=samples, fit_transient=fit_transient,
        departure_threshold=departure_threshold, snapshot_window=snapshot_window,
        top_fraction=top_fraction, profile_bins=profile_bins,
        collapse_threshold=collapse_threshold, seed=seed,
    )
    return MdResult(
        _granular.md(
            spec,
            checkpoint=checkpoint,
            checkpoint_every=checkpoint_every,
            progress=_progress(progress),
        )
    )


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
    checkpoint: Optional[str] = None,
    checkpoint_every: Optional[float] = None,
    progress: Progress = None,
) -> PhaseResult:
    """The granular phase diagram (``granular phase``): cooling MD runs in
    a periodic box over a grid of 1 - r (log-spaced in ``restitution_range``)
    and X = rho L a^(d-1) (log-spaced in ``control_range``), ``replicas``
    per point, classified as gas, cluster or collapse at the end of every
    observation window (``windows``, in collisions per particle), with the
    boundaries 1 - r = C X^p fitted by logistic regression (``bootstrap``
    resamples). ``preset`` "standard" (the default: a 6 x 5 grid, windows
    50, 200, 800, then ``adaptive_rounds`` = 2 rounds of points along both
    boundaries of the ``adaptive_windows``, ``adaptive_replicas`` = 3
    each), "quick" (4 x 4 points, 2 replicas, windows 25 and 100) or
    "full" (8 x 8, 3 replicas, windows 50, 200, 800) sets what is not given; ``points`` is K (K x K) or (KR, KX);
    ``collisions`` C alone gives the windows C/16, C/4, C. The result is
    the command's document (``granular phase --json``), the same numbers bit
    for bit, and a ``table`` of the points as arrays. Ctrl-C is seen
    between batches of two runs per thread.
    """
    if isinstance(points, int) and not isinstance(points, bool):
        points = (points, points)
    spec = _given(
        preset=preset, dim=dim, restitution_range=restitution_range,
        control_range=control_range, points=points, replicas=replicas,
        windows=None if windows is None else [float(w) for w in windows],
        collisions=collisions, packing_fraction=packing_fraction, tc=tc,
        bootstrap=bootstrap, elastic_controls=elastic_controls, seed=seed,
        adaptive_rounds=adaptive_rounds,
        adaptive_windows=None if adaptive_windows is None else [float(w) for w in adaptive_windows],
        adaptive_replicas=adaptive_replicas,
    )
    return PhaseResult(
        _granular.phase(
            spec,
            threads=threads,
            checkpoint=checkpoint,
            checkpoint_every=checkpoint_every,
            progress=_progress(progress),
        )
    )


def resume(
    path: str,
    *,
    threads: Optional[int] = None,
    checkpoint_every: Optional[float] = None,
    progress: Progress = None,
) -> Record:
    """Continues the run of the checkpoint ``path`` (written with
    ``checkpoint=`` or by the command's ``--checkpoint``), writing later
    checkpoints to the same file; returns the result of the study that
    wrote it (:class:`HcsResult`, :class:`CoolResult`, :class:`MdResult` or
    :class:`PhaseResult`), bit for bit that of the uninterrupted run."""
    command, result = _granular.resume(
        str(path), threads=threads, checkpoint_every=checkpoint_every,
        progress=_progress(progress),
    )
    return _RESULTS[command](result)
