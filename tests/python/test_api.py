"""The package's surface: stubs list exactly what the module exports, and everything
has a docstring."""

import ast
import inspect
import pathlib

import standstill
from standstill import _core

STUBS = pathlib.Path(standstill.__file__).with_name("_core.pyi")
#: Names the stub file defines for its own annotations only.
STUB_ALIASES = {"ArrayLike", "FloatArray", "ComplexArray", "InputLaw", "Objective", "Progress"}


def _stub_tree():
    return ast.parse(STUBS.read_text())


def _public(names):
    return {n for n in names if not n.startswith("_") or n == "__version__"}


def test_stubs_list_exactly_the_exports():
    tree = _stub_tree()
    stubbed = set()
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.ClassDef)):
            stubbed.add(node.name)
        elif isinstance(node, ast.AnnAssign):
            stubbed.add(node.target.id)
        elif isinstance(node, ast.Assign):
            stubbed.update(t.id for t in node.targets)
    stubbed -= STUB_ALIASES
    # Private helpers (the benchmarks' `_binding_floor`) are stubbed and exist, but are
    # not exported by the package.
    private = stubbed - _public(stubbed)
    assert all(hasattr(_core, name) for name in private), private
    stubbed -= private
    exported = _public(dir(_core))
    assert stubbed == exported
    assert set(standstill.__all__) == exported


def test_stub_classes_list_exactly_their_members():
    for node in _stub_tree().body:
        if not isinstance(node, ast.ClassDef):
            continue
        cls = getattr(_core, node.name)
        if issubclass(cls, BaseException):
            continue
        stubbed = {n.name for n in node.body if isinstance(n, ast.FunctionDef)}
        actual = {n for n in dir(cls) if not n.startswith("_")}
        dunders = {n for n in stubbed if n.startswith("__")}
        assert stubbed - dunders == actual, node.name
        for d in dunders:
            assert hasattr(cls, d), (node.name, d)


def test_stub_function_parameters_match():
    for node in _stub_tree().body:
        if not isinstance(node, ast.FunctionDef):
            continue
        fn = getattr(_core, node.name)
        params = list(inspect.signature(fn).parameters)
        stubbed = [a.arg for a in node.args.args + node.args.kwonlyargs]
        if node.args.vararg:
            stubbed.insert(len(node.args.args), node.args.vararg.arg)
        assert params == stubbed, node.name


def test_everything_has_a_docstring():
    for name in standstill.__all__:
        if name == "__version__":
            continue
        obj = getattr(standstill, name)
        assert obj.__doc__ and obj.__doc__.strip(), name
        if inspect.isclass(obj) and not issubclass(obj, BaseException):
            for member in dir(obj):
                if member.startswith("_"):
                    continue
                assert getattr(obj, member).__doc__, f"{name}.{member}"
    assert (pathlib.Path(standstill.__file__).parent / "py.typed").exists()
