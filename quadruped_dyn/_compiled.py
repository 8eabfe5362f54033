"""The package's optional compiled modules, used only when built from the sources at hand.

``setup.py`` builds them where a C compiler is found (docs/performance.md); each exports an
``INTERFACE_VERSION`` that its caller checks, because an editable install keeps a module built
from an older source until it is rebuilt.
"""

from __future__ import annotations

import importlib
import warnings
from types import ModuleType

from quadruped_dyn.exceptions import QuadrupedDynWarning

__all__ = ["load_compiled"]


def load_compiled(name: str, interface: int, fallback: str) -> ModuleType | None:
    """The compiled module ``name``, or None where it is not built or built from another version.

    A module from another version of its C source would be called with the wrong arguments, so
    it is not used: a :class:`~quadruped_dyn.exceptions.QuadrupedDynWarning` names it and says
    how to rebuild, and the caller runs its fallback.

    Args:
        name: The module's dotted name (e.g. ``"quadruped_dyn.solvers._active_set"``).
        interface: The ``INTERFACE_VERSION`` the caller was written for.
        fallback: What runs instead, for the warning (e.g. ``"the active set runs in numpy"``).
    """
    try:  # built by setup.py where a C compiler is found
        module = importlib.import_module(name)
    except ImportError:  # pragma: no cover - exercised on machines without a compiler
        return None
    version = getattr(module, "INTERFACE_VERSION", None)
    if version != interface:
        source = name.rsplit(".", 1)[-1] + ".c"
        warnings.warn(
            f"{module.__file__} was built from another version of {source} (interface "
            f"{version}, this package needs {interface}): {fallback}, slower, until it is "
            "rebuilt (python -m pip install -e .)",
            QuadrupedDynWarning,
            stacklevel=3,
        )
        return None
    return module
