"""The package's compiled modules: built where a compiler is, refused when stale.

Each is loaded by :func:`quadruped_dyn._compiled.load_compiled`, which checks its
``INTERFACE_VERSION``: an editable install keeps a module built from an older C source until it
is rebuilt, and such a module would be called with the wrong arguments.
"""

from __future__ import annotations

import importlib
import sys
import types

import pytest
from conftest import compiler_found

from planners import leg_batch
from quadruped_dyn.exceptions import QuadrupedDynWarning
from quadruped_dyn.solvers import wrench

# module name -> (its caller's loader, the interface it needs, the loaded module, the flags)
MODULES = {
    "quadruped_dyn.solvers._active_set": (
        wrench._load_compiled_rounds,
        wrench._ROUNDS_INTERFACE,
        lambda: wrench._compiled_rounds,
        lambda: (wrench.COMPILED_ROUNDS, wrench.COMPILED_ELASTIC),
    ),
    "planners._legs": (
        leg_batch._load_compiled_legs,
        leg_batch._LEGS_INTERFACE,
        lambda: leg_batch._compiled_legs,
        lambda: (leg_batch.COMPILED_LEGS,),
    ),
}


@pytest.mark.parametrize("name", MODULES)
def test_compiled_modules_built_where_a_compiler_is(name):
    """Where the interpreter's C compiler is on PATH the install must have built the module
    (setup.py's optional extensions fail silently, so this is where a broken build shows) and
    the engine uses it; elsewhere the numpy path (and quadprog) must be the ones in use."""
    _, _, loaded, flags = MODULES[name]
    if compiler_found():
        assert loaded() is importlib.import_module(name)
        assert all(flags())
    else:
        assert loaded() is None
        assert not any(flags())


@pytest.mark.parametrize("name", MODULES)
def test_a_module_built_from_another_version_is_not_called(name, monkeypatch):
    """Such a module (another INTERFACE_VERSION, or none) is not used and a warning names its
    source and how to rebuild; the current one is used."""
    load, interface, loaded, _ = MODULES[name]
    package, attr = name.rsplit(".", 1)
    for stale in ({"INTERFACE_VERSION": interface - 1}, {}):
        fake = types.ModuleType(name)
        fake.__file__ = f"/old/{attr}.so"
        fake.__dict__.update(stale)
        monkeypatch.setattr(importlib.import_module(package), attr, fake, raising=False)
        monkeypatch.setitem(sys.modules, name, fake)
        match = f"built from another version of {attr}.c.*pip install -e"
        with pytest.warns(QuadrupedDynWarning, match=match):
            assert load() is None
    monkeypatch.undo()
    if compiler_found():
        assert load() is loaded() is not None
