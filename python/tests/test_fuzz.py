"""Fuzzed keyword arguments (issue 24, the Python part): estimate, cool, md
and phase called with values drawn from each parameter's domain and beyond
it — negative, zero, NaN, infinities, huge, wrong types, unknown words,
nested garbage — on top of a tiny valid run. Every call either returns the
study's result or raises ValueError or TypeError with a message that names
a parameter given (one changed, or one of the tiny run's that it
conflicts with); never another exception, a crash or a hang
(each call runs under a 20 s alarm, seen by the run within 0.2 s). A value
that is not a finite number is never accepted. Hypothesis with a fixed
seed (derandomize), so the examples are the same on every run.

Values that are valid but make a run long (a million particles, 10⁸
collisions per particle, 1000 threads) are left out of the draws: the band
of each such parameter is named in COSTLY. Defects this test found, each
fixed and kept as a regression test below or in test_errors.py: NaN and
infinity taken as "not given" (the default) by every optional number
(JSON has no NaN); md(samples=10**12) aborting the interpreter (16 TB
allocated); md(radius=1e200) refused as the derived "box-side = inf";
phase(threads=200000) starting 200 000 threads; phase boxes
with too many cells refused only after minutes of placing particles,
boxes of more particles than the engine takes refused as "particles =
18446744073709551615" (found by the long run, GRANULAR_FUZZ_EXAMPLES=5000);
phase(threads=-1) raising OverflowError; a checkpoint in a missing folder
accepted; wrong types named in no message (windows, deep's keys, precision,
checkpoint, the study of defaults).
"""

import inspect
import math
import os
import signal
import tempfile

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import granular

TINY = {
    "estimate": dict(dim=2, restitution=0.8, particles=100, replicas=1, collisions=8, warmup=1,
                     blocks=2, seed=1, threads=1),
    "cool": dict(particles=100, replicas=2, collisions=2, samples=4, seed=1, threads=1),
    "md": dict(dim=2, container="box", particles=20, packing_fraction=0.05, collisions=2, seed=1),
    "phase": dict(points=1, replicas=1, collisions=2, bootstrap=20, elastic_controls=False,
                  control_range=(1.0, 1.2), threads=1),
}
RESULT = {"estimate": granular.HcsResult, "cool": granular.CoolResult,
          "md": granular.MdResult, "phase": granular.PhaseResult}

# numbers x with LO < x <= HI are valid but make the run long: not drawn
# (nor None, their default); beyond HI a value is refused, and drawn
INF = math.inf
DSMC = {"particles": (400, 2**32), "replicas": (4, 4096), "threads": (8, 1024),
        "collisions": (20, 1e9), "warmup": (20, 1e9)}
COSTLY = {
    "estimate": {**DSMC, "kick_interval": (0, 0.002)},
    "cool": {**DSMC, "t_end": (50, INF), "samples": (1000, 1e6)},
    "md": {"particles": (60, 2**32), "collisions": (20, INF), "t_end": (50, INF),
           "samples": (2000, 1e6), "container_radius": (50, 2e4),
           "packing_fraction": (1e-9, 1e-3)},
    "phase": {"points": (2, 64), "replicas": (2, 1000), "threads": (8, 1024),
              "collisions": (20, INF), "windows": (20, INF), "bootstrap": (400, 5000),
              "control_range": (15, 1e5), "packing_fraction": (1e-9, 0.02)},
}
# the same for the options of `deep` (a dict)
COSTLY_DEEP = {"tracers": (20, 100), "pilot": (20, 1e6), "warmup": (20, 1e9)}

WORDS = {
    "model": ["hard-sphere", "maxwell"], "drive": ["none", "scaled", "white-noise"],
    "precision": ["quick", "standard", "deep"], "clock": ["mean", "poisson"],
    "init": ["maxwell", "uniform"], "container": ["box", "circle"],
    "wall": ["elastic", "thermal"], "preset": ["quick", "full"],
}
DEEP_KEYS = ["depth", "tracers", "levels", "split", "partner_z", "pilot", "warmup",
             "max_population"]
CHECKPOINT_DIR = tempfile.mkdtemp(prefix="granular-fuzz-")

special = st.sampled_from([0, -1, 1, 2, -0.0, 0.5, 1e-300, 1e300, 2**31, 2**32, 2**63, 2**64,
                           10**30, 10**400, math.nan, math.inf, -math.inf, "", "auto", "none",
                           "off", "nan", "1", [], {}, (), b"x", 1j, object()])
scalar = st.one_of(special, st.booleans(), st.integers(-2**70, 2**70),
                   st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=6))
garbage = st.one_of(scalar, st.lists(scalar, max_size=3), st.tuples(scalar, scalar),
                    st.dictionaries(st.text(max_size=4), scalar, max_size=2))


def numbers_in(value):
    """The numbers of a value (itself, or the items of a list, tuple or dict)."""
    items = value.values() if isinstance(value, dict) else (
        value if isinstance(value, (list, tuple)) else [value])
    return [x for x in items if isinstance(x, (int, float)) and not isinstance(x, bool)]


def costly(value, band):
    lo, hi = band
    return any(lo < x <= hi for x in numbers_in(value))


def cheap(name, study):
    band = COSTLY[study].get(name)
    if name == "deep":
        return lambda v: not isinstance(v, dict) or not any(
            costly(x, COSTLY_DEEP[k]) for k, x in v.items() if k in COSTLY_DEEP)
    return lambda v: band is None or (v is not None and not costly(v, band))


def not_finite(v):
    if isinstance(v, float):
        return not math.isfinite(v)
    if isinstance(v, dict):
        return any(map(not_finite, v.values()))
    if isinstance(v, (list, tuple)):
        return any(map(not_finite, v))
    return False


def domain(name, study):
    """Values a user would give: the valid ones of the parameter, near its limits."""
    if name in WORDS:
        return st.sampled_from(WORDS[name] + ["unknown", WORDS[name][0].upper()])
    if name in ("restitution_range", "control_range"):
        return st.tuples(st.floats(-1, 2), st.floats(-1, 2)) | st.lists(st.floats(0, 1), max_size=3)
    if name == "windows":
        return st.lists(st.floats(-1, 20), max_size=4)
    if name == "points":
        return st.integers(-1, 2) | st.tuples(st.integers(-1, 2), st.integers(0, 70))
    if name == "deep":
        values = st.one_of(st.floats(-1, 50), st.integers(-5, 20), st.sampled_from(
            ["auto", "none", "off", [1.0, 5.0], [5.0, 1.0], [], 1e-300, 1e-12]), garbage)
        keys = st.sampled_from(DEEP_KEYS + ["deepness"])
        return st.booleans() | st.dictionaries(keys, values, max_size=3)
    if name in ("checkpoint",):
        return st.sampled_from([f"{CHECKPOINT_DIR}/run.ck", CHECKPOINT_DIR,
                                f"{CHECKPOINT_DIR}/missing/run.ck", ""])
    if name == "progress":
        return st.sampled_from([None, True, False, lambda f: None, 3, "bar"])
    if name in ("elastic_controls",):
        return st.booleans()
    lo, _ = COSTLY[study].get(name, (400, None))
    top = max(min(lo, 400), 1) + 1  # up to the costly band, and a little beyond
    return st.one_of(st.integers(-3, int(top)), st.floats(-1.0, 3.0), st.floats(1e-3, top))


def value_of(name, study):
    return (domain(name, study) | garbage).filter(cheap(name, study))


def kwargs_of(study):
    """One to three keyword arguments of `study` with drawn values."""
    names = list(inspect.signature(getattr(granular, study)).parameters)
    return st.lists(st.sampled_from(names), min_size=1, max_size=3, unique=True).flatmap(
        lambda chosen: st.fixed_dictionaries({n: value_of(n, study) for n in chosen}))


class Hang(Exception):
    pass


def on_alarm(signum, frame):
    raise Hang("the call took more than 20 s")


def names(kwargs):
    """The words a message may name a given parameter by (deep's options too)."""
    out = set()
    for k in kwargs:
        out |= {k, k.replace("_", "-")}
    if "deep" in kwargs:
        out |= {k.replace("_", "-") for k in DEEP_KEYS}
        if isinstance(kwargs["deep"], dict):
            out |= {str(k) for k in kwargs["deep"]}
    return out


def check(study, changed):
    kwargs = {**TINY[study], **changed}
    old = signal.signal(signal.SIGALRM, on_alarm)
    signal.setitimer(signal.ITIMER_REAL, 20.0)
    try:
        result = getattr(granular, study)(**kwargs)
    except (ValueError, TypeError) as e:
        msg = str(e)
        assert any(n in msg for n in names(kwargs)), (
            f"{study}(**{changed!r}): the message names no parameter given: {msg}")
        return "refused"
    except Hang:
        pytest.fail(f"{study}(**{changed!r}) hangs")
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)
    assert isinstance(result, RESULT[study])
    bad = [k for k, v in changed.items() if not_finite(v)]
    assert not bad, f"{study}(**{changed!r}) accepted a value that is not a finite number: {bad}"
    return "accepted"


# GRANULAR_FUZZ_EXAMPLES=5000 for a long run (not in the test command)
EXAMPLES = int(os.environ.get("GRANULAR_FUZZ_EXAMPLES", "400"))
SETTINGS = settings(max_examples=EXAMPLES, derandomize=True, deadline=None, database=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
SEEN = {}


@pytest.mark.parametrize("study", ["estimate", "cool", "md", "phase"])
def test_fuzzed_keywords_are_accepted_or_refused_by_name(study):
    outcomes = {"accepted": 0, "refused": 0}

    @SETTINGS
    @given(kwargs_of(study))
    def run(changed):
        outcomes[check(study, changed)] += 1

    run()
    SEEN[study] = outcomes
    print(study, outcomes)
    # the draws reach both sides of the validation
    assert outcomes["accepted"] >= EXAMPLES // 40 and outcomes["refused"] >= EXAMPLES // 4, outcomes


def test_the_tiny_runs_are_valid():
    for study, kwargs in TINY.items():
        assert isinstance(getattr(granular, study)(**kwargs), RESULT[study])


# regressions of the defects this test found (others in test_errors.py)


@pytest.mark.parametrize("study,name", [
    ("estimate", "z_min"), ("estimate", "collisions"), ("estimate", "xi0_squared"),
    ("cool", "t_end"), ("cool", "fit_start"), ("md", "t_end"), ("md", "samples"),
    ("md", "packing_fraction"), ("phase", "packing_fraction"), ("phase", "tc"),
])
@pytest.mark.parametrize("x", [math.nan, math.inf, -math.inf])
def test_non_finite_numbers_are_refused_not_taken_as_the_default(study, name, x):
    changed = {name: x}
    if name == "xi0_squared":
        changed["drive"] = "white-noise"
    with pytest.raises(ValueError, match=f"invalid {name} = {x!r}: must be a finite number"):
        getattr(granular, study)(**{**TINY[study], **changed})


def test_non_finite_numbers_inside_lists_and_dicts_are_refused_by_their_place():
    with pytest.raises(ValueError, match=r'invalid deep\["depth"\] = nan'):
        granular.estimate(**TINY["estimate"], deep={"depth": math.nan})
    with pytest.raises(ValueError, match=r"invalid windows\[1\] = inf"):
        granular.phase(**{**TINY["phase"], "collisions": None}, windows=[1, math.inf])


def test_wrong_types_are_named():
    cases = [
        (lambda: granular.phase(**TINY["phase"], windows=5), TypeError, "windows"),
        (lambda: granular.estimate(**TINY["estimate"], deep={1: 2}), TypeError, "deep"),
        (lambda: granular.estimate(**TINY["estimate"], precision=3), TypeError, "precision"),
        (lambda: granular.estimate(**TINY["estimate"], checkpoint=3), TypeError, "checkpoint"),
        (lambda: granular.cool(**TINY["cool"], checkpoint_every="x"), TypeError,
         "checkpoint_every"),
        (lambda: granular.defaults(3), TypeError, "study"),
        (lambda: granular.resume(None), TypeError, "path"),
        (lambda: granular.estimate(**TINY["estimate"], model=object()), TypeError, "model"),
        (lambda: granular.estimate(**{**TINY["estimate"], "seed": 10**400}), ValueError, "seed"),
        (lambda: granular.phase(**{**TINY["phase"], "threads": -1}), ValueError, "threads"),
        (lambda: granular.resume("x.ck", threads=-1), ValueError, "threads"),
    ]
    for call, kind, name in cases:
        with pytest.raises(kind) as e:
            call()
        assert type(e.value) is kind and f"invalid {name} = " in str(e.value), e.value


def test_a_checkpoint_that_cannot_be_written_is_refused_up_front(tmp_path):
    missing = tmp_path / "missing" / "run.ck"
    for study in TINY:
        with pytest.raises(ValueError, match="directory .* does not exist"):
            getattr(granular, study)(**TINY[study], checkpoint=str(missing))
    with pytest.raises(ValueError, match="is a directory"):
        granular.md(**TINY["md"], checkpoint=tmp_path)
