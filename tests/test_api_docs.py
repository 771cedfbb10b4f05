"""The public API is documented: every module, and every public class and function defined in it, has a docstring."""

from __future__ import annotations

import importlib
import inspect
import pkgutil

import pytest

import drift

MODULES = sorted(m.name for m in pkgutil.iter_modules(drift.__path__, "drift.") if not m.name.startswith("drift._"))


@pytest.mark.parametrize("name", MODULES)
def test_module_and_public_members_have_docstrings(name):
    module = importlib.import_module(name)
    assert (module.__doc__ or "").strip(), f"{name} has no module docstring"
    missing = []
    for attr, obj in vars(module).items():
        if attr.startswith("_") or getattr(obj, "__module__", None) != name:
            continue
        if inspect.isfunction(obj) or inspect.isclass(obj):
            if not (obj.__doc__ or "").strip():
                missing.append(attr)
            if inspect.isclass(obj):
                missing += [f"{attr}.{m}" for m, f in vars(obj).items()
                            if not m.startswith("_") and inspect.isfunction(f) and not (f.__doc__ or "").strip()]
    assert not missing, f"{name}: undocumented public names {missing}"
