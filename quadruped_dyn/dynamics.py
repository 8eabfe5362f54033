r"""Dynamics terms of eq. (2) for a state and a stance set.

The paper writes the constrained equations of motion as

.. math::  A(x)\,\ddot x = C u + g(x) + E^T f \qquad \text{(eq. 2)}

and Pinocchio as ``M a + b = τ + Jᵀ λ``. Hence (docs/conventions.md) ``A = M``, ``g = −b``
(gravity, Coriolis and centripetal terms; only gravity with ``coriolis=False``, the paper's
assumption 4), ``C`` the ``nv × k`` selection of the actuated joints' velocity indices, ``E`` the
stance feet's constraint rows and ``f`` their wrench components. The constraint ``e(x) = 0`` holds
each stance foot fixed; its second derivative is ``E ẍ + h = 0`` (eq. 31-32) with the drift
``h = Ė ẋ``, here the foot frame's classical acceleration at zero joint acceleration (linear part
at the frame origin, world-aligned axes, Pinocchio ``LOCAL_WORLD_ALIGNED``).

The symbols keep the paper's names (``A``, ``g``, ``C``, ``E``, ``h``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from quadruped_dyn.exceptions import InvalidInput
from quadruped_dyn.robot import CONTACT_COMPONENTS, CONTACT_MODELS, Robot
from quadruped_dyn.typing import BoolArray, FloatArray, IntArray

__all__ = [
    "COMPONENT_NAMES",
    "DynamicsTerms",
    "TrajectoryTerms",
    "compute_terms",
    "compute_trajectory_terms",
    "contact_rows",
    "stance_groups",
]

#: Names of the six wrench components, in the order of docs/conventions.md.
COMPONENT_NAMES = ("fx", "fy", "fz", "mx", "my", "mz")

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


@dataclass(frozen=True, eq=False)
class DynamicsTerms:
    r"""The terms of eq. (2) at one state.

    Attributes:
        A: Mass matrix [kg, kg·m, kg·m²], shape (n, n), symmetric positive definite.
        g: Generalized forces of gravity (and Coriolis/centripetal when ``coriolis``) with the
            paper's sign [N, N·m], shape (n,): ``g = −b`` of Pinocchio.
        C: Actuation map, shape (n, k): column i selects the velocity index of actuated joint i.
        E: Constraint Jacobian of the stance feet, shape (m, n); rows are the wrench components
            of :attr:`rows`, world-aligned axes at the foot frame origin.
        h: Constraint drift ``Ė ẋ`` [m/s², rad/s²], shape (m,) (eq. 32).
        stance: Stance legs, in robot leg order.
        rows: For each row of E, ``(leg, component index 0..5)``.
        contact_model: ``"point"``, ``"paper"`` or ``"flat"``.
        coriolis: Whether g contains the velocity terms.
        q: Configuration, shape (nq,).
        v: Velocity, shape (n,).
    """

    A: FloatArray
    g: FloatArray
    C: FloatArray
    E: FloatArray
    h: FloatArray
    stance: tuple[str, ...]
    rows: tuple[tuple[str, int], ...]
    contact_model: str
    coriolis: bool
    q: FloatArray
    v: FloatArray

    @property
    def n(self) -> int:
        """Number of generalized velocities n."""
        return int(self.A.shape[0])

    @property
    def m(self) -> int:
        """Number of constraint rows m (= components per leg × stance legs)."""
        return int(self.E.shape[0])

    def residual(self, a: FloatArray, u: FloatArray, f: FloatArray) -> FloatArray:
        """Residual of the full equations of motion ``A ẍ − C u − g − Eᵀ f`` [N, N·m], shape (n,).

        Args:
            a: Accelerations ẍ, shape (n,).
            u: Torques [N·m], shape (k,).
            f: Constraint wrench components, shape (m,), in the order of :attr:`rows`.
        """
        return self.A @ a - self.C @ u - self.g - self.E.T @ f


def contact_rows(stance: Sequence[str], contact_model: str) -> tuple[tuple[str, int], ...]:
    """The ``(leg, component)`` rows of E for a stance set and a contact model."""
    if contact_model not in CONTACT_MODELS:
        raise InvalidInput("contact_model", f"{contact_model!r}; valid: {CONTACT_MODELS}")
    comps = CONTACT_COMPONENTS[contact_model]
    return tuple((leg, c) for leg in stance for c in comps)


def compute_terms(
    robot: Robot,
    q: ArrayLike,
    v: ArrayLike,
    *,
    stance: Sequence[str],
    contact_model: str | None = None,
    coriolis: bool = True,
) -> DynamicsTerms:
    """Compute A, g, C, E and h of eq. (2) and (32) at a state.

    Args:
        robot: The robot.
        q: Configuration, shape (nq,) (Pinocchio convention for the base).
        v: Velocity ẋ, shape (nv,) [m/s, rad/s].
        stance: Legs in contact with the floor (any order; empty for flight).
        contact_model: ``"point"``, ``"paper"`` or ``"flat"``; default the robot's.
        coriolis: Keep Coriolis and centripetal terms in g (exact); False drops them (the paper's
            assumption 4: ``g = −g_pin(q)``, gravity only).

    Returns:
        The terms.

    Raises:
        InvalidInput: Wrong shapes, non-finite values, unknown contact model.
        UnknownLeg: A stance leg that is not one of the robot's.
    """
    q, v = robot.check_state(q, v)
    stance = robot.check_legs(stance)
    model = contact_model or robot.contact_model
    rows = contact_rows(stance, model)
    if model != "point" and robot.sole is None and stance:
        raise InvalidInput("contact_model", f"{model!r} needs a sole; robot {robot.name} has none")
    pmodel, data = robot.model, robot.data
    A = pin.crba(pmodel, data, q)
    A = np.triu(A) + np.triu(A, 1).T
    if coriolis:
        g = -pin.nonLinearEffects(pmodel, data, q, v)
    else:
        g = -pin.computeGeneralizedGravity(pmodel, data, q)
    comps = CONTACT_COMPONENTS[model]
    m = len(rows)
    E = np.zeros((m, pmodel.nv))
    h = np.zeros(m)
    if stance:
        pin.forwardKinematics(pmodel, data, q, v, np.zeros(pmodel.nv))
        pin.computeJointJacobians(pmodel, data, q)
        pin.updateFramePlacements(pmodel, data)
        nc = len(comps)
        for i, leg in enumerate(stance):
            fid = robot.foot_frame_ids[robot.leg_index(leg)]
            J = pin.getFrameJacobian(pmodel, data, fid, _LWA)
            acc = pin.getFrameClassicalAcceleration(pmodel, data, fid, _LWA).vector
            E[i * nc : (i + 1) * nc] = J[list(comps)]
            h[i * nc : (i + 1) * nc] = acc[list(comps)]
    for arr in (A, g, E, h):
        arr.setflags(write=False)
    return DynamicsTerms(
        A=A,
        g=g,
        C=robot.C,
        E=E,
        h=h,
        stance=stance,
        rows=rows,
        contact_model=model,
        coriolis=coriolis,
        q=q,
        v=v,
    )


@dataclass(frozen=True, eq=False)
class TrajectoryTerms:
    r"""What trajectory mode needs of eq. (2) for N samples, from few Pinocchio calls per sample.

    Eq. (2) with the planned ẍ reads ``C u + Eᵀ f = A ẍ − g``: the right-hand side is Pinocchio's
    inverse dynamics without contact, ``τ = rnea(q, v, ẍ)`` (``rnea(q, 0, ẍ)`` with
    ``coriolis=False``), so neither A nor A⁻¹ is needed to solve for (u, f) when ẍ is consistent
    with the constraints. The feet's classical accelerations at ẍ are ``E ẍ + h`` (eq. 32), zero
    for a consistent plan; the drift follows as ``h = (E ẍ + h) − E ẍ``.

    Attributes:
        tau: ``A ẍ − g`` [N, N·m], shape (N, n).
        J: Foot Jacobians, world-aligned axes at the foot frame origin, shape (N, L, 6, n); zero
            for swing legs.
        acc: Foot classical accelerations at ẍ ``E ẍ + h`` [m/s², rad/s²], shape (N, L, 6); zero
            for swing legs.
        contact: Stance flags, shape (N, L) bool, leg order of ``robot.legs``.
        contact_model: ``"point"``, ``"paper"`` or ``"flat"``.
        coriolis: Whether ``tau`` contains the velocity terms.
    """

    tau: FloatArray
    J: FloatArray
    acc: FloatArray
    contact: BoolArray
    contact_model: str
    coriolis: bool


def stance_groups(contact: BoolArray) -> tuple[list[tuple[int, ...]], IntArray]:
    """The distinct stance sets of N samples and each sample's set.

    Args:
        contact: Stance flags, shape (N, L) bool.

    Returns:
        ``(groups, inverse)``: the distinct sets as tuples of leg indices (increasing), and for
        each sample the index of its set in ``groups``, shape (N,).
    """
    contact = np.asarray(contact, dtype=bool)
    codes = contact.astype(np.int64) @ (np.int64(1) << np.arange(contact.shape[1], dtype=np.int64))
    uniq, inverse = np.unique(codes, return_inverse=True)
    groups = [tuple(j for j in range(contact.shape[1]) if (int(c) >> j) & 1) for c in uniq]
    return groups, inverse.reshape(-1)


def compute_trajectory_terms(
    robot: Robot,
    q: FloatArray,
    v: FloatArray,
    a: FloatArray,
    contact: BoolArray,
    *,
    contact_model: str | None = None,
    coriolis: bool = True,
) -> TrajectoryTerms:
    """Inverse dynamics, foot Jacobians and foot accelerations of N samples (trajectory mode).

    Per sample: one ``rnea``, one second-order ``forwardKinematics``, one
    ``computeJointJacobians`` and, per stance leg, one frame Jacobian and one frame acceleration.
    Inputs are assumed validated by the caller (:func:`quadruped_dyn.torques.solve_sequence`).

    Args:
        robot: The robot.
        q: Configurations, shape (N, nq).
        v: Velocities [m/s, rad/s], shape (N, nv).
        a: Planned accelerations ẍ [m/s², rad/s²], shape (N, nv).
        contact: Stance flags, shape (N, L) bool.
        contact_model: ``"point"``, ``"paper"`` or ``"flat"``; default the robot's.
        coriolis: Velocity terms in ``tau`` (True) or the paper's assumption 4 (False).

    Returns:
        The terms.

    Raises:
        InvalidInput: Unknown contact model, or a sole-based model on a robot without sole.
    """
    model_name = contact_model or robot.contact_model
    if model_name not in CONTACT_MODELS:
        raise InvalidInput("contact_model", f"{model_name!r}; valid: {CONTACT_MODELS}")
    if model_name != "point" and robot.sole is None and np.any(contact):
        raise InvalidInput(
            "contact_model", f"{model_name!r} needs a sole; robot {robot.name} has none"
        )
    pmodel, data = robot.model, robot.data
    N, L, nv = q.shape[0], len(robot.legs), pmodel.nv
    tau = np.empty((N, nv))
    J = np.zeros((N, L, 6, nv))
    acc = np.zeros((N, L, 6))
    fids = robot.foot_frame_ids
    groups, inverse = stance_groups(contact)
    stance_idx = [groups[j] for j in inverse.tolist()]
    zero = np.zeros(nv)
    rnea, fk, jac = pin.rnea, pin.forwardKinematics, pin.computeJointJacobians
    frame_jac, frame_acc = pin.getFrameJacobian, pin.getFrameClassicalAcceleration
    for i in range(N):
        qi, vi, ai = q[i], v[i], a[i]
        tau[i] = rnea(pmodel, data, qi, vi if coriolis else zero, ai)
        legs = stance_idx[i]
        if legs:
            fk(pmodel, data, qi, vi, ai)
            jac(pmodel, data)
            Ji, acci = J[i], acc[i]
            for leg in legs:
                Ji[leg] = frame_jac(pmodel, data, fids[leg], _LWA)
                acci[leg] = frame_acc(pmodel, data, fids[leg], _LWA).vector
    return TrajectoryTerms(
        tau=tau, J=J, acc=acc, contact=contact, contact_model=model_name, coriolis=coriolis
    )
