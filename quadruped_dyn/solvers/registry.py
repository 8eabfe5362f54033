"""Torque solvers by name: the registry, its names, and the factory.

Adding a solver is one module with a :class:`~quadruped_dyn.solvers.base.TorqueSolver`
subclass (its ``name`` and :class:`~quadruped_dyn.solvers.base.Capabilities`) and one line in
:data:`SOLVERS`; ``docs/solvers.md`` has a worked example. Families of solvers named by a
pattern (``qpsolvers:NAME`` for every installed qpsolvers solver) are lines of
:data:`SOLVER_FAMILIES`: the text after the prefix is the factory's first argument.

Callers never test a solver's class: they read its ``capabilities``.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from quadruped_dyn.exceptions import InvalidInput
from quadruped_dyn.solvers.base import Capabilities, TorqueSolver
from quadruped_dyn.solvers.lagrange import LagrangeSolver
from quadruped_dyn.solvers.proxqp import ProxQPSolver
from quadruped_dyn.solvers.qpsolvers_backend import PREFIX, QPSolversSolver, installed_backends

__all__ = [
    "DEFAULT_SOLVER",
    "SOLVERS",
    "SOLVER_FAMILIES",
    "SolverEntry",
    "check_solver_name",
    "make_solver",
    "solver_argument",
    "solver_capabilities",
    "solver_names",
]


@dataclass(frozen=True)
class SolverEntry:
    """One registry line.

    Attributes:
        factory: Makes the solver from keyword options (a family's factory takes the name's
            suffix first); usually the :class:`TorqueSolver` subclass itself.
        summary: One line for help texts.
        declared: Capabilities, when the factory is not a class that declares them.
    """

    factory: type[TorqueSolver] | Callable[..., TorqueSolver]
    summary: str
    declared: Capabilities | None = None

    @property
    def capabilities(self) -> Capabilities:
        """The solver's capabilities (``declared``, else the factory class's own).

        Raises:
            InvalidInput: A factory that is not a solver class, without ``declared``.
        """
        if self.declared is not None:
            return self.declared
        if isinstance(self.factory, type) and issubclass(self.factory, TorqueSolver):
            return self.factory.capabilities
        raise InvalidInput(
            "declared", f"None for factory {self.factory!r}, which is not a TorqueSolver class"
        )


#: The default of ``solve_torques``, ``solve_sequence`` and the CLI.
DEFAULT_SOLVER = "proxsuite"

#: Solvers by name.
SOLVERS: dict[str, SolverEntry] = {
    "lagrange": SolverEntry(LagrangeSolver, "eq. (27) closed form; contact conditions reported"),
    "proxsuite": SolverEntry(ProxQPSolver, "ProxSuite dense QP with the contact conditions"),
}

#: Solver families by name prefix: ``PREFIX + NAME`` makes ``factory(NAME, **options)``.
SOLVER_FAMILIES: dict[str, SolverEntry] = {
    PREFIX: SolverEntry(QPSolversSolver, "any installed qpsolvers solver, e.g. qpsolvers:quadprog"),
}


def solver_names(*, installed: bool = False) -> tuple[str, ...]:
    """The valid solver names.

    Args:
        installed: Expand each family's pattern (``qpsolvers:NAME``) into the names of the
            solvers installed here (``qpsolvers:osqp``, ``qpsolvers:quadprog``, ...).

    Returns:
        Registered names, then family names: the patterns (``"qpsolvers:NAME"``) by default.
    """
    families: list[str] = []
    for prefix in SOLVER_FAMILIES:
        if installed:
            families += [prefix + name for name in _family_members(prefix)]
        else:
            families.append(prefix + "NAME")
    return (*SOLVERS, *families)


def _family_members(prefix: str) -> tuple[str, ...]:
    if prefix == PREFIX:
        return installed_backends()
    return ()  # pragma: no cover - no other family yet


def _lookup(name: str) -> tuple[SolverEntry, tuple[str, ...]]:
    """The entry of a name and the factory's positional arguments.

    Raises:
        InvalidInput: Unknown name, or a family member that is not installed.
    """
    if not isinstance(name, str):
        raise InvalidInput("solver", f"{name!r}; a solver name is a string")
    if name in SOLVERS:
        return SOLVERS[name], ()
    for prefix, entry in SOLVER_FAMILIES.items():
        if name.startswith(prefix):
            member = name[len(prefix) :]
            members = _family_members(prefix)
            if member not in members:
                raise InvalidInput(
                    "solver",
                    f"{name!r}: {member!r} is not an installed {prefix[:-1]} solver; "
                    f"installed: {', '.join(members) or 'none'}",
                )
            return entry, (member,)
    raise InvalidInput("solver", f"{name!r}; valid: {_valid_text()}")


def _valid_text() -> str:
    parts = list(SOLVERS)
    for prefix in SOLVER_FAMILIES:
        members = _family_members(prefix)
        parts.append(f"{prefix}NAME with NAME installed: {', '.join(members) or 'none'}")
    return ", ".join(parts)


def check_solver_name(name: str) -> str:
    """Validate a solver name without making the solver.

    Returns:
        The name.

    Raises:
        InvalidInput: Unknown name (the message lists the valid names and the installed
            qpsolvers solvers).
    """
    _lookup(name)
    return name


def solver_argument(text: str) -> str:
    """``argparse`` ``type=`` for ``--solver``: the validated name.

    Raises:
        argparse.ArgumentTypeError: Unknown name, with the message of :func:`check_solver_name`.
    """
    try:
        return check_solver_name(text)
    except InvalidInput as exc:
        raise argparse.ArgumentTypeError(exc.problem) from None


def solver_capabilities(name: str) -> Capabilities:
    """The capabilities a solver name declares (without making the solver).

    Raises:
        InvalidInput: Unknown name.
    """
    return _lookup(name)[0].capabilities


def make_solver(name: str, **options: Any) -> TorqueSolver:
    """A new solver by registry name.

    Args:
        name: ``"proxsuite"``, ``"lagrange"`` or ``"qpsolvers:NAME"`` (see :func:`solver_names`).
        **options: The solver's keyword options (e.g. ``eps_abs`` for ``"proxsuite"``; for a
            qpsolvers solver, ``dynamics_tol`` and the backend's own options).

    Raises:
        InvalidInput: Unknown name.
    """
    entry, args = _lookup(name)
    return entry.factory(*args, **options)
