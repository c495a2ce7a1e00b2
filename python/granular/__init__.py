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
  (sigma = 2) in ``md``; times are in the units these and T define.

Each function runs the library's study of the command of the same
purpose, with the same inputs (the keyword arguments are the command's
flags with ``_`` for ``-``; an argument not given, or None, takes the
library's default, the same as the command's: `defaults`), and returns its
JSON document (the user guide, docs/guide, documents it; ``granular tail
--json`` and so on) as a `Record`, its tables as numpy arrays (those of the
command's ``--npz``). Every estimate is an `Estimate` (value and one
standard error; NaN where none exists); other numbers that do not exist for
a model are None (JSON null). Bad input raises ``ValueError`` (a value out
of its range, an unknown word, NaN or infinity) or ``TypeError`` (a value of
the wrong type, an unknown keyword) with a message that names the parameter:
the command's message where the command has the same check (parameters are
then named as the command spells them, e.g. ``snapshot-interval``). Runs
release the GIL and check for Ctrl-C about every 0.2 s
(``KeyboardInterrupt``); with ``checkpoint=FILE`` they write a checkpoint
every ``checkpoint_every`` seconds (default 300) and when interrupted, which
`resume` (or ``granular resume FILE``) continues bit for bit, and the
command's checkpoints resume here too.

Functions: `estimate` (scaled HCS / white noise, ``granular tail``),
`cool` (free cooling and the Haff fit, ``granular cool``), `md`
(event-driven MD, ``granular md``), `phase` (the phase diagram,
``granular phase``), `resume`, `defaults`. Each documents its parameters
(type, units, default, allowed range), what its result holds and an
example in the numpy style: ``help(granular.estimate)``.
"""

from __future__ import annotations

import copy
import os
import re
import sys
import typing
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple, Type, TypeVar, Union

import numpy as np
import numpy.typing as npt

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
__docformat__ = "numpy"

Progress = Union[None, bool, Callable[[float], Any]]
PathLike = Union[str, "os.PathLike[str]"]
F64 = npt.NDArray[np.float64]
U64 = npt.NDArray[np.uint64]

# Parameter and section texts that several functions share, inserted by
# `_shared` where a docstring line holds only ``{name}``.
_SHARED = {
    "threads": """\
threads : int or None, default None
    Worker threads, in [1, 1024]; None: all cores. The result does not
    depend on it (replica k always draws from random stream k and the
    replicas are merged in their order).""",
    "gas": """\
packing_fraction : float, default 0.0
    Packing fraction eta = n v_p of the particles (v_p = pi sigma^2/4 in
    2D, pi sigma^3/6 in 3D). 0 is the dilute (Boltzmann) gas, chi = 1; a
    value in [1e-100, close packing) (0.9069 in 2D, 0.7405 in 3D) is an
    Enskog gas whose density follows from eta and whose collision rates
    carry the contact value chi(eta). chi only rescales time.
density : float, default 1.0
    Number density n, in [1e-100, 1e100], with n sigma^(d-1) in the same
    range; ignored when ``packing_fraction`` > 0.
diameter : float, default 1.0
    Particle diameter sigma (the unit of length), in [1e-100, 1e100].
mass : float, default 1.0
    Particle mass m, in [1e-100, 1e100].""",
    "clock": """\
clock : {"mean", "poisson"}, default "mean"
    How time advances between candidate collisions of the DSMC: by the
    mean waiting time of the majorant process ("mean": the same law of the
    state sequence, less noise in t) or by exponential waiting times
    ("poisson").""",
    "checkpoint": """\
checkpoint : str or os.PathLike or None, default None
    A file for checkpoints, written every ``checkpoint_every`` seconds
    and when the run is interrupted (its folder must exist and be
    writable); `resume` continues the run from it bit for bit. None: no
    checkpoints.""",
    "checkpoint_every": """\
checkpoint_every : float or None, default None
    Seconds of wall time between checkpoints, finite and > 0; only with
    ``checkpoint``. None: 300.""",
    "progress": """\
progress : bool or callable or None, default None
    True: a progress bar on stderr; a callable: called with the fraction
    of the run done (a float in [0, 1], last 1.0) about every 0.2 s, and an
    exception it raises stops the run like Ctrl-C and is raised; None or
    False: nothing.""",
    "document": """\
Parameters
----------
d : dict
    The study's JSON document with its tables as numpy arrays (made by the
    study's function and by `resume`, not by hand).

Attributes
----------
command, version : str
    The command of the study ("tail", "cool", "md" or "phase") and the
    package's version that made the result.""",
    "timing": """\
timing : Record
    ``wall_seconds``, ``collisions_per_second``, ... (not reproducible).""",
    "raises": """\
Raises
------
ValueError
    Bad input: a value outside its range (the message names the
    parameter and the range), NaN or infinity, an unknown word,
    inconsistent arguments, a checkpoint folder that does not exist, a run
    larger than the machine's memory. The same message as the command's
    where the command makes the same check.
TypeError
    A value of the wrong type (the message names the parameter) or an
    unknown keyword argument.
RuntimeError
    The run could not be completed (e.g. its analysis failed or no
    checkpoint could be written at its end).
KeyboardInterrupt
    Ctrl-C stopped the run (after the checkpoint, with
    ``checkpoint``).""",
}

_F = TypeVar("_F", bound=Callable[..., Any])


def _shared(fn: _F) -> _F:
    """Replaces each line ``{name}`` of ``fn``'s docstring by
    ``_SHARED[name]``, indented as the line."""

    def put(m: "re.Match[str]") -> str:
        indent = m.group(1)
        return "\n".join(indent + line if line else line for line in _SHARED[m.group(2)].split("\n"))

    fn.__doc__ = re.sub(r"^( *)\{(\w+)\}$", put, fn.__doc__ or "", flags=re.M)
    return fn


class Estimate:
    """
    A value with its standard error (one sigma).

    Every estimate of a result (``a2``, ``haff_a``, a fitted slope, ...) is
    an Estimate; it unpacks as ``value, stderr = est``. NaN stands for a
    number that does not exist (JSON null), e.g. the error of a quantity
    that is exact by construction.

    Parameters
    ----------
    value : float
        The estimate, in the units of the quantity.
    stderr : float
        Its standard error (one sigma), in the same units; NaN where none
        exists.

    Attributes
    ----------
    value : float
        The estimate.
    stderr : float
        Its standard error.

    See Also
    --------
    Record : The results whose fields these are.

    Examples
    --------
    >>> from granular import Estimate
    >>> a = Estimate(1.7883, 0.0002)
    >>> value, stderr = a
    >>> a
    Estimate(1.7883 ± 0.0002)
    >>> a.to_dict()
    {'value': 1.7883, 'stderr': 0.0002}
    """

    __slots__ = ("value", "stderr")

    def __init__(self, value: float, stderr: float) -> None:
        self.value = value
        self.stderr = stderr

    def to_dict(self) -> Dict[str, float]:
        """
        Return the estimate as a dict, as in the JSON document.

        The inverse of the JSON's ``{"value": v, "stderr": s}`` (with NaN
        where the JSON has null).

        Returns
        -------
        dict
            ``{"value": value, "stderr": stderr}``, floats.

        See Also
        --------
        Record.to_dict : The whole result as plain data.

        Examples
        --------
        >>> from granular import Estimate
        >>> Estimate(0.0475, 0.0001).to_dict()
        {'value': 0.0475, 'stderr': 0.0001}
        """
        return {"value": self.value, "stderr": self.stderr}

    def __iter__(self):
        return iter((self.value, self.stderr))

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Estimate) and tuple(self) == tuple(other)

    def __repr__(self) -> str:
        return f"Estimate({self.value!r} ± {self.stderr!r})"


class Record:
    """
    A result or a part of one, with attribute access to its fields.

    A field is a nested Record, a numpy array (the tables), a number, a
    string, a list or None; a field ``{"value": v, "stderr": s}`` is
    returned as an `Estimate`. ``r.name`` and ``r["name"]`` are the same,
    ``"name" in r`` tests for a field, and `to_dict` gives plain data (for
    ``json``, pandas).

    Parameters
    ----------
    d : dict
        The fields by name (a JSON document with numpy arrays), kept without
        a copy.

    See Also
    --------
    HcsResult, CoolResult, MdResult, PhaseResult : The results of the studies.

    Examples
    --------
    >>> from granular import Record
    >>> r = Record({"fit": {"haff_a": {"value": 0.43, "stderr": 0.01}, "t_min": 0.3}})
    >>> r.fit.haff_a
    Estimate(0.43 ± 0.01)
    >>> r["fit"]["t_min"], "fit" in r, list(r.keys())
    (0.3, True, ['fit'])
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
        return _wrap(v, _field_types(type(self)).get(name, Record))

    def __getitem__(self, name: str) -> Any:
        return _wrap(self._d[name], _field_types(type(self)).get(name, Record))

    def __contains__(self, name: str) -> bool:
        return name in self._d

    def keys(self):
        """
        Return the names of the fields.

        In the order of the JSON document.

        Returns
        -------
        KeysView of str
            The field names.

        See Also
        --------
        Record.to_dict : The fields as plain data.

        Examples
        --------
        >>> from granular import Record
        >>> r = Record({"a2": {"value": 0.05, "stderr": 0.001}, "version": "0.3.0"})
        >>> list(r.keys())
        ['a2', 'version']
        """
        return self._d.keys()

    def __dir__(self):
        return list(self._d) + ["to_dict", "keys"]

    def to_dict(self) -> Dict[str, Any]:
        """
        Return a deep copy of the fields as plain data.

        Dicts, lists, numbers, strings, None and numpy arrays, as the JSON
        document (with the tables as arrays); changing the copy leaves the
        record as it is.

        Returns
        -------
        dict
            The fields; an estimate is ``{"value": v, "stderr": s}``
            (None where the JSON has null).

        See Also
        --------
        Estimate.to_dict : One estimate as a dict.

        Examples
        --------
        >>> from granular import Record
        >>> r = Record({"a2": {"value": 0.05, "stderr": 0.001}})
        >>> d = r.to_dict()
        >>> d["a2"]["value"] = 1.0
        >>> r.a2.value
        0.05
        """
        return copy.deepcopy(self._d)

    def __repr__(self) -> str:
        return f"{type(self).__name__}({', '.join(self._d)})"


def _nan(x: Any) -> Any:
    return float("nan") if x is None else x


def _wrap(v: Any, record: Type[Record]) -> Any:
    if isinstance(v, dict):
        if set(v) == {"value", "stderr"}:
            return Estimate(_nan(v["value"]), _nan(v["stderr"]))
        return record(v)
    return v


_FIELD_TYPES: Dict[type, Dict[str, Type[Record]]] = {}


def _field_types(cls: type) -> Dict[str, Type[Record]]:
    """The Record class of each field that ``cls`` annotates as one (a
    nested result, Optional or not): ``r.phi`` is the `PhiArrays` that the
    annotation says."""
    known = _FIELD_TYPES.get(cls)
    if known is None:
        known = {}
        for name, hint in typing.get_type_hints(cls).items():
            for c in (hint, *typing.get_args(hint)):
                if isinstance(c, type) and issubclass(c, Record):
                    known[name] = c
                    break
        _FIELD_TYPES[cls] = known
    return known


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
    """The local slopes -d ln f~ / d sqrt(z) of the tail at the bin centres z."""

    z: F64
    slope: F64
    """-d ln f~ / d sqrt(z)."""
    stderr: F64


class DeepTail(Record):
    """The deep-tail sampler's result: its phi(z) table and how far it resolves."""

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
    """The tail's asymptote from windows in c = sqrt(z), with its total error."""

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
    """The high-energy tail: the local window fit and the asymptote (quote the asymptote)."""

    kind: Optional[str]
    z_min: Optional[float]
    z_max: Optional[float]
    points: Optional[int]
    """Bins in the window fit."""
    slope: Estimate
    """The window fit's slope (local, statistical error only)."""
    intercept: Estimate
    exponent: Estimate
    slope_3_2: Estimate
    chi2_per_dof: Optional[float]
    asymptote: Asymptote
    """The asymptote, or a record with its ``error``."""


class CoolTrace(Record):
    """The replica-averaged trace of a cooling run (shape (samples + 1,))."""

    t: F64
    collisions_per_particle: F64
    temperature: F64
    temperature_stderr: F64
    a2: F64
    a2_stderr: F64


class MdTrace(Record):
    """The temperature trace of an MD run (one entry per sample)."""

    t: F64
    temperature: F64
    collisions_per_particle: F64
    collisions: U64
    events: U64


class MdState(Record):
    """The final state of an MD run."""

    positions: F64
    """Shape (N, d), by particle id."""
    velocities: F64
    """Shape (N, d)."""
    particle_collisions: U64
    window_collisions: U64


class PhaseTable(Record):
    """The points of a phase sweep as columns."""

    restitution: F64
    one_minus_r: F64
    control: F64
    window: F64
    confidence: F64
    phase: List[str]
    """"gas", "cluster" or "collapse"; the points, then the elastic controls."""


@_shared
class HcsResult(Record):
    """
    Result of `estimate`: the document of ``granular tail --json``.

    The steady state's Sonine coefficients, cooling rates, phi(z) with
    batch-means errors, the tail fit and its asymptote, each estimate with
    its standard error, and the tables as numpy arrays. Units are those of
    the gas (n, sigma, m as given, default 1; k_B = 1): T in energy, times
    in the units they define; z = E/T is dimensionless.

    {document}
    parameters : Record
        Every input that determines the numbers (with the derived ``chi``
        and the ``bins``); with ``version`` it fixes the result bit for bit.
    partial : bool
        False (True only in the partial documents of the command).
    samples : Record
        ``collisions`` (sampled, all replicas), ``collisions_per_particle``,
        ``snapshots``, ``z_values`` (sampled values of z), ``blocks``,
        ``candidates``.
    a2, a3 : Estimate
        Sonine coefficients (block jackknife; the Maxwell model: robust
        truncated moments with a Hill tail), dimensionless.
    a2_moments : Estimate
        a2 from the plain moments (equal to ``a2`` for hard spheres).
    sonine_method : Record
        ``kind`` "moments" or "hill-tail" (with ``z_cut``).
    haff_a : Estimate
        Haff's constant A = zeta/sqrt(T) of dT/dt = -A T^(3/2), measured
        directly (no fit), in 1/(sqrt(T) time); NaN for the Maxwell model.
    haff_a_reduced : Estimate
        A / (n chi sigma^(d-1)), a pure number for m = 1.
    zeta_over_omega : Estimate
        Cooling rate per collision per particle, -d ln T/d tau.
    omega_over_sqrt_t : Estimate
        Collisions per particle per unit time over sqrt(T); NaN for the
        Maxwell model.
    temperature : Estimate
        White noise: the steady T; the scaled HCS: the held T0 (stderr 0).
    zeta_t, injection : Estimate
        White noise: zeta T from the measured dissipation and (2/d) times
        the injected power per particle (both m xi0^2 in the steady state);
        NaN for the scaled HCS.
    tail : Record
        The fit of the tail: ``kind`` ("exponential" or "power-law"),
        ``z_min``, ``z_max`` (the window in z), ``points``,
        ``chi2_per_dof``, ``intercept``, ``slope`` (beta of
        ln f~ = c0 - beta sqrt(z), hard spheres), ``exponent`` (a of
        f~ ~ c^-(d+a), the Maxwell model), ``slope_3_2`` (white noise), each
        an Estimate; or ``error``. ``tail.asymptote``: beta, beta' or a
        extrapolated beyond the turning point of the local slope, of the
        deep phi if there is one: ``value``, ``stat_err``, ``sys_err``,
        ``total_err``, ``converged`` (bool), ``summary`` (str), ``checks``,
        ``windows``, ``theory``, ...; or ``error``.
    depth : Record
        ``z`` and ``phi`` of the smallest phi resolved to ``max_rel_error``
        (10 %).
    phi : Record
        The phi(z) table, arrays of shape (n,), one entry per non-empty bin
        in increasing z: ``z_lo``, ``z_hi`` (bin edges), ``z`` (mean of the
        samples in the bin), ``count`` (uint64, samples), ``phi`` (bin
        average; ``sum(phi * (z_hi - z_lo)) == 1``), ``stderr``,
        ``reduced`` (f~ = Gamma(d/2) phi / z^(d/2-1)), ``reduced_stderr``,
        ``maxwell`` (bin average of phi_M), ``ratio_to_maxwell``,
        ``ratio_stderr``; float64 but ``count``.
    local_slope : Record
        Arrays ``z``, ``slope``, ``stderr`` of shape (m,): the local slope
        -d ln f~/d sqrt(z).
    deep : Record or None
        None without the deep sampler; else its ``phi`` (the columns of
        ``phi``), ``levels`` (``z``: the splitting levels, float64 array),
        ``tracers``, ``stationary`` (bool) and ``stationarity``, ``overlap``
        with the direct phi, ``short_blocks`` (True if the deep blocks are
        shorter than four relaxation times: errors then possibly
        underestimated), ``min_resolved_phi``, ``z_max_resolved``, ....
    theory : Record
        Kinetic theory at the same parameters: ``a2_vne``, ``a2``, ``a3``,
        ``haff_a``, ``zeta_over_omega``, ``tail_slope``, ``tail_exponent``,
        ``temperature``, ``mu2_measured``, ... (None where none applies).
    {timing}

    See Also
    --------
    estimate : The study that makes it.

    Examples
    --------
    >>> import granular
    >>> r = granular.estimate(2, 0.9, particles=500, replicas=2, collisions=20, blocks=4)
    >>> r.command, r.parameters.dim, type(r.a2).__name__
    ('tail', 2, 'Estimate')
    >>> r.phi.count.dtype, r.phi.z.dtype
    (dtype('uint64'), dtype('float64'))
    """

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


@_shared
class CoolResult(Record):
    """
    Result of `cool`: the document of ``granular cool --json``.

    The replica-averaged trace T(t), a2(t) as numpy arrays and Haff's law
    fitted to it, with errors from the scatter of the replicas' fits. Units
    are those of the gas (n, sigma, m as given, default 1; k_B = 1).

    {document}
    parameters : Record
        Every input that determines the numbers (``init``, ``stop``, ...).
    fit : Record or None
        Haff's law fitted to T^(-1/2) = T0^(-1/2) + (A/2) t: ``haff_a`` (A in
        1/(sqrt(T) time); NaN for the Maxwell model), ``t0_temperature``
        (NaN when the window starts too late to resolve T0, e.g. in a long
        run), ``t0_inv_sqrt`` (the intercept T0^(-1/2), reported even then;
        NaN for the Maxwell model), ``cooling_rate`` (gamma of ln T = ln T0 - gamma t, the Maxwell model
        only) as Estimates, ``t_min``, ``t_max`` (the fit window in time),
        ``error_kind`` ("replica-scatter", or with one replica
        "increments-jackknife-single-trace"), ``a2_window``, ``a3_window``
        (measured a2, a3 over the window, Estimates). None if the fit
        failed.
    fit_error : str or None
        Why the fit failed (None if it did not).
    theory : Record
        ``haff_a`` (first Sonine order with the measured a2, a3),
        ``haff_a_vne``, ``a2`` (van Noije–Ernst; the Maxwell model: exact),
        ``cooling_rate`` (the Maxwell model: exact).
    partial : bool
        False (True only in the partial documents of the command).
    samples : Record
        ``collisions``, ``candidates``.
    trace : Record
        Arrays of shape (samples + 1,), float64, at the sample points from
        t = 0: ``t`` (time), ``collisions_per_particle``, ``temperature``
        and ``temperature_stderr`` (replica mean of T and its error),
        ``a2``, ``a2_stderr``.
    {timing}

    See Also
    --------
    cool : The study that makes it.

    Examples
    --------
    >>> import granular
    >>> c = granular.cool(particles=500, replicas=2, collisions=5, samples=10)
    >>> c.command, c.fit_error, float(c.trace.t[0]), c.trace.t.shape
    ('cool', None, 0.0, (11,))
    """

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


@_shared
class PhaseResult(Record):
    """
    Result of `phase`: the document of ``granular phase --json``.

    The grid points classified as gas, cluster or collapse in each
    observation window, the fitted boundaries 1 - r = C X^p, and a table of
    the points as numpy arrays. X = rho L a^(d-1) (number density × box side
    × particle radius^(d-1)) is dimensionless.

    {document}
    parameters : Record
        ``preset``, ``grid`` (dim, packing fraction, restitutions, controls,
        replicas, windows, ...), ``thresholds``, ``bootstrap``.
    points : list of dict
        One per inelastic grid point and window: ``restitution``,
        ``one_minus_r``, ``control`` (X), ``particles``, ``box`` (side),
        ``window`` (collisions per particle), ``phase`` ("gas", "cluster"
        or "collapse"), ``confidence`` (fraction of replicas), ``replicas``
        (counts per phase), ``order`` (the order parameters' replica means,
        each ``{"value": v, "stderr": s}``); plain dicts, as
        ``p.points[0]["phase"]``.
    boundaries : Record
        The longest window's boundary fits ``gas_cluster`` and
        ``cluster_collapse`` (``exponent`` p and ``prefactor`` C as
        Estimates, ``paper_exponent``, ``sigmas_from_paper``; None where a
        boundary could not be fitted, see ``notes``).
    boundaries_by_window : list of dict
        The same for every window.
    long_time : Record
        The long-time limit of each boundary's exponent, ``gas_cluster`` and
        ``cluster_collapse``: p(tau) = p_inf + b/tau fitted over the windows,
        with its statistical and systematic errors and ``converged``.
    threshold_sensitivity : list of dict
        The boundary exponents under varied classification thresholds.
    stalled : Record
        Runs whose gas stopped colliding: ``runs`` (their number),
        ``treatment`` (how the fits treat them) and ``where`` (each run).
    controls : Record
        ``elastic`` (the points at r = 1) and ``linear_stability`` (the
        shear-instability line).
    runs : list of dict
        Every run and window with its order parameters.
    samples : Record
        ``runs``, ``collisions``.
    partial : bool
        False (True only in the partial documents of the command).
    {timing}
    table : Record
        The points, then the elastic controls, as arrays of shape (k,):
        ``restitution``, ``one_minus_r``, ``control``, ``window``,
        ``confidence`` (float64), and ``phase``, a list of k str.

    See Also
    --------
    phase : The study that makes it.

    Examples
    --------
    >>> import granular
    >>> p = granular.phase(points=1, collisions=8, bootstrap=20)
    >>> p.points[0]["phase"] in ("gas", "cluster", "collapse")
    True
    >>> len(p.table.phase) == len(p.points) + len(p.controls.elastic)
    True
    """

    command: str
    version: str
    parameters: Record
    points: List[Record]
    boundaries: Optional[Record]
    boundaries_by_window: List[Record]
    long_time: Record
    threshold_sensitivity: List[Record]
    stalled: Record
    controls: Record
    runs: List[Record]
    samples: Record
    partial: bool
    timing: Record
    table: PhaseTable


@_shared
class MdResult(Record):
    """
    Result of `md`: the document of ``granular md --json``.

    The event-driven run's counters, the trace T(t) and the final state as
    numpy arrays, and Haff's law fitted on the window where the gas stayed
    homogeneous. Units: m = 1, lengths in the unit of ``radius`` (particle
    radius a, sigma = 2a), T = m <|v|^2>/d, times in a/sqrt(T/m) for T = 1.

    {document}
    parameters : Record
        Every input that determines the numbers (with ``container_size``:
        ``box_side`` or ``container_radius``).
    collisions, events : int
        Pair collisions and events of the run.
    time, collisions_per_particle, temperature : float
        At the end of the run.
    counters : Record
        ``wall_collisions``, ``cell_crossings``, ``tc_elastic``, ``virial``,
        ``energy_loss``, ....
    fit : Record
        The Haff fit on the homogeneous window: ``regime`` ("homogeneous"
        or "departed"), ``departure_time``, ``haff_a`` and ``haff_a_total``
        (A in 1/(sqrt(T) time), statistical and total error), ``t0``,
        ``t_min``, ``t_max``, ``late_fit``, ``theory`` (Enskog A and the
        comparisons; in the periodic box ``theory.causes``: the two
        factors with the measured a2, the flow-mode energy ``flow``, the
        colliding pairs' ``pair_dot`` and the measured ``cause`` in
        words), ...; or ``error`` (a thermal wall, a short run).
    collision_concentration : Record
        ``share`` of the collisions taken by the ``top_fraction`` of the
        particles over the last ``window_collisions_per_particle``.
    collapse : Record
        ``detected`` (bool), ``message``, ``time``.
    radial_profile : list of dict
        The circle's shells: ``r_inner``, ``r_outer``, ``density``,
        ``packing_fraction``, ``temperature`` (empty for the box).
    pressure : Record or None
        Virial pressure and compressibility over the fit window.
    capped : bool
        True if ``collisions`` ended a run given ``t_end``.
    partial : bool
        True if an inelastic collapse ended the run early.
    bytes_per_particle : float
        The run's memory per particle.
    {timing}
    trace : Record
        Arrays of shape (k,) at the sample points from t = 0: ``t``,
        ``temperature``, ``collisions_per_particle`` (float64),
        ``collisions``, ``events`` (uint64).
    state : Record
        The final state by particle id: ``positions`` and ``velocities`` of
        shape (N, d) (float64; the box [0, L)^d, the circle or sphere
        centred at 0), ``particle_collisions`` (N,) and ``window_collisions``
        (N,) (uint64: collisions of each particle, all and in the last
        ``snapshot_window`` collisions per particle).

    See Also
    --------
    md : The study that makes it.

    Examples
    --------
    >>> import granular
    >>> m = granular.md(2, container="box", particles=100, packing_fraction=0.1,
    ...                 collisions=5)
    >>> m.command, m.state.particle_collisions.shape
    ('md', (100,))
    >>> int(m.state.particle_collisions.sum()) == 2 * m.collisions   # two per pair
    True
    """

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
    raise TypeError(
        f"invalid progress = {progress!r}: must be None, True, False or a callable(fraction)"
    )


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
    raise TypeError(f"invalid deep = {deep!r}: must be None, True, False or a dict of options")


def defaults(study: str) -> Dict[str, Any]:
    """
    Return the defaults of a study's inputs.

    The library's defaults, the same as the command's (``granular tail
    --help`` and so on): what a keyword argument of the study's function
    that is not given (or None) takes.

    Parameters
    ----------
    study : {"estimate", "cool", "md", "phase"}
        The function whose defaults to list ("tail" is "estimate").

    Returns
    -------
    dict
        The default of each keyword argument by name (numbers, strings,
        bools). None means the study chooses: e.g. ``collisions`` of
        "estimate" is 3000 (1000 with the deep sampler), ``threads`` all
        cores, ``dim`` of "phase" 2.

    Raises
    ------
    ValueError
        An unknown study.
    TypeError
        ``study`` is not a str.

    See Also
    --------
    estimate, cool, md, phase : The studies.

    Examples
    --------
    >>> import granular
    >>> d = granular.defaults("estimate")
    >>> d["dim"], d["restitution"], d["particles"], d["collisions"]
    (3, 0.5, 20000, None)
    >>> granular.defaults("md")["container"]
    'circle'
    """
    return _granular.defaults(study)


@_shared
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
) -> HcsResult:
    """
    Estimate the steady state of a granular gas by exact DSMC.

    The scaled homogeneous cooling state (``drive="none"``, the default) or
    the white-noise driven steady state (``drive="white-noise"``) of
    inelastic hard spheres (d = 3) or disks (d = 2), or of the inelastic
    Maxwell model: the Sonine coefficients a2, a3, Haff's constant
    A = zeta/sqrt(T) and zeta/omega (measured directly, no fit), phi(z) of
    z = E/T with batch-means errors far into the tail, the tail fit and its
    asymptote, each beside kinetic theory. ``deep`` adds the rare-event
    sampler of the deep tail (weighted tracers split on energy levels, phi
    to 1e-15 and below). This is ``granular tail`` with the same inputs and
    defaults (`defaults`) and the same numbers, bit for bit. An argument
    not given (or None) takes the default shown.

    Parameters
    ----------
    dim : int, default 3
        Spatial dimension: 2 (hard disks) or 3 (hard spheres).
    restitution : float, default 0.5
        Normal restitution coefficient r, in (0, 1] (1: elastic).
    model : {"hard-sphere", "maxwell"}, default "hard-sphere"
        Collision model: inelastic hard spheres, or the inelastic Maxwell
        model at the Maxwellian hard-sphere collision frequency omega0(T0)
        (exact results, a power-law tail).
    drive : {"none", "scaled", "white-noise"}, default "none"
        "none" or "scaled": the scaled homogeneous cooling state (T held at
        T0 by an exact rescaling); "white-noise": the white-noise
        thermostat's steady state.
    precision : {"quick", "standard", "deep"} or None, default None
        Sets ``particles`` × ``replicas`` × ``collisions`` where they are
        not given: "quick" 10000 × 4 × 400 (seconds), "standard"
        20000 × 4 × 3000 (the defaults), "deep" 50000 × 8 × 4000. None: the
        defaults.
    seed : int, default 1
        Random seed, in [0, 2**64 - 1]; replica k draws from stream k.
    {threads}
    particles : int, default 20000
        Particles per replica, in [100, 2**32] (and within the machine's
        memory: about 32 d bytes each).
    replicas : int, default 4
        Independent replicas, in [1, 4096]; their blocks are merged.
    collisions : float or None, default None
        Sampled collisions per particle per replica after the warm-up, in
        (0, 1e9]. None: 3000, or 1000 with ``deep``.
    warmup : float, default 50.0
        Warm-up collisions per particle (not sampled), in [0, 1e9].
    snapshot_interval : float, default 1.0
        Collisions per particle between snapshots of z, in
        [0.001, collisions], with collisions/snapshot_interval + 1 snapshots
        per replica between 2 × ``blocks`` and 1e8.
    blocks : int, default 16
        Batch-means blocks per replica, in [2, 100000] (each block should
        span many correlation times, >= 50 collisions per particle).
    bin_width : float, default 0.1
        Histogram bin width in sqrt(z), in [0.001, 2]: uniform in sqrt(z) up
        to z = 1e4 (hard spheres) or 400 (the Maxwell model), then 40 bins
        per decade of z.
    z_min : float or None, default None
        Lower end of the tail-fit window in z, finite and >= 0. None:
        automatic (where the local slope approaches its asymptote).
    z_max : float or None, default None
        Upper end of the tail-fit window in z, finite and > ``z_min``.
        None: the end of the significant bins.
    {gas}
    temperature : float, default 1.0
        Initial temperature T0, in [1e-100, 1e100]; the scaled HCS holds
        T = T0.
    {clock}
    xi0_squared : float or None, default None
        White-noise strength xi0^2 (velocity^2 per time; the steady state
        has zeta T = m xi0^2), finite and > 0; only with
        ``drive="white-noise"``. None: the value that gives T ≈ T0 (van
        Noije–Ernst a2).
    kick_interval : float, default 0.25
        Mean free times between the white-noise kicks, in (0, 1] (the
        splitting error is of this order); used with ``drive="white-noise"``.
    deep : bool or dict or None, default None
        The deep-tail sampler: True (its defaults) or a dict of its options,
        each optional: ``depth`` (the phi to resolve, in [1e-300, 0.01],
        default 1e-15), ``tracers`` (root tracers per replica, in
        [10, particles], default 1000 or particles if fewer), ``levels`` ("auto", "none": plain
        tracers, or a list of increasing z), ``split`` (weight ratio between
        levels, in [2, 100], default 4), ``partner_z`` ("auto", "off" or a
        z > 0), ``pilot`` (collisions per particle of each pilot stage, in
        [5, 1e6], default 40), ``warmup`` (after the pilots, in [0, 1e9];
        default automatic), ``max_population`` (a cap on the tracers, in
        [1, 1000] × tracers × (levels + 1), default 16). None or False:
        direct sampling only.
    {checkpoint}
    {checkpoint_every}
    {progress}

    Returns
    -------
    HcsResult
        The document of ``granular tail --json`` with its tables as numpy
        arrays; every field is listed in `HcsResult`. Among them: ``a2``,
        ``a3`` (dimensionless), ``haff_a`` (A in 1/(sqrt(T) time)) and
        ``zeta_over_omega``, each an `Estimate`; ``phi``, arrays of shape
        (n,) over the n non-empty bins (``z``, ``phi``, ``stderr``,
        ``reduced``, ``maxwell``, ...); ``tail`` (the fit and its
        ``asymptote``); ``deep`` (None without ``deep``); ``theory``.

    {raises}

    See Also
    --------
    cool : Free cooling and the Haff fit, without the rescaling.
    resume : Continue a run from its checkpoint.
    defaults : The defaults of every argument.

    Examples
    --------
    A small run (a few milliseconds; ``precision="quick"`` for results):

    >>> import numpy as np, granular
    >>> r = granular.estimate(3, 0.5, particles=1000, replicas=2, collisions=40,
    ...                       blocks=4, seed=1)
    >>> a = r.haff_a                         # A = zeta/sqrt(T), an Estimate
    >>> print(f"A = {a.value:.2f} ± {a.stderr:.2f}, theory {r.theory.haff_a:.2f}")
    A = 1.81 ± 0.02, theory 1.79
    >>> r.phi.z.shape == r.phi.phi.shape == r.phi.stderr.shape
    True
    >>> round(float(np.sum(r.phi.phi * (r.phi.z_hi - r.phi.z_lo))), 12)
    1.0
    """
    spec = _given(
        dim=dim, restitution=restitution, model=model, drive=drive, seed=seed,
        threads=threads, particles=particles, replicas=replicas, collisions=collisions,
        warmup=warmup, snapshot_interval=snapshot_interval, blocks=blocks,
        bin_width=bin_width, z_min=z_min, z_max=z_max, packing_fraction=packing_fraction,
        density=density, diameter=diameter, mass=mass, temperature=temperature, clock=clock,
        xi0_squared=xi0_squared, kick_interval=kick_interval, deep=_deep(deep),
        precision=precision,
    )
    return HcsResult(
        _granular.run(
            "estimate",
            spec,
            checkpoint=checkpoint,
            checkpoint_every=checkpoint_every,
            progress=_progress(progress),
        )
    )


@_shared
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
) -> CoolResult:
    """
    Run free cooling by exact DSMC and fit Haff's law.

    Independent replicas of a homogeneous gas cool freely from a
    Maxwellian (or uniform) start; T(t) and a2(t) are averaged over the
    replicas at equally spaced sample points, and Haff's law is fitted to
    T^(-1/2) = T0^(-1/2) + (A/2) t (exactly linear) on a window where the
    gas has reached its homogeneous cooling state; the error of A is the
    scatter of the replicas' fits over sqrt(K). For the Maxwell model the
    fit is ln T = ln T0 - gamma t. This is ``granular cool`` with the same
    inputs and defaults (`defaults`) and the same numbers, bit for bit. An
    argument not given (or None) takes the default shown.

    Parameters
    ----------
    dim : int, default 2
        Spatial dimension: 2 (hard disks) or 3 (hard spheres).
    restitution : float, default 0.9
        Normal restitution coefficient r, in (0, 1] (1: elastic).
    model : {"hard-sphere", "maxwell"}, default "hard-sphere"
        Collision model: inelastic hard spheres, or the inelastic Maxwell
        model at the Maxwellian collision frequency omega0(T0) (exponential
        cooling, exact).
    particles : int, default 100000
        Particles per replica, in [2, 2**32] (and within the machine's
        memory: about 32 d bytes each).
    replicas : int, default 4
        Independent replicas, in [1, 4096]; the error bars are their scatter
        (one replica: the least-squares error of its trace, marked so).
    init : {"maxwell", "uniform"}, default "maxwell"
        Initial velocities: Maxwellian at ``temperature``, or uniform in the
        cube [-v0, v0]^d (the paper's start, T0 = m v0^2/3).
    v0 : float, default 1.0
        Half edge of the initial velocity cube (``init="uniform"``), in
        [1e-50, 1e50].
    temperature : float, default 1.0
        Initial temperature T0 (``init="maxwell"``), in [1e-100, 1e100].
    t_end : float or None, default None
        Stop at this time (samples equally spaced in time), finite and > 0;
        not with ``collisions``.
    collisions : float or None, default None
        Stop after this many collisions per particle (samples equally
        spaced in collisions), in (0, 1e9]. None: 50 unless ``t_end`` is
        given.
    samples : int, default 100
        Sample intervals, in [2, 1000000] (samples + 1 points from t = 0).
    fit_start : float or None, default None
        Start of the Haff-fit window in time, finite and >= 0. None:
        automatic (where the local slope of T^(-1/2) has stabilised).
    fit_end : float or None, default None
        End of the Haff-fit window in time, finite and > ``fit_start``;
        with ``t_end`` the window must hold at least 3 sample times. None:
        the end of the run.
    {gas}
    seed : int, default 1
        Random seed, in [0, 2**64 - 1]; replica k draws from stream k.
    {threads}
    {clock}
    {checkpoint}
    {checkpoint_every}
    {progress}

    Returns
    -------
    CoolResult
        The document of ``granular cool --json`` with its trace as numpy
        arrays; every field is listed in `CoolResult`. Among them: ``fit``
        (``haff_a``: A in 1/(sqrt(T) time), ``t0_temperature``, as
        `Estimate`; None if the fit failed, then ``fit_error``); ``trace``,
        arrays of shape (samples + 1,) (``t``, ``temperature``,
        ``temperature_stderr``, ``a2``, ...); ``theory`` (``haff_a`` of
        kinetic theory).

    {raises}

    See Also
    --------
    estimate : The scaled homogeneous cooling state, A without a fit.
    md : Cooling by event-driven MD, with space.
    resume : Continue a run from its checkpoint.

    Examples
    --------
    >>> import granular
    >>> c = granular.cool(3, 0.9, particles=2000, replicas=2, collisions=10,
    ...                   samples=20, seed=1)
    >>> c.trace.t.shape, c.trace.temperature.shape     # samples + 1 points
    ((21,), (21,))
    >>> bool(c.trace.temperature[-1] < c.trace.temperature[0])
    True
    >>> a = c.fit.haff_a                     # A of dT/dt = -A T^(3/2)
    >>> bool(abs(a.value - c.theory.haff_a) < 0.1 * c.theory.haff_a)
    True
    """
    spec = _given(
        dim=dim, restitution=restitution, model=model, particles=particles,
        replicas=replicas, init=init, v0=v0, temperature=temperature, t_end=t_end,
        collisions=collisions, samples=samples, fit_start=fit_start, fit_end=fit_end,
        packing_fraction=packing_fraction, density=density, diameter=diameter, mass=mass,
        seed=seed, threads=threads, clock=clock,
    )
    return CoolResult(
        _granular.run(
            "cool",
            spec,
            checkpoint=checkpoint,
            checkpoint_every=checkpoint_every,
            progress=_progress(progress),
        )
    )


@_shared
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
) -> MdResult:
    """
    Run event-driven MD of inelastic hard disks or spheres.

    The paper's system by default: 5000 disks of radius a = 1 in a circle
    at packing fraction 50/169 with an elastic wall, r = 0.999, velocities
    uniform in [-1, 1]^d, up to t = 1e4; or a sphere, a thermal wall, or the
    periodic box (the homogeneous cooling state until it clusters). The TC
    model (``tc``) prevents inelastic collapse. Haff's law is fitted on the
    window where the gas stays homogeneous and compared with Enskog theory.
    This is ``granular md`` with the same inputs and defaults (`defaults`)
    and the same numbers, bit for bit (one sequential run: no threads).
    Units: m = 1, lengths in units of the radius given (default a = 1,
    sigma = 2a), T = m <|v|^2>/d. An argument not given (or None) takes the
    default shown.

    Parameters
    ----------
    dim : int, default 2
        Spatial dimension: 2 (disks) or 3 (spheres).
    container : {"circle", "box"}, default "circle"
        A circle (d = 2) or sphere (d = 3) with a wall, or the periodic
        square or cube.
    wall : {"elastic", "thermal"}, default "elastic"
        The wall of the circle: specular, or diffuse re-emission with the
        Maxwellian flux at ``wall_temperature`` (not with the box).
    wall_temperature : float, default 1.0
        Temperature of the thermal wall, finite and > 0.
    particles : int, default 5000
        Number of particles N, in [2, 4294967293] (and within the machine's
        memory: about 500 bytes each).
    packing_fraction : float or None, default None
        Packing fraction eta = N (a/R)^d (circle) or N v_p/L^d (box), below
        0.78 (d = 2) or 0.52 (d = 3); not with ``container_radius``. None:
        from ``container_radius``, else 50/169.
    container_radius : float or None, default None
        Radius R of the circle or sphere, at least sigma = 2a (circle only).
        None: from ``packing_fraction``.
    radius : float, default 1.0
        Particle radius a (the unit of length), in [1e-100, 1e100].
    restitution : float, default 0.999
        Normal restitution coefficient r, in (0, 1].
    tc : float, default 1e-05
        TC time t_c of Luding & McNamara, finite and >= 0 (0: off): a
        collision within t_c of a partner's previous one is elastic.
    init : {"uniform", "maxwell"}, default "uniform"
        Initial velocities: uniform in [-1, 1]^d (T0 = 1/3), or Maxwellian
        at ``temperature``.
    temperature : float, default 1/3
        Initial temperature of the Maxwellian start, finite and > 0
        (checked with either ``init``).
    t_end : float or None, default None
        End time, finite and > 0; samples log-spaced over three decades up
        to it. None: 1e4 unless ``collisions`` is given.
    collisions : float or None, default None
        Collisions per particle, finite and > 0: alone the end of the run
        (samples equally spaced in collisions), with ``t_end`` a cap.
    samples : int or None, default None
        Samples of T(t) besides t = 0, in [1, 1000000]. None: 100 with
        ``t_end``; with ``collisions`` alone 2 per collision per particle,
        within [100, 2000].
    fit_transient : float, default 5.0
        Collisions per particle skipped by the Haff fit at the start,
        finite and >= 0.
    departure_threshold : float, default 0.02
        Departure threshold epsilon of the homogeneous window, in (0, 1):
        the window ends at the first sample that no single Haff law fits to
        |T/T_Haff - 1| <= epsilon.
    snapshot_window : float, default 100.0
        Sliding window of the per-particle collision counters
        (``state.window_collisions``), in collisions per particle, finite
        and > 0.
    top_fraction : float, default 0.05
        Fraction of the most-colliding particles whose collision share is
        reported, in (0, 1].
    profile_bins : int, default 20
        Shells of the radial profile of the circle, >= 1.
    collapse_threshold : float, default 1000000.0
        Inelastic collapse is detected (and ends the run) when a particle's
        collision rate exceeds this, in units of sqrt(T/m)/sigma; finite and
        > 0.
    seed : int, default 1
        Random seed, in [0, 2**64 - 1].
    {checkpoint}
    {checkpoint_every}
    {progress}

    Returns
    -------
    MdResult
        The document of ``granular md --json`` with the trace and the final
        state as numpy arrays; every field is listed in `MdResult`. Among
        them: ``fit`` (``haff_a``, A in 1/(sqrt(T) time), an `Estimate`,
        and the ``regime``); ``trace``, arrays of shape (samples + 1,)
        (``t``, ``temperature``, ...); ``state.positions`` and
        ``state.velocities`` of shape (N, d).

    {raises}

    See Also
    --------
    cool : Free cooling by DSMC (no space, no clusters).
    phase : The phase diagram from many MD runs.
    resume : Continue a run from its checkpoint.

    Examples
    --------
    >>> import granular
    >>> m = granular.md(2, container="box", particles=200, packing_fraction=0.1,
    ...                 restitution=0.95, collisions=20, seed=1)
    >>> m.state.positions.shape, m.state.velocities.shape
    ((200, 2), (200, 2))
    >>> m.collisions_per_particle
    20.0
    >>> m.fit.regime, m.fit.haff_a.value > 0
    ('homogeneous', True)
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
        _granular.run(
            "md",
            spec,
            checkpoint=checkpoint,
            checkpoint_every=checkpoint_every,
            progress=_progress(progress),
        )
    )


@_shared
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
) -> PhaseResult:
    """
    Measure the granular phase diagram by event-driven MD.

    Cooling MD runs in a periodic box at fixed packing fraction over a grid
    of 1 - r (log-spaced in ``restitution_range``) and of the control
    parameter X = rho L a^(d-1) (log-spaced in ``control_range``; N and L
    grow together), ``replicas`` per point, each classified as gas, cluster
    or collapse at the end of every observation window (``windows``, in
    collisions per particle); the boundaries 1 - r = C X^p are fitted by
    logistic regression with bootstrap errors and compared with the paper's
    p = -2 and -1. ``preset`` sets what is not given. This is ``granular
    phase`` with the same inputs and defaults (`defaults`) and the same
    numbers, bit for bit. Ctrl-C stops the runs in flight within 2^16
    events (``KeyboardInterrupt``; a checkpoint reruns them from their
    start), while SIGINT has Python's default handler; with a handler of
    your own it is seen between batches of two runs per thread.

    Parameters
    ----------
    preset : {"standard", "quick", "full"}, default "standard"
        The grid where not given otherwise: "standard" a 6 × 5 grid,
        windows 50, 200 and 800, then adaptive rounds of points along both
        fitted boundaries (minutes); "quick" r in [0.5, 0.98], X in
        [1.5, 12], 4 × 4 points, 2 replicas, windows 25 and 100 (seconds);
        "full" r in [0.3, 0.99], X in [1, 30], 8 × 8 points, 3 replicas,
        windows 50, 200 and 800 (tens of CPU-minutes).
    dim : int or None, default None
        Spatial dimension, 2 or 3. None: 2.
    restitution_range : (float, float) or None, default None
        (LO, HI) of r with 0 < LO < HI < 1. None: the preset's.
    control_range : (float, float) or None, default None
        (LO, HI) of X with 0 < LO < HI, finite. None: the preset's.
    points : int or (int, int) or None, default None
        Grid points K (K × K) or (KR, KX) restitutions × controls, each in
        [1, 64]. None: the preset's.
    replicas : int or None, default None
        Runs per grid point, in [1, 1000]. None: the preset's.
    windows : sequence of float or None, default None
        Ends of the observation windows in collisions per particle,
        positive and strictly increasing. None: the preset's, or C/16, C/4
        and C with ``collisions`` C.
    collisions : float or None, default None
        Collisions per particle of every run, finite and > 0 (the last of
        the ``windows``). None: the last window.
    packing_fraction : float or None, default None
        Packing fraction of the box, in (0, 0.7] (d = 2) or (0, 0.45]
        (d = 3). None: 0.1.
    tc : float, default 0.0
        TC time of Luding & McNamara, finite and >= 0 (0: off, collapse is
        detected, not cured).
    bootstrap : int, default 200
        Bootstrap resamples of the boundary fits, in [20, 5000].
    elastic_controls : bool, default True
        Also run the elastic column r = 1 at every X (the controls).
    seed : int, default 1
        Random seed, in [0, 2**64 - 1]; run k uses seed + k.
    adaptive_rounds : int or None, default None
        Rounds of points placed along the fitted boundaries after the grid,
        in [0, 8]. None: the preset's (standard: 2; quick and full: none).
    adaptive_windows : sequence of float or None, default None
        The windows whose boundaries the rounds follow (each one of the
        ``windows``). None: the preset's.
    adaptive_replicas : int or None, default None
        Runs per adaptive point, in [1, 1000]. None: 3.
    {threads}
    {checkpoint}
    {checkpoint_every}
    {progress}

    Returns
    -------
    PhaseResult
        The document of ``granular phase --json`` with a ``table`` of the
        points as arrays; every field is listed in `PhaseResult`. Among
        them: ``points`` (a dict per grid point and window: ``phase``,
        ``confidence``, ``order``, ...), ``boundaries`` (the fitted
        exponents p and prefactors C as `Estimate`), ``table`` (arrays of
        shape (k,): ``restitution``, ``control``, ``window``, ``confidence``,
        and the list ``phase``).

    {raises}

    See Also
    --------
    md : One MD run, with its trace and final state.
    resume : Continue a sweep from its checkpoint.

    Examples
    --------
    One grid point (and its elastic control), two replicas, short windows:

    >>> import granular
    >>> p = granular.phase(preset="quick", points=1, collisions=8, bootstrap=20, seed=1)
    >>> p.table.window                       # windows C/16, C/4, C per point
    array([0.5, 2. , 8. , 0.5, 2. , 8. ])
    >>> set(p.table.phase) <= {"gas", "cluster", "collapse"}
    True
    >>> p.samples.runs                   # (1 point + 1 control) × 2 replicas
    4
    """
    if isinstance(points, int) and not isinstance(points, bool):
        points = (points, points)
    spec = _given(
        preset=preset, dim=dim, restitution_range=restitution_range,
        control_range=control_range, points=points, replicas=replicas, windows=windows,
        collisions=collisions, packing_fraction=packing_fraction, tc=tc,
        bootstrap=bootstrap, elastic_controls=elastic_controls, seed=seed,
        adaptive_rounds=adaptive_rounds,
        adaptive_windows=adaptive_windows,
        adaptive_replicas=adaptive_replicas, threads=threads,
    )
    return PhaseResult(
        _granular.run(
            "phase",
            spec,
            checkpoint=checkpoint,
            checkpoint_every=checkpoint_every,
            progress=_progress(progress),
        )
    )


@_shared
def resume(
    path: PathLike,
    *,
    threads: Optional[int] = None,
    checkpoint_every: Optional[float] = None,
    progress: Progress = None,
) -> Record:
    """
    Continue a run from its checkpoint.

    The run of the checkpoint ``path`` (written with ``checkpoint=`` by a
    function of this package or by the command's ``--checkpoint``) goes on
    from where it stopped, writing later checkpoints to the same file, and
    ends with the result of the uninterrupted run, bit for bit. The
    checkpoint's checksum, length and version are checked first.

    Parameters
    ----------
    path : str or os.PathLike
        The checkpoint file.
    {threads}
    {checkpoint_every}
    {progress}

    Returns
    -------
    HcsResult or CoolResult or MdResult or PhaseResult
        The result of the study that wrote the checkpoint (``estimate``,
        ``cool``, ``md`` or ``phase``, i.e. ``granular tail``, ``cool``,
        ``md`` or ``phase``).

    {raises}

    See Also
    --------
    estimate, cool, md, phase : The studies, with ``checkpoint=``.

    Examples
    --------
    A run stopped by its progress callback (as Ctrl-C would stop it), then
    resumed:

    >>> import os, tempfile, granular
    >>> path = os.path.join(tempfile.mkdtemp(), "run.ck")
    >>> def stop(fraction):
    ...     raise KeyboardInterrupt
    >>> try:
    ...     granular.cool(particles=2000, replicas=2, collisions=20, seed=1,
    ...                   checkpoint=path, progress=stop)
    ... except KeyboardInterrupt:
    ...     pass
    >>> c = granular.resume(path)
    >>> type(c).__name__, float(c.trace.collisions_per_particle[-1])
    ('CoolResult', 20.0)
    """
    command, result = _granular.resume(
        path, threads=threads, checkpoint_every=checkpoint_every,
        progress=_progress(progress),
    )
    return _RESULTS[command](result)
