r"""Contact conditions on the floor's wrench: the paper's (b.1) and (b.2), and the sole.

The wrench that the floor applies to a stance foot is ``w = [fx, fy, fz, mx, my, mz]`` at the
foot frame origin (sole centre), world-aligned axes (docs/conventions.md). The conditions:

* (b.1) unilateral contact: ``fz ≥ fz_min`` (default 0);
* (b.2) friction: the inscribed pyramid of N facets,
  ``cos(2πk/N) fx + sin(2πk/N) fy ≤ μ cos(π/N) fz`` for k = 0..N−1, which implies the exact
  Coulomb cone ``sqrt(fx² + fy²) ≤ μ fz``. Any finite μ > 0 is valid: a facet row is divided by
  ``max(1, μ cos(π/N))`` (the same inequality, with coefficients of magnitude <= 1), so that
  ``μ cos(π/N) fz`` never overflows float64 nor ProxSuite's norms (μ = 1e308 once made every
  walk infeasible); the measured margins ``μ fz − |f_t|`` are +inf where ``μ fz`` overflows;
* centre of pressure inside the sole (``paper`` and ``flat`` models), sole half-lengths hx, hy
  along world x, y: ``|mx| ≤ hy fz`` and ``|my| ≤ hx fz`` (rows divided by ``max(1, h)``, as
  the friction rows, so that no finite half-length overflows).

:func:`contact_inequalities` writes them as rows ``G w_rows ≤ c`` on the constraint components
of E (in the order of ``DynamicsTerms.rows``), each row labelled with its condition and leg;
:func:`contact_violations` measures how far a wrench is from satisfying them, friction on the same
pyramid the torque QP enforces: a wrench reported within every condition satisfies the rows the
solver was given (and so the exact cone), never the cone alone.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from quadruped_dyn.exceptions import InvalidInput
from quadruped_dyn.typing import FloatArray
from quadruped_dyn.validation import (
    MAX_CONTACT_TOL,
    MAX_FORCE,
    MAX_FRICTION_FACETS,
    MIN_CONTACT_TOL,
    MIN_FRICTION,
    bounded_int,
    positive_real,
    real_in_range,
)

__all__ = [
    "TORQUE_LIMIT_LEGS",
    "ContactSettings",
    "Violation",
    "contact_excess",
    "contact_inequalities",
    "contact_violations",
    "friction_bound",
    "friction_margin",
]

TORQUE_LIMIT_LEGS = ("all", "swing")
"""Values of :attr:`ContactSettings.torque_limit_legs`."""

CONDITIONS = ("unilateral", "friction", "cop_x", "cop_y", "torque_limit", "dynamics")
_UNITS = {"unilateral": "N", "friction": "N", "cop_x": "N·m", "cop_y": "N·m", "torque_limit": "N·m"}


@dataclass(frozen=True)
class ContactSettings:
    """Contact and limit settings of a torque problem.

    Attributes:
        mu: Friction coefficient μ [-], finite and >= 0.01
            (:data:`~quadruped_dyn.validation.MIN_FRICTION`; no upper limit: see the module
            docstring).
        friction_facets: Facets N of the inscribed friction pyramid, in [3, 64]
            (:data:`~quadruped_dyn.validation.MAX_FRICTION_FACETS`).
        fz_min: Smallest allowed normal force [N] (0: plain unilateral contact), at most 1e6 N
            (:data:`~quadruped_dyn.validation.MAX_FORCE`).
        sole: Sole half-lengths ``(hx, hy)`` [m] for the centre-of-pressure limits; None uses the
            robot's.
        torque_limits: Enforce the joints' torque limits (URDF ``effort``).
        torque_limit_legs: Which legs' joints the limits apply to at a sample: ``"all"`` (every
            actuated joint, the physical robot) or ``"swing"`` (only the joints of the legs in
            swing at that sample, stance legs unlimited: the paper's sec. 5, whose eq. 12-13
            limit the torque that swings a leg; :data:`TORQUE_LIMIT_LEGS`).
        tol: Violation reported only above this [N or N·m] (solver tolerance), in
            [1e-9, 1e-3] (:data:`~quadruped_dyn.validation.MIN_CONTACT_TOL`, ``MAX_CONTACT_TOL``):
            a sample the QP did not solve also counts as feasible if its least total violation
            is at most ``tol``, so a large one would pass violated samples as valid.
    """

    mu: float = 0.6
    friction_facets: int = 4
    fz_min: float = 0.0
    sole: tuple[float, float] | None = None
    torque_limits: bool = True
    tol: float = 1e-6
    torque_limit_legs: str = "all"

    def __post_init__(self) -> None:
        mu = positive_real("mu", self.mu)
        if mu < MIN_FRICTION:
            raise InvalidInput(
                "mu",
                f"{mu!r}; must be >= {MIN_FRICTION:g} (no floor a walk can use is more slippery; "
                "docs/limits.md)",
            )
        object.__setattr__(self, "mu", mu)
        bounded_int("friction_facets", self.friction_facets, minimum=3, maximum=MAX_FRICTION_FACETS)
        object.__setattr__(self, "fz_min", positive_real("fz_min", self.fz_min, allow_zero=True))
        if self.fz_min > MAX_FORCE:
            raise InvalidInput(
                "fz_min", f"{self.fz_min!r} N exceeds the limit {MAX_FORCE:g} N (docs/limits.md)"
            )
        if self.sole is not None:
            if len(self.sole) != 2 or not all(np.isfinite(self.sole)) or min(self.sole) <= 0:
                raise InvalidInput("sole", f"{self.sole!r}; need (hx, hy) with both > 0 [m]")
        tol = real_in_range("tol", self.tol, MIN_CONTACT_TOL, MAX_CONTACT_TOL, high_open=False)
        object.__setattr__(self, "tol", tol)
        if self.torque_limit_legs not in TORQUE_LIMIT_LEGS:
            raise InvalidInput(
                "torque_limit_legs",
                f"{self.torque_limit_legs!r}; valid: {', '.join(TORQUE_LIMIT_LEGS)}",
            )


@dataclass(frozen=True)
class Violation:
    """One violated condition.

    Attributes:
        condition: ``"unilateral"``, ``"friction"``, ``"cop_x"``, ``"cop_y"``,
            ``"torque_limit"`` or ``"dynamics"`` (eq. 3 not satisfiable).
        leg: The leg ("" when not leg specific).
        value: By how much [N for forces, N·m for moments and torques], > 0.
        joint: For torque limits, the joint name.
    """

    condition: str
    leg: str
    value: float
    joint: str = ""

    @property
    def unit(self) -> str:
        """Unit of :attr:`value`.

        ``"N"`` (unilateral, friction), ``"N·m"`` (centre of pressure, torque limit) or
        ``"N, N·m"`` (dynamics: a residual of eq. 3 mixes both).
        """
        return _UNITS.get(self.condition, "N, N·m")

    def __str__(self) -> str:
        where = f" leg {self.leg}" if self.leg else ""
        j = f" joint {self.joint}" if self.joint else ""
        return f"{self.condition}{where}{j} by {self.value:.4g}"


def contact_inequalities(
    rows: Sequence[tuple[str, int]],
    settings: ContactSettings,
    sole: tuple[float, float] | None,
) -> tuple[np.ndarray, np.ndarray, tuple[tuple[str, str], ...]]:
    """Contact conditions as linear inequalities ``G f ≤ c`` on the constraint components.

    Args:
        rows: ``(leg, component)`` of each constraint row (``DynamicsTerms.rows``).
        settings: μ, facets, fz_min.
        sole: Sole half-lengths ``(hx, hy)`` [m] when moments are constrained.

    Returns:
        ``(G, c, labels)``: G shape (r, m), c shape (r,), labels ``(condition, leg)`` per row.
    """
    m = len(rows)
    legs: list[str] = []
    index: dict[tuple[str, int], int] = {}
    for i, (leg, comp) in enumerate(rows):
        if leg not in legs:
            legs.append(leg)
        index[(leg, comp)] = i
    N = int(settings.friction_facets)
    mu_eff = settings.mu * np.cos(np.pi / N)
    facet_scale = max(1.0, mu_eff)  # rows of magnitude <= 1 for any finite μ (module docstring)
    G_rows: list[np.ndarray] = []
    c_rows: list[float] = []
    labels: list[tuple[str, str]] = []

    def add(coeffs: dict[int, float], c: float, label: tuple[str, str]) -> None:
        r = np.zeros(m)
        for j, val in coeffs.items():
            r[j] = val
        G_rows.append(r)
        c_rows.append(c)
        labels.append(label)

    for leg in legs:
        ifx, ify, ifz = index[(leg, 0)], index[(leg, 1)], index[(leg, 2)]
        add({ifz: -1.0}, -settings.fz_min, ("unilateral", leg))
        for k in range(N):
            ang = 2.0 * np.pi * k / N
            row = {ifx: np.cos(ang), ify: np.sin(ang), ifz: -mu_eff}
            add({j: val / facet_scale for j, val in row.items()}, 0.0, ("friction", leg))
        if (leg, 3) in index:
            if sole is None:
                raise InvalidInput("sole", "moment rows need sole half-lengths (hx, hy)")
            hx, hy = sole
            imx, imy = index[(leg, 3)], index[(leg, 4)]
            sy, sx = max(1.0, hy), max(1.0, hx)  # rows of magnitude <= 1 for any finite sole
            add({imx: 1.0 / sy, ifz: -hy / sy}, 0.0, ("cop_y", leg))
            add({imx: -1.0 / sy, ifz: -hy / sy}, 0.0, ("cop_y", leg))
            add({imy: 1.0 / sx, ifz: -hx / sx}, 0.0, ("cop_x", leg))
            add({imy: -1.0 / sx, ifz: -hx / sx}, 0.0, ("cop_x", leg))
    G = np.array(G_rows) if G_rows else np.zeros((0, m))
    return G, np.array(c_rows), tuple(labels)


def friction_bound(mu: float, fz: np.ndarray | float) -> np.ndarray:
    """The exact cone's bound ``μ fz`` [N] on ``|f_t|``, +inf (or −inf) where it overflows.

    Also the centre-of-pressure bound ``h fz`` [N·m] on a moment, with a sole half-length h [m]
    in place of μ.

    Args:
        mu: Friction coefficient (any finite value > 0), or a sole half-length [m].
        fz: Normal forces [N], any shape.
    """
    with np.errstate(over="ignore"):
        return np.multiply(mu, fz)


def friction_margin(wrench: np.ndarray, mu: float) -> np.ndarray:
    """Margin to the exact Coulomb cone ``μ fz − sqrt(fx² + fy²)`` [N], shape (...,).

    Args:
        wrench: Wrenches, shape (..., 6), world-aligned axes.
        mu: Friction coefficient.
    """
    w = np.asarray(wrench, dtype=float)
    margin: FloatArray = friction_bound(mu, w[..., 2]) - np.hypot(w[..., 0], w[..., 1])
    return margin


def contact_violations(
    legs: Sequence[str],
    wrench: np.ndarray,
    stance: Sequence[str],
    settings: ContactSettings,
    sole: tuple[float, float] | None,
    components: Sequence[int],
) -> list[Violation]:
    """Conditions (b.1), (b.2) and centre of pressure that a set of wrenches violates.

    Args:
        legs: All leg names (row order of ``wrench``).
        wrench: Per-leg wrench [N, N·m], shape (L, 6), world-aligned axes at the sole centres.
        stance: The stance legs.
        settings: μ, fz_min and the reporting tolerance.
        sole: Sole half-lengths ``(hx, hy)`` [m], used when moments are constrained.
        components: The components the contact model has (0..5).

    Returns:
        The violations larger than ``settings.tol`` (friction against the exact Coulomb cone),
        per stance leg in the order of :func:`contact_excess`. This is :func:`contact_excess`, the
        batched form the fast solver uses, applied to the stance legs of one sample.
    """
    rows = np.asarray(wrench, dtype=float)[[list(legs).index(leg) for leg in stance]]
    checks = contact_excess(rows.reshape(-1, 6), settings, sole, 3 in components)
    return [
        Violation(name, leg, float(val[j]))
        for j, leg in enumerate(stance)
        for name, val in checks
        if val[j] > settings.tol
    ]


def contact_excess(
    wrench: np.ndarray,
    settings: ContactSettings,
    sole: tuple[float, float] | None,
    moments: bool,
) -> list[tuple[str, np.ndarray]]:
    """By how much each contact condition is exceeded, for any batch of wrenches.

    Args:
        wrench: Wrenches [N, N·m], shape (..., 6), world-aligned axes at the sole centres.
        settings: μ and fz_min.
        sole: Sole half-lengths ``(hx, hy)`` [m], used when ``moments``.
        moments: The contact model constrains moments (centre-of-pressure conditions apply).

    Returns:
        ``(condition, excess)`` pairs in the order ``unilateral``, ``friction`` (the largest
        excess over the facets of the inscribed pyramid, ``max_k(cos(2πk/N) fx + sin(2πk/N) fy)
        − μ cos(π/N) fz``: the rows the QP enforces), then ``cop_y``, ``cop_x`` when moments are
        constrained and ``sole`` is given; each excess [N or N·m] has shape (...,) and is violated
        where it is above the tolerance.
    """
    fz = wrench[..., 2]
    fzp = np.maximum(fz, 0.0)
    n = int(settings.friction_facets)
    angles = 2.0 * np.pi * np.arange(n) / n
    facets = wrench[..., 0, None] * np.cos(angles) + wrench[..., 1, None] * np.sin(angles)
    checks = [
        ("unilateral", settings.fz_min - fz),
        ("friction", facets.max(axis=-1) - friction_bound(settings.mu * np.cos(np.pi / n), fzp)),
    ]
    if moments and sole is not None:
        hx, hy = sole
        checks.append(("cop_y", np.abs(wrench[..., 3]) - friction_bound(hy, fzp)))
        checks.append(("cop_x", np.abs(wrench[..., 4]) - friction_bound(hx, fzp)))
    return checks
