"""The public API is documented: every module, class and function has a docstring, and every parameter is in it.

As python-control's ``docstrings_test.py`` does, the docstrings are parsed with
numpydoc: each parameter of a public function, method or constructor must
appear in the ``Parameters`` section (names may be grouped, ``a, b : float``).
A dataclass may document its fields instead as ``Attributes`` or with a
docstring under each field (do-mpc's settings style).  Private names
(leading underscore) and ``__main__`` modules are not part of the API.
"""

from __future__ import annotations

import ast
import dataclasses
import importlib
import inspect
import pkgutil
import textwrap

import pytest
from numpydoc.docscrape import NumpyDocString

import drift

MODULES = sorted(
    m.name
    for m in pkgutil.walk_packages(drift.__path__, "drift.")
    if not any(part.startswith("_") for part in m.name.split("."))
)


def _public_objects(name: str):
    """(qualified name, object) of the public functions, classes and methods defined in module ``name``."""
    module = importlib.import_module(name)
    for attr, obj in vars(module).items():
        if attr.startswith("_") or getattr(obj, "__module__", None) != name:
            continue
        if inspect.isfunction(obj):
            yield attr, obj
        elif inspect.isclass(obj):
            yield attr, obj
            for meth, f in vars(obj).items():
                if meth.startswith("_"):
                    continue
                f = f.__func__ if isinstance(f, (staticmethod, classmethod)) else f
                if inspect.isfunction(f):
                    yield f"{attr}.{meth}", f


def _documented(doc: str, sections: tuple[str, ...]) -> set[str]:
    """Parameter names listed in the given numpydoc sections of ``doc``."""
    parsed = NumpyDocString(textwrap.dedent(doc))
    names: set[str] = set()
    for section in sections:
        for item in parsed[section]:
            names.update(n.strip() for n in item.name.split(","))
    return names


def _field_docstrings(cls: type) -> set[str]:
    """Fields of a class body followed by a string literal (attribute docstrings)."""
    try:
        tree = ast.parse(textwrap.dedent(inspect.getsource(cls)))
    except (OSError, TypeError):
        return set()
    body = tree.body[0].body
    return {
        a.target.id
        for a, b in zip(body, body[1:])
        if isinstance(a, ast.AnnAssign)
        and isinstance(a.target, ast.Name)
        and isinstance(b, ast.Expr)
        and isinstance(b.value, ast.Constant)
        and isinstance(b.value.value, str)
    }


def _parameters(obj) -> list[str]:
    """Parameter names of a function, or of a class's constructor, as they must be documented."""
    target = obj.__init__ if inspect.isclass(obj) else obj
    if inspect.isclass(obj) and not inspect.isfunction(target):
        return []  # a constructor inherited from a built-in type (object, ValueError, tuple)
    try:
        sig = inspect.signature(target)
    except (TypeError, ValueError):
        return []
    out = []
    for p in sig.parameters.values():
        if p.name in ("self", "cls"):
            continue
        prefix = {inspect.Parameter.VAR_POSITIONAL: "*", inspect.Parameter.VAR_KEYWORD: "**"}.get(p.kind, "")
        out.append(prefix + p.name)
    return out


def _missing_parameters(obj) -> list[str]:
    doc = inspect.getdoc(obj) or ""
    params = _parameters(obj)
    if inspect.isclass(obj) and (getattr(obj, "__module__", "") == "typing" or obj.__dict__.get("_is_protocol")):
        return []
    sections = ("Parameters", "Other Parameters")
    if inspect.isclass(obj) and (dataclasses.is_dataclass(obj) or hasattr(obj, "_fields")):
        sections += ("Attributes",)
    documented = _documented(doc, sections)
    if inspect.isclass(obj):
        documented |= _field_docstrings(obj)
    # "*args" may be documented as "*args" or "args"
    return [p for p in params if p not in documented and p.lstrip("*") not in documented]


@pytest.mark.parametrize("name", MODULES)
def test_module_and_public_members_have_docstrings(name):
    module = importlib.import_module(name)
    assert (module.__doc__ or "").strip(), f"{name} has no module docstring"
    missing = [q for q, obj in _public_objects(name) if not (obj.__doc__ or "").strip()]
    assert not missing, f"{name}: undocumented public names {missing}"


@pytest.mark.parametrize("name", MODULES)
def test_every_parameter_is_documented(name):
    missing = {}
    for qualname, obj in _public_objects(name):
        if not (obj.__doc__ or "").strip():
            continue  # reported by the test above
        lost = _missing_parameters(obj)
        if lost:
            missing[qualname] = lost
    assert not missing, f"{name}: parameters missing from the docstrings: {missing}"


def test_the_checker_sees_a_missing_parameter():
    def documented(a: float, b: int = 1) -> None:
        """Something.

        Parameters
        ----------
        a, b : float
            Two numbers.
        """

    def half(a: float, b: int = 1, **options) -> None:
        """Something.

        Parameters
        ----------
        a : float
            A number.
        """

    assert _missing_parameters(documented) == []
    assert _missing_parameters(half) == ["b", "**options"]
