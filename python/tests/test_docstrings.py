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
* The stubs (``__init__.pyi``) declare the same signatures.
* The Examples run (doctest) and give what they show.
"""

import ast
import doctest
import inspect
import pathlib
import time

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


def stub_functions():
    tree = ast.parse(pathlib.Path(granular.__file__).with_suffix(".pyi").read_text())
    funcs = {n.name: n for n in tree.body if isinstance(n, ast.FunctionDef)}
    classes = {n.name: n for n in tree.body if isinstance(n, ast.ClassDef)}
    return funcs, classes


@pytest.mark.parametrize("name", FUNCTIONS)
def test_stub_signature_is_the_function_signature(name):
    funcs, _ = stub_functions()
    stub = funcs[name].args
    sig = inspect.signature(getattr(granular, name)).parameters.values()
    runtime = [(p.name, p.kind.name, None if p.default is inspect.Parameter.empty
                else repr(p.default)) for p in sig]
    positional = stub.posonlyargs + stub.args
    defaults = [None] * (len(positional) - len(stub.defaults)) + stub.defaults
    declared = [(a.arg, "POSITIONAL_OR_KEYWORD", d and ast.unparse(d))
                for a, d in zip(positional, defaults)]
    declared += [(a.arg, "KEYWORD_ONLY", d and ast.unparse(d))
                 for a, d in zip(stub.kwonlyargs, stub.kw_defaults)]
    assert declared == runtime


def stub_methods(classes, name):
    """The methods the stub declares for class `name`, its stub bases' too."""
    node = classes[name]
    out = {n.name for n in node.body if isinstance(n, ast.FunctionDef)}
    for base in map(ast.unparse, node.bases):
        if base in classes:
            out |= stub_methods(classes, base)
    return out


def test_stub_declares_the_classes_and_methods():
    _, classes = stub_functions()
    for c in CLASSES:
        assert c in classes, c
        public = {m for m, v in vars(getattr(granular, c)).items()
                  if callable(v) and not m.startswith("_")}
        assert public <= stub_methods(classes, c), c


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
