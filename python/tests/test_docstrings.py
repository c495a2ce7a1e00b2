"""The docstrings of the package are numpy style and true.

* numpydoc's validation passes for every public function, class and method
  (``help(granular.estimate)`` reads like numpy's): a one-line summary, an
  extended summary, every parameter of the signature documented in order
  with a type and a description, Returns, See Also, Examples. No error code
  is ignored: each one that numpydoc knows is a defect of the docs here
  (the Raises sections, which numpydoc does not require, are checked below).
* The default each docstring states (``name : type, default X``) is the
  library's (``granular.defaults``, from the validating specs of
  crates/studies), and every input of the library's spec is a keyword of
  the function.
* The annotations of the result classes are true (the package has no
  stub file: type checkers read ``__init__.py``): every field of real
  results is annotated, every annotated field exists, and each value has
  its annotated type (nested results are the annotated Record classes).
* The Examples run (doctest) and give what they show.
"""

import doctest
import inspect
import time
import typing
from typing import Any, Union

import numpy as np

import numpydoc.validate
import pytest
from numpydoc.docscrape import FunctionDoc

import granular

STUDIES = ["estimate", "cool", "md", "phase"]
FUNCTIONS = STUDIES + ["resume", "defaults"]
CLASSES = [n for n in granular.__all__ if inspect.isclass(getattr(granular, n))]


def public_names():
    names = [n for n in granular.__all__ if n != "__version__"]
    for c in CLASSES:
        cls = getattr(granular, c)
        names += [f"{c}.{m}" for m, v in vars(cls).items()
                  if callable(v) and not m.startswith("_")]
    return names


def test_everything_public_is_listed():
    assert set(FUNCTIONS) | set(CLASSES) == set(granular.__all__) - {"__version__"}
    assert {"Estimate.to_dict", "Record.keys", "Record.to_dict"} <= set(public_names())


@pytest.mark.parametrize("name", public_names())
def test_numpydoc_validation(name):
    errors = numpydoc.validate.validate(f"granular.{name}")["errors"]
    assert not errors, "\n".join(f"{code}: {msg}" for code, msg in errors)


@pytest.mark.parametrize("name", FUNCTIONS)
def test_raises_section(name):
    raises = {p.type for p in FunctionDoc(getattr(granular, name))["Raises"]}
    assert {"ValueError", "TypeError"} <= raises, raises


def stated_defaults(fn):
    """{parameter: the text X of "type, default X"} of fn's docstring."""
    out = {}
    for p in FunctionDoc(fn)["Parameters"]:
        head, sep, value = p.type.rpartition(", default ")
        assert sep, f"{fn.__name__}: parameter {p.name} states no default ({p.type!r})"
        out[p.name] = value
    return out


@pytest.mark.parametrize("study", STUDIES)
def test_stated_defaults_are_the_library_defaults(study):
    fn = getattr(granular, study)
    lib = granular.defaults(study)
    stated = stated_defaults(fn)
    missing = set(lib) - set(inspect.signature(fn).parameters)
    assert not missing, f"inputs of the library that {study}() does not take: {missing}"
    for name, value in lib.items():
        doc = eval(stated[name], {"__builtins__": {}})  # numbers, strings, None, 1/3
        assert (doc, type(doc)) == (value, type(value)), (
            f"{study}({name}): the docstring says default {stated[name]}, the library {value!r}")


def conforms(value, hint):
    """True if `value` (as a Record returns it) has the type `hint`."""
    if hint is Any:
        return True
    if hint is type(None):
        return value is None
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin is Union:
        return any(conforms(value, a) for a in args)
    if origin is list:
        # list items are plain data: a Record item is a dict
        item = args[0]
        plain = dict if isinstance(item, type) and issubclass(item, granular.Record) else item
        return isinstance(value, list) and all(conforms(x, plain) for x in value)
    if origin is np.ndarray:
        dtype = typing.get_args(args[1])[0]
        return isinstance(value, np.ndarray) and value.dtype == dtype
    if hint is float:
        return isinstance(value, (float, int)) and not isinstance(value, bool)
    if hint is int:
        return isinstance(value, int) and not isinstance(value, bool)
    return isinstance(value, hint)


def check_record(rec, where):
    """Every field of `rec` annotated and of its annotated type, recursively."""
    hints = typing.get_type_hints(type(rec))
    if type(rec) is granular.Record:
        return
    assert set(rec.keys()) == set(hints), (
        f"{where} ({type(rec).__name__}): fields not annotated "
        f"{set(rec.keys()) - set(hints)}, annotated but absent {set(hints) - set(rec.keys())}")
    for name, hint in hints.items():
        value = rec[name]
        assert conforms(value, hint), f"{where}.{name} = {value!r:.60} is not {hint}"
        if isinstance(value, granular.Record):
            check_record(value, f"{where}.{name}")


@pytest.fixture(scope="module")
def results():
    tail = dict(dim=2, restitution=0.7, particles=2000, replicas=2, collisions=60, blocks=4,
                seed=3)
    return {
        "estimate": granular.estimate(**tail),
        "estimate(deep=True)": granular.estimate(**tail, deep=True),
        "cool": granular.cool(particles=500, replicas=2, collisions=5, samples=10, seed=1),
        "md": granular.md(2, container="box", particles=200, packing_fraction=0.1,
                          restitution=0.95, collisions=20, seed=1),
        "phase": granular.phase("quick", points=2, collisions=40, bootstrap=40, seed=3,
                                threads=1),
    }


def test_result_annotations_are_true(results):
    for where, r in results.items():
        check_record(r, where)


def test_annotations_check_rejects_a_wrong_type():
    class Wrong(granular.Record):
        n: int
        z: "granular.F64"
    with pytest.raises(AssertionError, match="is not"):
        check_record(Wrong({"n": 1.5, "z": np.zeros(2)}), "wrong")
    with pytest.raises(AssertionError, match="is not"):
        check_record(Wrong({"n": 1, "z": np.zeros(2, dtype=np.uint64)}), "wrong")
    with pytest.raises(AssertionError, match="not annotated"):
        check_record(Wrong({"n": 1, "z": np.zeros(2), "extra": 0}), "wrong")


def test_examples_run():
    finder = doctest.DocTestFinder()
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    tests = [t for t in finder.find(granular) if t.examples]
    with_examples = {t.name.removeprefix("granular.") for t in tests}
    assert set(FUNCTIONS) | set(CLASSES) <= with_examples
    start = time.monotonic()
    for t in tests:
        runner.run(t)
    took = time.monotonic() - start
    result = runner.summarize(verbose=False)
    assert result.failed == 0, f"{result.failed} of {result.attempted} examples failed (above)"
    assert result.attempted >= 50
    assert took < 10, f"the examples took {took:.1f} s: keep them small"
