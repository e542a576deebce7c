"""Every public object is documented, typed, and estimation never imports perception or decision."""

from __future__ import annotations

import ast
import importlib
import inspect
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tools"))
from gen_api import public_modules, public_objects  # noqa: E402

MODULES = public_modules()


@pytest.mark.parametrize("modname", MODULES)
def test_public_objects_have_docstrings_and_annotations(modname):
    undocumented, untyped = [], []
    for name, obj in public_objects(modname):
        if not (inspect.isclass(obj) or inspect.isfunction(obj)):
            continue
        if not inspect.getdoc(obj):
            undocumented.append(name)
        if inspect.isfunction(obj):
            sig = inspect.signature(obj)
            if sig.return_annotation is inspect.Signature.empty and name != "__init__":
                untyped.append(name)
    assert not undocumented, f"{modname}: public objects without a docstring: {undocumented}"
    assert not untyped, f"{modname}: public functions without a return annotation: {untyped}"


@pytest.mark.parametrize("modname", MODULES)
def test_docstrings_hold_no_control_characters(modname):
    # "\text" or "\to" in a docstring that is not raw reads as a TAB: the equation renders
    # garbled (PoseSeries.gap_at, leg_data and LaserDetector.orientation had one)
    bad = []
    for name, obj in public_objects(modname):
        members = [obj, *(v for _, v in inspect.getmembers(obj))] if inspect.isclass(obj) else [obj]
        for o in members:
            doc = getattr(o, "__doc__", None)
            if isinstance(doc, str) and any(c in doc for c in "\t\x07\x08\x0b\x0c"):
                bad.append(f"{name}.{getattr(o, '__name__', '')}")
    assert not bad, f"{modname}: docstrings with control characters (a raw string needed?): {bad}"


@pytest.mark.parametrize("modname", MODULES)
def test_module_imports(modname):
    importlib.import_module(modname)


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(a.name.split(".")[0] for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module.split(".")[0])
    return names


@pytest.mark.parametrize(("package", "forbidden"), [("estimation", {"perception", "decision"}),
                                                   ("perception", {"decision"})])
def test_dependency_direction(package, forbidden):
    bad = {str(p.relative_to(ROOT)): _imports(p) & forbidden for p in (ROOT / package).rglob("*.py")}
    bad = {k: v for k, v in bad.items() if v}
    assert not bad, f"{package} must not import {forbidden}: {bad}"


def test_py_typed_ships():
    for pkg in ("estimation", "perception", "decision"):
        assert (ROOT / pkg / "py.typed").exists()


def _type_checking_inits():
    """(class, stub arguments) for every ``if TYPE_CHECKING: def __init__`` in a class body."""
    found = []
    for path in (ROOT / p for p in ("estimation", "perception", "decision")):
        for f in path.rglob("*.py"):
            tree = ast.parse(f.read_text())
            for cls in (n for n in ast.walk(tree) if isinstance(n, ast.ClassDef)):
                for node in cls.body:
                    if (isinstance(node, ast.If) and isinstance(node.test, ast.Name)
                            and node.test.id == "TYPE_CHECKING"):
                        for d in node.body:
                            if isinstance(d, ast.FunctionDef) and d.name == "__init__":
                                args = d.args.args[1:]
                                n_default = len(d.args.defaults)
                                stub = [(a.arg, i >= len(args) - n_default) for i, a in enumerate(args)]
                                mod = ".".join(f.relative_to(ROOT).with_suffix("").parts)
                                found.append((mod, cls.name, stub))
    return found


def test_type_checking_init_stubs_match_the_dataclass_fields():
    # A stub lets mypy accept `Detection(t, [x, y], ...)`; the runtime __init__ is the
    # dataclass's own, so the stub must list the same fields, in order, with the same defaults.
    import dataclasses

    stubs = _type_checking_inits()
    assert {c for _, c, _ in stubs} >= {"Detection", "Gaussian", "Categorical", "LaserScan", "TrackView"}
    for mod, name, stub in stubs:
        cls = getattr(importlib.import_module(mod), name)
        fields = [(f.name, f.default is not dataclasses.MISSING or f.default_factory is not dataclasses.MISSING)
                  for f in dataclasses.fields(cls) if f.init]
        assert stub == fields, f"{mod}.{name}: TYPE_CHECKING __init__ {stub} != fields {fields}"


def _missing_sections(obj, name: str) -> str:
    """'P' when a callable with arguments has no Parameters section, 'R' when one that returns
    something has no Returns / Yields section (numpydoc)."""
    try:
        sig = inspect.signature(obj)
    except (TypeError, ValueError):
        return ""
    doc = inspect.getdoc(obj) or ""
    out = ""
    if any(p.name not in ("self", "cls") for p in sig.parameters.values()) and not (
            "Parameters\n---" in doc or "Attributes\n---" in doc):
        out += "P"
    if (sig.return_annotation not in (inspect.Signature.empty, None, "None") and not name.startswith("__")
            and "Returns\n---" not in doc and "Yields\n---" not in doc):
        out += "R"
    return out


@pytest.mark.parametrize("modname", MODULES)
def test_public_callables_have_numpydoc_parameters_and_returns(modname):
    # The standard: every public function and class documents its arguments and what it returns
    # (a class's __init__ arguments in the class docstring; properties are left out).
    missing = []
    for name, obj in public_objects(modname):
        if inspect.isfunction(obj):
            if gap := _missing_sections(obj, name):
                missing.append(f"{name} ({gap})")
        elif inspect.isclass(obj) and obj.__module__.split(".")[0] in ("estimation", "perception", "decision"):
            for mname, member in vars(obj).items():
                if mname.startswith("_") and mname != "__init__":
                    continue
                f = member.__func__ if isinstance(member, (staticmethod, classmethod)) else member
                if not inspect.isfunction(f):
                    continue
                if mname == "__init__":
                    if "P" in _missing_sections(f, mname) and not (
                            "Parameters\n---" in (inspect.getdoc(obj) or "")
                            or "Attributes\n---" in (inspect.getdoc(obj) or "")):
                        missing.append(f"{name} (P, class docstring)")
                elif gap := _missing_sections(f, mname):
                    missing.append(f"{name}.{mname} ({gap})")
    assert not missing, f"{modname}: public callables without numpydoc sections: {missing}"
