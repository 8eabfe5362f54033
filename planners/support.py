r"""Pitch motion of a supporting leg, optimized with Galerkin's method (sec. 6.2.2, eq. 24-25).

Model. A planar (sagittal, world x-z) two-link supporting leg whose sole is a fixed pivot at the
origin. The thigh of length :math:`l_t` joins the hip pitch axis to the knee axis, the shank of
length :math:`l_s` the knee axis to the pivot. With the default ``pivot="sole"`` the ankle is
**locked** and the pivot is the sole centre: the shank is the rigid chain knee - ankle - foot, and
:math:`l_s` includes the ankle-to-sole segment (a point foot, the engine's ``point`` contact
model). With ``pivot="ankle"`` (:meth:`SupportLegModel.from_pinocchio` only) the ankle is a
**passive** pivot, as in the paper's inverted pendulum (sec. 3.2): :math:`l_s` ends at the ankle
axis, and heights are measured above it. Each link has a mass, a centre of mass (CoM) and a pitch
inertia about its CoM. The leg carries the supported mass :math:`M_s` at the hip: the share of the
body (and of the swinging legs) carried by this leg, e.g. :math:`M/j` for :math:`j` supporting
legs. The body does not pitch (its attitude is held by the rest of the robot), so the hip torque
reacts on a translating body; the leg's own thigh and shank are modelled separately and must not be
counted in :math:`M_s`.

Coordinates. The hip is at :math:`(x, h)` relative to the pivot: :math:`x` horizontal (forward),
:math:`h` the hip height. Absolute link angles :math:`\beta_1` (shank) and :math:`\beta_2` (thigh)
are rotations about the world :math:`+y` axis from the upward vertical (positive leaning forward):

.. math::

    x = l_s \sin\beta_1 + l_t \sin\beta_2, \qquad h = l_s \cos\beta_1 + l_t \cos\beta_2 .

For joints whose axis is :math:`+y` (Pinocchio ``RY``), the hip pitch angle is
:math:`q_1 = \beta_2` and the knee angle :math:`q_2 = \beta_1 - \beta_2`; ``knee_forward`` selects
the inverse-kinematics branch :math:`q_2 > 0` (knee ahead of the pivot-hip line). Torques
:math:`u_1` (hip pitch, on the thigh from the body) and :math:`u_2` (knee, on the shank from the
thigh) are about :math:`+y` too. They follow from inverse kinematics and the leg's exact
Lagrangian dynamics :math:`M(\beta)\ddot\beta + c(\beta, \dot\beta) + \partial V/\partial\beta = Q`
with :math:`Q = (u_2,\ u_1 - u_2)` (virtual work :math:`u_1 \delta q_1 + u_2 \delta q_2`).

Linearisation, eq. (24). About the nominal :math:`x = 0, h = h_0` at rest,

.. math::

    u_j = u_{0j} + \sum_{k=1}^{2} (h_{jk} \ddot x_k + g_{jk} x_k), \qquad x_1 = x,\ x_2 = h - h_0,

with :math:`h_{jk} = [T M J^{-1}]_{jk}`, :math:`g_{jk} = [T\, \partial^2 V/\partial\beta^2\,
J^{-1}]_{jk}` (analytic, :math:`J = \partial(x, h)/\partial\beta`, :math:`T` maps :math:`Q` to
:math:`u`), and the static torque :math:`u_0` that holds the nominal posture. Eq. (24) has no
constant term: like the paper's support energy (eq. 54, "the energy to compensate the gravity
according to the angles of the supporting legs"; the body weight is eq. 55's separate term) the
default ``include_static=False`` measures the torque relative to :math:`u_0`.

Steady walk. In a stance of duration :math:`T_{st} = \alpha T` (:math:`T/2` at :math:`\alpha = 0.5`)
the hip moves at the constant speed :math:`V_G = S/T_{st}` (eq. 11):
:math:`x(t) = -S/2 + V_G t`, :math:`t \in [0, T_{st}]`. The height is free; a steady walk needs
:math:`h(0) = h(T_{st})` and :math:`\dot h(0) = \dot h(T_{st})`.

Galerkin's method, eq. (25). :math:`E = \int_0^{T_{st}} \sum_j u_j^2\, dt` with

.. math::

    h(t) = h_0 + c_0 + d_3 B_3(t/T_{st}) + d_5 B_5(t/T_{st})
    + \sum_{i=1}^{n} \big(a_i \cos\omega_i t + b_i \sin\omega_i t\big),
    \qquad \omega_i = 2\pi i / T_{st}:

every basis function satisfies the periodicity, and together they are complete for it. The
harmonics alone would converge slowly (energy error of order :math:`1/n`), because the optimum's
:math:`\ddot h` jumps at the support exchange; the Bernoulli polynomials :math:`B_3, B_5` carry
exactly such jumps (see :class:`SupportMotion`). In the linear model :math:`u` is affine in the
coefficients, :math:`u = a(t) + B(t) c`, so :math:`E` is quadratic and its stationarity
conditions, the Galerkin equations :math:`K c = -f` with :math:`K = \int B^\top B\,dt`,
:math:`f = \int B^\top a\,dt`, are linear. The integrals use Gauss-Legendre nodes (exact to
rounding for these smooth integrands); the system is solved in a basis whose Bernoulli terms are
orthogonalised against the harmonics, which keeps :math:`K` well conditioned.

Symmetry. With :math:`\ddot x = 0`, :math:`u = u_0 + g_{\cdot 1} x + g_{\cdot 2}\delta h +
h_{\cdot 2}\delta\ddot h`. The substitution :math:`t \to T_{st} - t` maps :math:`x \to -x`, so if
:math:`\delta h(t)` is optimal then so is :math:`-\delta h(T_{st} - t)` (it flips the sign of
:math:`u - u_0`, which leaves :math:`E` unchanged when :math:`u_0` is not counted). The optimum
(unique, as :math:`K` is positive definite) is therefore **antisymmetric** about mid-stance: all
cosine coefficients vanish and the hip height at mid-stance equals its value at touch-down,
whatever the leg. A basis of cosines only (symmetric about mid-stance) would miss the optimum
entirely; this is why the sines are in. With ``include_static=True`` only :math:`c_0` changes, to
:math:`-g_{\cdot 2} \cdot u_0 / |g_{\cdot 2}|^2` (:math:`u_0` is orthogonal to every other basis
term): the linear model then raises or lowers the whole stance to unload the static torque. The
nonlinear model breaks the symmetry at second order in the stride (:func:`support_energy`,
:meth:`SupportMotion.energy_nonlinear`; its energy differs from the linear one by a relative
:math:`O(S^2)`).

What it gives. For a knee-forward leg (the tests' leg and Collie-2's) the optimal hip sinks during
the first half of the stance and rises through mid-stance, back to its touch-down height at
lift-off: :math:`h` *increases* while the hip passes over the foot, by about 0.15 S peak to peak
at T = 0.8 s (less at shorter periods, where raising and lowering costs inertial torque), but it
is not higher at mid-stance than at touch-down.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Literal, overload

import numpy as np
import scipy.linalg
import scipy.special
from numpy.typing import ArrayLike, NDArray

from planners.gaits import walking_speed
from quadruped_dyn.exceptions import (
    InvalidInput,
    SolverError,
    UnknownFrame,
    UnknownJoint,
    UnreachableTarget,
)
from quadruped_dyn.validation import finite_scalar_or_1d
from quadruped_dyn.validation import real_number as _finite

if TYPE_CHECKING:
    import pinocchio as pin

#: A value and its first two time derivatives: scalars for a scalar time, else arrays (N,).
_ValueAndRates = (
    tuple[float, float, float]
    | tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]
)

__all__ = [
    "SupportLegModel",
    "SupportLinearization",
    "SupportMotion",
    "optimize_support_height",
    "support_energy",
]

HeightProfile = Callable[
    [NDArray[np.float64]],
    tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]],
]
"""A hip-height profile: times [s] since touch-down, shape (N,) -> ``(h, hdot, hddot)``."""

_SINGULAR_TOL = 1e-9
"""Smallest admissible ``|sin(q_knee)|``: a straight knee is a kinematic singularity."""


def _com(name: str, value: object) -> tuple[float, float]:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InvalidInput(name, f"must be a pair (along, forward) [m], got {value!r}") from None
    if arr.shape != (2,) or not np.all(np.isfinite(arr)):
        raise InvalidInput(name, f"must be a finite pair (along, forward) [m], got {value!r}")
    return float(arr[0]), float(arr[1])


def _times(name: str, t: ArrayLike) -> tuple[NDArray[np.float64], bool]:
    arr = finite_scalar_or_1d(name, t, unit="s")
    return np.atleast_1d(arr), arr.ndim == 0


def _finite_arrays(**arrays: ArrayLike) -> list[NDArray[np.float64]]:
    out = [finite_scalar_or_1d(name, value) for name, value in arrays.items()]
    try:
        return list(np.broadcast_arrays(*out))
    except ValueError:
        shapes = {n: np.shape(v) for n, v in arrays.items()}
        raise InvalidInput("arrays", f"shapes do not broadcast: {shapes}") from None


@dataclass(frozen=True)
class SupportLinearization:
    r"""Coefficients of eq. (24) about the nominal posture :math:`x = 0, h = h_0` at rest.

    :math:`u = u_0 + h_{jk} \ddot x_k + g_{jk} x_k` with :math:`x_1 = x`, :math:`x_2 = h - h_0`;
    rows :math:`j` = (hip pitch, knee), columns :math:`k` = (x, h).

    Attributes:
        h_jk: Inertia coefficients, shape (2, 2) [N m s²/m = kg m].
        g_jk: Stiffness (gravity) coefficients, shape (2, 2) [N m/m = N].
        u0: Static torques (hip pitch, knee) at the nominal posture, shape (2,) [N m].
        q0: Nominal joint angles (hip pitch, knee) about +y, shape (2,) [rad].
    """

    h_jk: NDArray[np.float64]
    g_jk: NDArray[np.float64]
    u0: NDArray[np.float64]
    q0: NDArray[np.float64]


@dataclass(frozen=True)
class SupportLegModel:
    r"""Planar two-link supporting leg with a supported mass at the hip (module docstring).

    CoM offsets are given in the link's own frame with the leg straight and vertical:
    ``(along, forward)`` = distance below the link's upper joint axis along the link, and the
    offset toward +x (forward) perpendicular to it [m].

    Attributes:
        thigh_length: :math:`l_t`, hip pitch axis to knee axis [m], > 0.
        shank_length: :math:`l_s`, knee axis to the pivot [m], > 0 (to the sole centre when the
            ankle is locked, to the ankle axis when it is a passive pivot).
        thigh_mass: Thigh mass [kg], >= 0.
        shank_mass: Shank mass [kg], >= 0 (with a locked ankle: shank, ankle and foot links).
        thigh_com: Thigh CoM ``(along, forward)`` from the hip pitch axis [m].
        shank_com: Shank CoM ``(along, forward)`` from the knee axis [m].
        thigh_inertia: Thigh pitch inertia about its CoM [kg m²], >= 0.
        shank_inertia: Shank pitch inertia about its CoM [kg m²], >= 0.
        supported_mass: :math:`M_s`, mass carried at the hip [kg], >= 0.
        h0: Nominal hip height above the pivot at mid-stance (:math:`x = 0`) [m], strictly between
            :math:`|l_t - l_s|` and :math:`l_t + l_s` (a bent knee).
        knee_forward: Inverse-kinematics branch: ``True`` for the knee ahead of the pivot-hip line
            (knee angle :math:`q_2 > 0` about +y), ``False`` for behind it.
        gravity: Gravitational acceleration [m/s²], > 0, along world -z.
        leg: Leg name, used in error messages.

    Raises:
        InvalidInput: If a value is not finite or out of range.
    """

    thigh_length: float
    shank_length: float
    thigh_mass: float
    shank_mass: float
    thigh_com: tuple[float, float]
    shank_com: tuple[float, float]
    thigh_inertia: float
    shank_inertia: float
    supported_mass: float
    h0: float
    knee_forward: bool = True
    gravity: float = 9.81
    leg: str = "leg"
    _k: dict[str, float] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        for name in ("thigh_length", "shank_length"):
            set_(self, name, _finite(name, getattr(self, name), minimum=0.0, strict=True))
        for name in (
            "thigh_mass",
            "shank_mass",
            "thigh_inertia",
            "shank_inertia",
            "supported_mass",
        ):
            set_(self, name, _finite(name, getattr(self, name), minimum=0.0))
        set_(self, "gravity", _finite("gravity", self.gravity, minimum=0.0, strict=True))
        set_(self, "thigh_com", _com("thigh_com", self.thigh_com))
        set_(self, "shank_com", _com("shank_com", self.shank_com))
        set_(self, "knee_forward", bool(self.knee_forward))
        lt, ls = self.thigh_length, self.shank_length
        h0 = _finite("h0", self.h0)
        if not (abs(lt - ls) < h0 < lt + ls):
            raise InvalidInput(
                "h0",
                f"nominal hip height must lie strictly between |l_t - l_s| = {abs(lt - ls):.6g} m "
                f"and l_t + l_s = {lt + ls:.6g} m (a bent knee), got {self.h0!r}",
            )
        set_(self, "h0", h0)
        # Lagrangian aggregates. Each body contributes m * (A e1 + B n1 + C e2 + D n2), with
        # e(b) = (sin b, cos b), n(b) = (cos b, -sin b), e1 = e(beta1), e2 = e(beta2).
        d_t, f_t = self.thigh_com
        d_s, f_s = self.shank_com
        bodies = (
            (self.shank_mass, ls - d_s, f_s, 0.0, 0.0),
            (self.thigh_mass, ls, 0.0, lt - d_t, f_t),
            (self.supported_mass, ls, 0.0, lt, 0.0),
        )
        k = {
            "M11": self.shank_inertia,
            "M22": self.thigh_inertia,
            "kc": 0.0,
            "ks": 0.0,
            "mA": 0.0,
            "mB": 0.0,
            "mC": 0.0,
            "mD": 0.0,
        }
        for m, A, B, C, D in bodies:
            k["M11"] += m * (A * A + B * B)
            k["M22"] += m * (C * C + D * D)
            k["kc"] += m * (A * C + B * D)
            k["ks"] += m * (A * D - B * C)
            k["mA"] += m * A
            k["mB"] += m * B
            k["mC"] += m * C
            k["mD"] += m * D
        set_(self, "_k", k)

    # ----------------------------------------------------------------------------------------
    # Construction from a Pinocchio model.

    @classmethod
    def from_pinocchio(
        cls,
        model: pin.Model,
        leg: str,
        *,
        supported_mass: float,
        q_stand: ArrayLike | None = None,
        hip_pitch: str = "{leg}_hip_pitch",
        knee: str = "{leg}_knee_pitch",
        foot: str = "{leg}_foot",
        h0: float | None = None,
        knee_forward: bool | None = None,
        pivot: Literal["sole", "ankle"] = "sole",
        ankle: str = "{leg}_ankle_pitch",
        default_height_ratio: float = 0.85,
    ) -> SupportLegModel:
        r"""Read the leg's lengths, masses, CoMs and inertias from a Pinocchio model.

        Kept in one piece: one reading of a leg off the model at the neutral pose (joint ids, axis
        signs, lengths, lumped masses and inertias) whose local helpers share the model, its data
        and the joint ids; split, every step would take all of them.

        The model must have the leg straight and vertical at :math:`q = 0` (``pin.neutral``), with
        the hip pitch and knee axes along world :math:`\pm y`. Geometry is read at that
        configuration: :math:`l_t` from the hip pitch to the knee joint origin, :math:`l_s` from the
        knee joint origin to the ``foot`` frame (``pivot="sole"``: ankle locked at 0, the shank is
        every body in the knee's subtree) or to the ankle joint origin (``pivot="ankle"``: passive
        ankle, the shank is the knee's subtree without the ankle's). The thigh is every body in the
        hip pitch joint's subtree but not in the knee's (so a hip roll link is *not* included; it
        translates with the body and belongs to ``supported_mass``). Masses, CoMs and pitch
        inertias (world :math:`I_{yy}` about the CoM) come from ``model.inertias``, placed with
        ``data.oMi``.

        Args:
            model: The robot model; any root joint (free flyer, the paper's PX-PY-PZ-RX-RY, fixed).
            leg: Leg name substituted for ``{leg}`` in the joint and frame names, e.g. ``"FR"``.
            supported_mass: :math:`M_s` [kg], the mass this leg carries at the hip.
            q_stand: Optional standing configuration, shape (nq,). Its hip pitch and knee angles
                give ``h0`` (the hip height above the pivot of the planar leg, the hip's horizontal
                offset and the hip roll being ignored) and the knee branch.
            hip_pitch: Hip pitch joint name pattern.
            knee: Knee pitch joint name pattern.
            foot: Sole-centre frame name pattern.
            h0: Nominal hip height [m]; overrides ``q_stand``.
            knee_forward: Knee branch; overrides the one found from ``q_stand``. Default (no
                ``q_stand``): ``True``, an assumption.
            pivot: ``"sole"`` (locked ankle, point foot) or ``"ankle"`` (passive ankle pivot).
            ankle: Ankle pitch joint name pattern (used with ``pivot="ankle"``).
            default_height_ratio: Without ``h0`` and ``q_stand``, ``h0`` is this fraction of
                :math:`l_t + l_s` (an assumption: a slightly bent knee).

        Returns:
            The planar leg model.

        Raises:
            UnknownJoint: If a joint name is not in the model.
            UnknownFrame: If the foot frame is not in the model.
            InvalidInput: If the leg is not straight and vertical at q = 0, an axis is not along
                :math:`\pm y`, or an argument is invalid.
        """
        import pinocchio as pin

        if pivot not in ("sole", "ankle"):
            raise InvalidInput("pivot", f"must be 'sole' or 'ankle', got {pivot!r}")
        names = list(model.names)

        def joint_id(pattern: str) -> int:
            name = pattern.format(leg=leg)
            if not model.existJointName(name):
                raise UnknownJoint(name, names[1:])
            jid = int(model.getJointId(name))
            if model.joints[jid].nv != 1:
                raise InvalidInput("model", f"joint {name} must have one degree of freedom")
            return jid

        j_hip = joint_id(hip_pitch)
        j_knee = joint_id(knee)
        j_ankle = joint_id(ankle) if pivot == "ankle" else None
        foot_name = foot.format(leg=leg)
        if pivot == "sole" and not model.existFrame(foot_name):
            raise UnknownFrame(foot_name, [f.name for f in model.frames])
        if pivot == "sole" and model.frames[model.getFrameId(foot_name)].parentJoint not in set(
            model.subtrees[j_knee]
        ):
            raise InvalidInput("foot", f"frame {foot_name} is not below joint {names[j_knee]}")
        M_s = _finite("supported_mass", supported_mass, minimum=0.0)

        data = model.createData()
        q0 = pin.neutral(model)
        pin.forwardKinematics(model, data, q0)
        pin.updateFramePlacements(model, data)
        pin.computeJointJacobians(model, data, q0)

        def axis_sign(jid: int) -> float:
            w = pin.getJointJacobian(model, data, jid, pin.ReferenceFrame.WORLD)[
                3:, model.joints[jid].idx_v
            ]
            if abs(abs(w[1]) - 1.0) > 1e-9:
                raise InvalidInput(
                    "model",
                    f"joint {names[jid]} axis must be along world +-y at q = 0, got {w.round(6)}",
                )
            return 1.0 if w[1] > 0 else -1.0

        s_hip, s_knee = axis_sign(j_hip), axis_sign(j_knee)
        p_hip = np.array(data.oMi[j_hip].translation)
        p_knee = np.array(data.oMi[j_knee].translation)
        if j_ankle is not None:
            p_piv = np.array(data.oMi[j_ankle].translation)
        else:
            p_piv = np.array(data.oMf[model.getFrameId(foot_name)].translation)
        l_t = p_hip[2] - p_knee[2]
        l_s = p_knee[2] - p_piv[2]
        scale = max(abs(l_t) + abs(l_s), 1e-12)
        if (
            l_t <= 0.0
            or l_s <= 0.0
            or abs(p_hip[0] - p_knee[0]) > 1e-9 * scale
            or abs(p_knee[0] - p_piv[0]) > 1e-9 * scale
        ):
            raise InvalidInput(
                "model",
                f"leg {leg} must be straight and vertical at q = 0 (hip above knee above pivot in "
                f"x-z), got hip {p_hip.round(6)}, knee {p_knee.round(6)}, pivot {p_piv.round(6)}",
            )

        sub_hip = set(model.subtrees[j_hip])
        sub_knee = set(model.subtrees[j_knee])
        shank_joints = sub_knee - (set(model.subtrees[j_ankle]) if j_ankle is not None else set())

        def lumped(joints: set[int], origin: NDArray[np.float64]) -> tuple[float, tuple, float]:
            total = pin.Inertia.Zero()
            for jid in sorted(joints):
                total = total + data.oMi[jid].act(model.inertias[jid])
            mass = float(total.mass)
            if mass <= 0.0:
                return 0.0, (0.0, 0.0), 0.0
            c = np.array(total.lever)
            return (
                mass,
                (float(origin[2] - c[2]), float(c[0] - origin[0])),
                float(total.inertia[1, 1]),
            )

        m_t, com_t, I_t = lumped(sub_hip - sub_knee, p_hip)
        m_s, com_s, I_s = lumped(shank_joints, p_knee)
        g = -float(np.asarray(model.gravity.linear)[2])

        kf = True if knee_forward is None else bool(knee_forward)
        if q_stand is not None:
            q = np.asarray(q_stand, dtype=float)
            if q.shape != (model.nq,) or not np.all(np.isfinite(q)):
                raise InvalidInput("q_stand", f"must be finite with shape ({model.nq},)")
            b2 = s_hip * q[model.joints[j_hip].idx_q]
            qk = s_knee * q[model.joints[j_knee].idx_q]
            if h0 is None:
                h0 = l_s * math.cos(b2 + qk) + l_t * math.cos(b2)
            if knee_forward is None:
                kf = qk > 0.0
        if h0 is None:
            ratio = _finite("default_height_ratio", default_height_ratio)
            h0 = ratio * (l_t + l_s)
        return cls(
            thigh_length=float(l_t),
            shank_length=float(l_s),
            thigh_mass=m_t,
            shank_mass=m_s,
            thigh_com=com_t,
            shank_com=com_s,
            thigh_inertia=I_t,
            shank_inertia=I_s,
            supported_mass=M_s,
            h0=float(h0),
            knee_forward=kf,
            gravity=g,
            leg=leg,
        )

    # ----------------------------------------------------------------------------------------
    # Kinematics and dynamics.

    def _angles(
        self, x: NDArray[np.float64], h: NDArray[np.float64], t: NDArray[np.float64] | None
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        lt, ls = self.thigh_length, self.shank_length
        d = np.hypot(x, h)
        cos_g = (ls * ls + d * d - lt * lt) / (2.0 * ls * np.maximum(d, 1e-300))
        bad = ~(np.abs(cos_g) < 1.0) | (d <= 0.0)
        gamma = np.arccos(np.clip(cos_g, -1.0, 1.0))
        psi = np.arctan2(x, h)
        b1 = psi + gamma if self.knee_forward else psi - gamma
        b2 = np.arctan2(x - ls * np.sin(b1), h - ls * np.cos(b1))
        bad |= np.abs(np.sin(b1 - b2)) < _SINGULAR_TOL
        if np.any(bad):
            i = int(np.flatnonzero(bad)[0])
            time = float(t[i]) if t is not None else float("nan")
            raise UnreachableTarget(
                self.leg,
                time,
                (float(x[i]), 0.0, float(h[i])),
                f"hip at distance {d[i]:.6g} m from the pivot; reachable without a straight knee: "
                f"({abs(lt - ls):.6g}, {lt + ls:.6g}) m",
            )
        return b1, b2

    def joint_angles(self, x: ArrayLike, h: ArrayLike) -> NDArray[np.float64]:
        r"""Inverse kinematics: hip pitch and knee angles for a hip position.

        Args:
            x: Hip horizontal position relative to the pivot [m], scalar or shape (N,).
            h: Hip height above the pivot [m], same shape as ``x``.

        Returns:
            ``(q_1, q_2)`` = (hip pitch :math:`\beta_2`, knee :math:`\beta_1 - \beta_2`) about +y
            [rad], shape (N, 2) or (2,) for scalars.

        Raises:
            InvalidInput: If an input is not finite or the shapes do not broadcast.
            UnreachableTarget: If the hip is out of reach or the knee would be straight.
        """
        xa, hs = _finite_arrays(x=x, h=h)
        b1, b2 = self._angles(np.atleast_1d(xa), np.atleast_1d(hs), None)
        q = np.stack([b2, b1 - b2], axis=-1)
        return q[0] if xa.ndim == 0 else q

    def inverse_dynamics(
        self,
        *,
        x: ArrayLike,
        h: ArrayLike,
        xdot: ArrayLike,
        hdot: ArrayLike,
        xddot: ArrayLike,
        hddot: ArrayLike,
        t: ArrayLike | None = None,
    ) -> NDArray[np.float64]:
        r"""Exact joint torques for a hip motion (nonlinear model, Coriolis terms included).

        Args:
            x: Hip horizontal position relative to the pivot [m], shape (N,) (or scalars).
            h: Hip height above the pivot [m], shape (N,).
            xdot: Hip horizontal velocity [m/s], shape (N,).
            hdot: Hip vertical velocity [m/s], shape (N,).
            xddot: Hip horizontal acceleration [m/s²], shape (N,).
            hddot: Hip vertical acceleration [m/s²], shape (N,).
            t: Sample times [s], shape (N,), only for error messages.

        Returns:
            Torques ``(u_1, u_2)`` = (hip pitch, knee) about +y [N m], shape (N, 2), or (2,) for
            scalar inputs.

        Raises:
            InvalidInput: If an input is not finite or the shapes do not broadcast.
            UnreachableTarget: If a hip position is out of reach or the knee would be straight.
        """
        arrs = _finite_arrays(x=x, h=h, xdot=xdot, hdot=hdot, xddot=xddot, hddot=hddot)
        scalar = arrs[0].ndim == 0
        X, Hh, Xd, Hd, Xdd, Hdd = (np.atleast_1d(a) for a in arrs)
        tt = None if t is None else np.broadcast_to(np.asarray(t, dtype=float), X.shape)
        b1, b2 = self._angles(X, Hh, tt)
        u = self._torques(b1, b2, Xd, Hd, Xdd, Hdd)
        return u[0] if scalar else u

    def _torques(self, b1, b2, Xd, Hd, Xdd, Hdd) -> NDArray[np.float64]:
        lt, ls, k, g = self.thigh_length, self.shank_length, self._k, self.gravity
        s1, c1, s2, c2 = np.sin(b1), np.cos(b1), np.sin(b2), np.cos(b2)
        det = ls * lt * np.sin(b1 - b2)
        # J = [[ls c1, lt c2], [-ls s1, -lt s2]]; J^-1 = [[-lt s2, -lt c2], [ls s1, ls c1]] / det.
        bd1 = (-lt * s2 * Xd - lt * c2 * Hd) / det
        bd2 = (ls * s1 * Xd + ls * c1 * Hd) / det
        rx = Xdd + ls * s1 * bd1**2 + lt * s2 * bd2**2  # Xddot - Jdot beta_dot
        rh = Hdd + ls * c1 * bd1**2 + lt * c2 * bd2**2
        bdd1 = (-lt * s2 * rx - lt * c2 * rh) / det
        bdd2 = (ls * s1 * rx + ls * c1 * rh) / det
        delta = b1 - b2
        M12 = k["kc"] * np.cos(delta) + k["ks"] * np.sin(delta)
        dM12 = -k["kc"] * np.sin(delta) + k["ks"] * np.cos(delta)
        Q1 = k["M11"] * bdd1 + M12 * bdd2 - dM12 * bd2**2 - g * (k["mA"] * s1 + k["mB"] * c1)
        Q2 = M12 * bdd1 + k["M22"] * bdd2 + dM12 * bd1**2 - g * (k["mC"] * s2 + k["mD"] * c2)
        return np.stack([Q1 + Q2, Q1], axis=-1)

    def static_torque(self) -> NDArray[np.float64]:
        """Torques (hip pitch, knee) [N m], shape (2,), holding the nominal posture ``(0, h0)``."""
        return self.linearization().u0

    def linearization(self) -> SupportLinearization:
        r"""Analytic coefficients :math:`h_{jk}, g_{jk}` of eq. (24) and the static torque.

        Returns:
            The linearisation about :math:`x = 0, h = h_0` at rest.
        """
        lt, ls, k, g = self.thigh_length, self.shank_length, self._k, self.gravity
        b1a, b2a = self._angles(np.array([0.0]), np.array([self.h0]), None)
        b1, b2 = float(b1a[0]), float(b2a[0])
        s1, c1, s2, c2 = math.sin(b1), math.cos(b1), math.sin(b2), math.cos(b2)
        det = ls * lt * math.sin(b1 - b2)
        Jinv = np.array([[-lt * s2, -lt * c2], [ls * s1, ls * c1]]) / det
        M12 = k["kc"] * math.cos(b1 - b2) + k["ks"] * math.sin(b1 - b2)
        M = np.array([[k["M11"], M12], [M12, k["M22"]]])
        hess = np.diag([-g * (k["mA"] * c1 - k["mB"] * s1), -g * (k["mC"] * c2 - k["mD"] * s2)])
        dV = np.array([-g * (k["mA"] * s1 + k["mB"] * c1), -g * (k["mC"] * s2 + k["mD"] * c2)])
        Tq = np.array([[1.0, 1.0], [1.0, 0.0]])  # (Q1, Q2) -> (u_hip, u_knee)
        return SupportLinearization(
            h_jk=Tq @ M @ Jinv,
            g_jk=Tq @ hess @ Jinv,
            u0=Tq @ dV,
            q0=np.array([b2, b1 - b2]),
        )


# --------------------------------------------------------------------------------------------
# Steady-walk stance and the energy of eq. (25).


@dataclass(frozen=True)
class _Stance:
    stride: float
    period: float
    duty_factor: float
    duration: float
    speed: float

    def hip_x(self, t: NDArray[np.float64]):
        x = -0.5 * self.stride + self.speed * t
        return x, np.full_like(t, self.speed), np.zeros_like(t)


def _stance(stride: float, period: float, duty_factor: float) -> _Stance:
    S = _finite("stride", stride, minimum=0.0)
    T = _finite("period", period, minimum=0.0, strict=True)
    alpha = _finite("duty_factor", duty_factor, minimum=0.0, strict=True)
    if alpha >= 1.0:
        raise InvalidInput("duty_factor", f"must be in (0, 1), got {duty_factor!r}")
    return _Stance(S, T, alpha, alpha * T, float(walking_speed(S, T, alpha)))


@functools.lru_cache(maxsize=32)
def _legendre(n: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    xg, wg = scipy.special.roots_legendre(n)  # banded eigensolver: fast for large n
    xg.setflags(write=False)
    wg.setflags(write=False)
    return xg, wg


def _gauss(n: int, duration: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Gauss-Legendre nodes and weights on ``[0, duration]``."""
    xg, wg = _legendre(int(n))
    return 0.5 * duration * (xg + 1.0), 0.5 * duration * wg


N_BERNOULLI = 2
"""Number of Bernoulli polynomials in the basis (:math:`B_3`, :math:`B_5`), before the harmonics."""


def _basis(t: NDArray[np.float64], n: int, duration: float):
    r"""Basis and its first and second time derivatives at times in ``[0, duration]``.

    Columns: ``[1, B3(s), B5(s), cos w1 t, sin w1 t, ..., cos wn t, sin wn t]``, ``s = t/duration``.
    """
    T = duration
    w = 2.0 * np.pi * np.arange(1, n + 1) / T
    wt = t[:, None] * w[None, :]
    c, sn = np.cos(wt), np.sin(wt)
    s = t / T
    N = t.size
    m = 1 + N_BERNOULLI + 2 * n
    phi = np.empty((N, m))
    dphi = np.empty_like(phi)
    ddphi = np.empty_like(phi)
    phi[:, 0], dphi[:, 0], ddphi[:, 0] = 1.0, 0.0, 0.0
    # B3 = s^3 - 3/2 s^2 + s/2, B3' = 3 B2, B3'' = 6 B1 = 6 s - 3 (per unit s).
    phi[:, 1] = s * (s * (s - 1.5) + 0.5)
    dphi[:, 1] = (3.0 * s * s - 3.0 * s + 0.5) / T
    ddphi[:, 1] = (6.0 * s - 3.0) / T**2
    # B5 = s^5 - 5/2 s^4 + 5/3 s^3 - s/6, B5' = 5 B4, B5'' = 20 B3.
    phi[:, 2] = s * (s * s * (s * (s - 2.5) + 5.0 / 3.0) - 1.0 / 6.0)
    dphi[:, 2] = 5.0 * (s * s * (s * (s - 2.0) + 1.0) - 1.0 / 30.0) / T
    ddphi[:, 2] = 20.0 * phi[:, 1] / T**2
    k = 1 + N_BERNOULLI
    phi[:, k::2], phi[:, k + 1 :: 2] = c, sn
    dphi[:, k::2], dphi[:, k + 1 :: 2] = -w * sn, w * c
    ddphi[:, k::2], ddphi[:, k + 1 :: 2] = -(w**2) * c, -(w**2) * sn
    return phi, dphi, ddphi


def _bernoulli_tails(n: int) -> NDArray[np.float64]:
    r"""Matrix ``P`` with ``basis @ P`` = basis with B3, B5 replaced by their Fourier tails.

    :math:`B_3(s) = 12 \sum_k \sin(2\pi k s)/(2\pi k)^3` and
    :math:`B_5(s) = -240 \sum_k \sin(2\pi k s)/(2\pi k)^5` on :math:`[0, 1]`; removing the first
    ``n`` terms leaves functions orthogonal to the harmonics, which keeps the least-squares problem
    well conditioned. ``P`` maps coefficients of the tail basis to coefficients of the raw basis.
    """
    m = 1 + N_BERNOULLI + 2 * n
    P = np.eye(m)
    k = np.arange(1, n + 1)
    sin_cols = 1 + N_BERNOULLI + 2 * (k - 1) + 1
    P[sin_cols, 1] = -12.0 / (2.0 * np.pi * k) ** 3
    P[sin_cols, 2] = 240.0 / (2.0 * np.pi * k) ** 5
    return P


def _stance_phase_times(t: NDArray[np.float64], duration: float) -> NDArray[np.float64]:
    """Keep times in ``[0, duration]``; reduce the others modulo ``duration``."""
    inside = (t >= 0.0) & (t <= duration)
    return np.where(inside, t, t - np.floor(t / duration) * duration)


def _linear_torques(
    lin: SupportLinearization,
    x: NDArray[np.float64],
    xdd: NDArray[np.float64],
    dh: NDArray[np.float64],
    dhdd: NDArray[np.float64],
    include_static: bool,
) -> NDArray[np.float64]:
    u = np.outer(x, lin.g_jk[:, 0]) + np.outer(dh, lin.g_jk[:, 1])
    u += np.outer(xdd, lin.h_jk[:, 0]) + np.outer(dhdd, lin.h_jk[:, 1])
    if include_static:
        u += lin.u0
    return u


def support_energy(
    model: SupportLegModel,
    height: HeightProfile,
    *,
    stride: float,
    period: float,
    duty_factor: float = 0.5,
    nonlinear: bool = True,
    include_static: bool = False,
    n_quad: int = 200,
) -> float:
    r"""Energy of eq. (25), :math:`E = \int_0^{\alpha T} \sum_j u_j^2 dt`, for a given hip height.

    Args:
        model: The supporting leg.
        height: The hip height profile: times since touch-down [s], shape (N,) ->
            ``(h, hdot, hddot)`` [m, m/s, m/s²], each shape (N,); e.g. ``SupportMotion.evaluate``.
        stride: Relative stride to the body :math:`S` [m], >= 0.
        period: Period :math:`T` [s], > 0.
        duty_factor: Duty factor :math:`\alpha \in (0, 1)`; the stance lasts :math:`\alpha T`.
        nonlinear: ``True`` for the exact inverse dynamics, ``False`` for the linear eq. (24).
        include_static: Count the full torque (``True``) or, as eq. (24), its deviation from the
            nominal static torque :math:`u_0` (``False``).
        n_quad: Number of Gauss-Legendre nodes over the stance, >= 2.

    Returns:
        :math:`E` [N² m² s].

    Raises:
        InvalidInput: If an argument is out of range or ``height`` returns wrong shapes.
        UnreachableTarget: If (nonlinear model) the hip leaves the leg's reach.
    """
    st = _stance(stride, period, duty_factor)
    if int(n_quad) != n_quad or n_quad < 2:
        raise InvalidInput("n_quad", f"must be an integer >= 2, got {n_quad!r}")
    tq, wq = _gauss(int(n_quad), st.duration)
    x, xd, xdd = st.hip_x(tq)
    try:
        h, hd, hdd = (np.asarray(v, dtype=float) for v in height(tq))
    except (TypeError, ValueError) as exc:
        raise InvalidInput("height", f"must return (h, hdot, hddot) arrays: {exc}") from None
    if not (h.shape == hd.shape == hdd.shape == tq.shape):
        raise InvalidInput("height", f"must return three arrays of shape {tq.shape}")
    if nonlinear:
        u = model.inverse_dynamics(x=x, h=h, xdot=xd, hdot=hd, xddot=xdd, hddot=hdd, t=tq)
        if not include_static:
            u = u - model.static_torque()
    else:
        lin = model.linearization()
        u = _linear_torques(lin, x, xdd, h - model.h0, hdd, include_static)
    return float(wq @ np.sum(u * u, axis=1))


@dataclass(frozen=True, eq=False)
class SupportMotion:
    r"""Optimal hip height of a supporting leg over one stance (Galerkin's method, eq. 24-25).

    The height, as a function of the time since touch-down :math:`t \in [0, T_{st}]`, is
    :math:`h(t) = h_0 + \sum_i c_i \varphi_i(t)` with the basis (:math:`s = t/T_{st}`,
    :math:`\omega_i = 2\pi i/T_{st}`)

    .. math::

        \varphi = (1,\ B_3(s),\ B_5(s),\ \cos\omega_1 t,\ \sin\omega_1 t,\ \ldots,\
        \cos\omega_n t,\ \sin\omega_n t),

    where :math:`B_3 = s^3 - \tfrac32 s^2 + \tfrac12 s` and
    :math:`B_5 = s^5 - \tfrac52 s^4 + \tfrac53 s^3 - \tfrac16 s` are Bernoulli polynomials. Every
    basis function satisfies the steady-walk periodicity :math:`h(0) = h(T_{st})`,
    :math:`\dot h(0) = \dot h(T_{st})`. The harmonics are periodic in every derivative; but the
    optimum is not: because :math:`x` jumps from :math:`S/2` back to :math:`-S/2` at the support
    exchange, its :math:`\ddot h` (and :math:`h^{(4)}`) jump there, which harmonics alone capture
    only with an energy error of order :math:`1/n`. :math:`B_3` carries exactly such a jump of the
    second derivative and :math:`B_5` of the fourth, so that the remaining error decays fast.

    The profile repeats with period :math:`T_{st}`; at :math:`\alpha = 0.5` the stances of the
    two supporting pairs tile time, so ``evaluate`` also gives the body height at any time measured
    from a touch-down.

    Attributes:
        model: The supporting leg.
        coefficients: :math:`c`, shape (2n + 3,) [m], in the basis order above.
        h0: Nominal hip height [m] (``model.h0``).
        stride: Relative stride to the body :math:`S` [m].
        period: Period :math:`T` [s].
        duty_factor: Duty factor :math:`\alpha`.
        stance_duration: :math:`T_{st} = \alpha T` [s].
        speed: Walking speed :math:`V_G = S/T_{st}` [m/s]; the hip moves as
            :math:`x(t) = -S/2 + V_G t`.
        n_basis: Number of harmonics :math:`n`.
        include_static: Whether the energy counts the static torque :math:`u_0` (see module).
        energy: :math:`E` of eq. (25), linear model (eq. 24), at the optimum [N² m² s].
        energy_constant_height: :math:`E` with :math:`h \equiv h_0` [N² m² s].
        h_min: Lowest hip height over the stance [m] (dense samples refined by Newton steps).
        h_max: Highest hip height over the stance [m] (likewise).
        height_change: ``h_max - h_min`` [m].
        mid_stance_rise: :math:`h(T_{st}/2) - h(0)` [m]: the rise from touch-down to mid-stance.
        linearization: The coefficients of eq. (24) used.
    """

    model: SupportLegModel
    coefficients: NDArray[np.float64]
    h0: float
    stride: float
    period: float
    duty_factor: float
    stance_duration: float
    speed: float
    n_basis: int
    include_static: bool
    energy: float
    energy_constant_height: float
    h_min: float
    h_max: float
    height_change: float
    mid_stance_rise: float
    linearization: SupportLinearization

    @property
    def rises_at_mid_stance(self) -> bool:
        """Whether the hip is higher at mid-stance than at touch-down (by > 1e-9 of the change)."""
        return self.mid_stance_rise > 1e-9 * max(self.height_change, 1e-300)

    @property
    def bernoulli_coefficients(self) -> NDArray[np.float64]:
        r"""Coefficients of :math:`B_3(s)` and :math:`B_5(s)`, shape (2,) [m]."""
        return self.coefficients[1 : 1 + N_BERNOULLI]

    @property
    def cos_coefficients(self) -> NDArray[np.float64]:
        r"""Coefficients :math:`a_i` of :math:`\cos\omega_i t`, shape (n,) [m]."""
        return self.coefficients[1 + N_BERNOULLI :: 2]

    @property
    def sin_coefficients(self) -> NDArray[np.float64]:
        r"""Coefficients :math:`b_i` of :math:`\sin\omega_i t`, shape (n,) [m]."""
        return self.coefficients[2 + N_BERNOULLI :: 2]

    @overload
    def evaluate(self, t: float) -> tuple[float, float, float]: ...
    @overload
    def evaluate(
        self, t: NDArray[Any] | Sequence[float]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]: ...
    def evaluate(self, t: ArrayLike) -> _ValueAndRates:
        """Hip height and its exact time derivatives.

        Args:
            t: Time since the leg's touch-down [s], scalar or shape (N,). Times in
                ``[0, stance_duration]`` are the stance itself (at ``stance_duration`` the values
                are the limits from inside the stance); other times are reduced modulo
                ``stance_duration`` (the periodic steady walk).

        Returns:
            ``(h, hdot, hddot)`` [m, m/s, m/s²], each of shape (N,) or scalars.

        Raises:
            InvalidInput: If ``t`` is not finite or not at most 1-D.
        """
        tt, scalar = _times("t", t)
        tt = _stance_phase_times(tt, self.stance_duration)
        phi, dphi, ddphi = _basis(tt, self.n_basis, self.stance_duration)
        c = self.coefficients
        h, hd, hdd = self.h0 + phi @ c, dphi @ c, ddphi @ c
        if scalar:
            return float(h[0]), float(hd[0]), float(hdd[0])
        return h, hd, hdd

    @overload
    def hip_x(self, t: float) -> tuple[float, float, float]: ...
    @overload
    def hip_x(
        self, t: NDArray[Any] | Sequence[float]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]: ...
    def hip_x(self, t: ArrayLike) -> _ValueAndRates:
        """Prescribed hip horizontal motion relative to the pivot, ``x = -S/2 + V_G t``.

        Args:
            t: Time since touch-down [s], scalar or shape (N,), in ``[0, stance_duration]``.

        Returns:
            ``(x, xdot, xddot)`` [m, m/s, m/s²], each of shape (N,) or scalars.

        Raises:
            InvalidInput: If ``t`` is not finite or not at most 1-D.
        """
        tt, scalar = _times("t", t)
        st = _Stance(self.stride, self.period, self.duty_factor, self.stance_duration, self.speed)
        x, xd, xdd = st.hip_x(tt)
        if scalar:
            return float(x[0]), float(xd[0]), float(xdd[0])
        return x, xd, xdd

    def torques(self, t: ArrayLike, *, nonlinear: bool = False) -> NDArray[np.float64]:
        """Joint torques (hip pitch, knee) along the motion.

        Args:
            t: Time since touch-down [s], scalar or shape (N,), in ``[0, stance_duration]``.
            nonlinear: Exact inverse dynamics (``True``) or the linear eq. (24) (``False``).

        Returns:
            Torques [N m], shape (N, 2) or (2,); relative to the static torque :math:`u_0` unless
            ``include_static``.

        Raises:
            InvalidInput: If ``t`` is not finite or not at most 1-D.
            UnreachableTarget: If (nonlinear) the hip leaves the leg's reach.
        """
        tt, scalar = _times("t", t)
        x, xd, xdd = self.hip_x(tt)
        h, hd, hdd = self.evaluate(tt)
        if nonlinear:
            u = self.model.inverse_dynamics(x=x, h=h, xdot=xd, hdot=hd, xddot=xdd, hddot=hdd, t=tt)
            if not self.include_static:
                u = u - self.linearization.u0
        else:
            u = _linear_torques(self.linearization, x, xdd, h - self.h0, hdd, self.include_static)
        return u[0] if scalar else u

    def energy_nonlinear(self, *, n_quad: int = 200) -> float:
        """Energy of eq. (25) of this height profile under the exact (nonlinear) leg dynamics.

        Args:
            n_quad: Number of Gauss-Legendre nodes over the stance.

        Returns:
            :math:`E` [N² m² s], with the same ``include_static`` convention as :attr:`energy`.

        Raises:
            UnreachableTarget: If the hip leaves the leg's reach.
        """
        return support_energy(
            self.model,
            self.evaluate,
            stride=self.stride,
            period=self.period,
            duty_factor=self.duty_factor,
            nonlinear=True,
            include_static=self.include_static,
            n_quad=n_quad,
        )


def _extrema(c: NDArray[np.float64], n: int, duration: float) -> tuple[float, float]:
    """Smallest and largest of ``basis @ c`` over the stance: dense samples, then Newton steps."""
    ts = np.linspace(0.0, duration, 32 * n + 65)
    h = _basis(ts, n, duration)[0] @ c
    dt = ts[1] - ts[0]

    def refine(i: int, sign: float) -> float:
        t, best = float(ts[i]), sign * float(h[i])
        lo, hi = max(0.0, t - dt), min(duration, t + dt)
        for _ in range(8):  # Newton on hdot = 0 inside the bracketing sample interval
            _, dphi, ddphi = _basis(np.array([t]), n, duration)
            hd, hdd = float(dphi[0] @ c), float(ddphi[0] @ c)
            if hdd == 0.0 or not (lo <= t - hd / hdd <= hi):
                break
            t -= hd / hdd
        val = sign * float((_basis(np.array([t]), n, duration)[0] @ c)[0])
        return sign * max(best, val)

    return refine(int(np.argmin(h)), -1.0), refine(int(np.argmax(h)), 1.0)


def optimize_support_height(
    model_params: SupportLegModel,
    *,
    stride: float,
    period: float,
    duty_factor: float = 0.5,
    n_basis: int = 12,
    include_static: bool = False,
    n_quad: int | None = None,
) -> SupportMotion:
    r"""Hip height minimizing eq. (25) under the linear model eq. (24), by Galerkin's method.

    Kept in one piece: one Galerkin solve (checks, quadrature, tail basis, the system K y = -f, its
    solution) whose arrays are all used again to evaluate the energies and the extrema; about half
    of it is argument checks and the returned record.

    Solves the Galerkin equations of :math:`E(c)` in the periodic Fourier basis of the module
    docstring, for the hip moving at constant speed from :math:`-S/2` to :math:`S/2` over the
    stance :math:`\alpha T`.

    Args:
        model_params: The supporting leg.
        stride: Relative stride to the body :math:`S` [m], >= 0; the hip must stay within reach at
            :math:`(\pm S/2, h_0)`.
        period: Period :math:`T` [s], > 0.
        duty_factor: Duty factor :math:`\alpha \in (0, 1)`.
        n_basis: Number of harmonics :math:`n` >= 1 (``2n + 3`` basis functions with the constant
            and the two Bernoulli polynomials).
        include_static: Count the static torque :math:`u_0` in :math:`E` (``True``; shifts the mean
            height only) or not (``False``, eq. 24 as written).
        n_quad: Gauss-Legendre nodes for the integrals; default ``32 + 8 n`` (the energy is then
            exact to rounding).

    Returns:
        The optimal motion, its energy and its height change.

    Raises:
        InvalidInput: If an argument is out of range or the stride puts the hip out of reach.
        SolverError: If the Galerkin system is singular (the height has no effect on the torques).
    """
    model = model_params
    if not isinstance(model, SupportLegModel):
        raise InvalidInput("model_params", f"must be a SupportLegModel, got {type(model).__name__}")
    st = _stance(stride, period, duty_factor)
    if isinstance(n_basis, bool) or int(n_basis) != n_basis or n_basis < 1:
        raise InvalidInput("n_basis", f"must be an integer >= 1, got {n_basis!r}")
    n = int(n_basis)
    nq = 32 + 8 * n if n_quad is None else n_quad
    if isinstance(nq, bool) or int(nq) != nq or nq < 2 * n + 4:
        raise InvalidInput("n_quad", f"must be an integer >= 2 n_basis + 4, got {n_quad!r}")
    reach = model.thigh_length + model.shank_length
    if math.hypot(0.5 * st.stride, model.h0) >= reach:
        raise InvalidInput(
            "stride",
            f"at S = {st.stride:.6g} m the hip at (+-S/2, h0 = {model.h0:.6g}) m is beyond the "
            f"leg's reach {reach:.6g} m",
        )
    lin = model.linearization()
    tq, wq = _gauss(int(nq), st.duration)
    x, _, xdd = st.hip_x(tq)
    phi, _, ddphi = _basis(tq, n, st.duration)
    zeros = np.zeros_like(tq)
    a = _linear_torques(lin, x, xdd, zeros, zeros, include_static)  # (Nq, 2)
    # Solve in the tail basis (B3, B5 minus their first n harmonics, orthogonal to the harmonics),
    # with unit-norm columns, then map back to the raw basis: same span, better conditioning.
    P = _bernoulli_tails(n)
    B = (
        lin.g_jk[:, 1][None, :, None] * (phi @ P)[:, None, :]
        + lin.h_jk[:, 1][None, :, None] * (ddphi @ P)[:, None, :]
    )
    # Galerkin equations K y = -f with K = int B^T B dt, f = int B^T a dt (Gauss-Legendre), for
    # the tail basis scaled to unit norm: K is then well conditioned (cond(K) < 10 in practice).
    sw = np.sqrt(wq)[:, None]
    A_w = (sw[:, :, None] * B).reshape(-1, P.shape[1])
    scale = np.linalg.norm(A_w, axis=0)
    scale[scale == 0.0] = 1.0
    A_w = A_w / scale
    K = A_w.T @ A_w
    f = A_w.T @ (sw * a).reshape(-1)
    try:
        y = scipy.linalg.solve(K, -f, assume_a="pos")
    except (np.linalg.LinAlgError, scipy.linalg.LinAlgError):
        raise SolverError(
            "Galerkin system of eq. (25) is singular: the height does not change the torques "
            "(g_j2 = omega^2 h_j2 for some harmonic, or both zero)"
        ) from None
    y = y / scale
    c = P @ y
    u = a + np.einsum("qjk,k->qj", B, y)
    energy = float(wq @ np.sum(u * u, axis=1))
    energy0 = float(wq @ np.sum(a * a, axis=1))

    h_min, h_max = _extrema(c, n, st.duration)
    h_start = float((_basis(np.zeros(1), n, st.duration)[0] @ c)[0])
    h_mid = float((_basis(np.array([0.5 * st.duration]), n, st.duration)[0] @ c)[0])
    return SupportMotion(
        model=model,
        coefficients=c,
        h0=model.h0,
        stride=st.stride,
        period=st.period,
        duty_factor=st.duty_factor,
        stance_duration=st.duration,
        speed=st.speed,
        n_basis=n,
        include_static=bool(include_static),
        energy=energy,
        energy_constant_height=energy0,
        h_min=model.h0 + h_min,
        h_max=model.h0 + h_max,
        height_change=h_max - h_min,
        mid_stance_rise=h_mid - h_start,
        linearization=lin,
    )
