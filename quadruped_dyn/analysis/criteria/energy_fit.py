r"""Energy-consumption criterion (sec. 6.2.1, App. D): the four-term model of P and its optimum.

The paper models the energy consumption of a gait as

.. math:: P = C_{sw}\frac{V_G}{T^2} + C_{up}\frac{1}{V_G T^4} + C_{sp}\,T^2 V_G
          + \frac{C_{body}}{V_G}                                      \qquad \text{(eq. 23, 56)}

(swinging the legs forward, lifting them, holding the support legs against gravity, holding the
body), with coefficients claimed constant in :math:`V_G` and :math:`T` (App. D, Table 3).

**Fit.** :math:`P` is linear in the coefficients, so they are fitted by least squares on the
computed grid of :math:`(V_G, T, P)`. The residuals are taken relative, :math:`(P_{model} - P)/P`,
so that every grid point weighs alike whatever its magnitude (P spans an order of magnitude over a
grid), and the coefficients are constrained to be :math:`\ge 0` (each term is an energy; App. D),
with :func:`scipy.optimize.nnls` on the row-scaled system. Goodness of fit: :math:`R^2` of P and
the relative RMS residual.

**Constancy.** The paper's claim that the coefficients do not depend on :math:`V_G` and
:math:`T` is checked by refitting on sub-grids (low and high periods, low and high speeds) and
comparing each coefficient with the full fit, and by the correlation of the residuals with
:math:`T` and :math:`V_G` (a constant-coefficient model leaves no trend).

**Optimal period.** At a fixed speed, :math:`dP/dT = -2C_{sw}V/T^3 - 4C_{up}/(V T^5) +
2C_{sp}T V = 0`; multiplied by :math:`T^5/(2V)` it is the cubic in :math:`x = T^2`

.. math:: C_{sp}\,x^3 - C_{sw}\,x - 2C_{up}/V^2 = 0,

which has exactly one positive root when :math:`C_{sp} > 0` and :math:`C_{sw}, C_{up} \ge 0`
(Descartes' rule of signs), the minimum of P. From the grid directly, :math:`T_{opt}` is the grid
period of least P at that speed, refined by the vertex of the parabola through it and its two
neighbours (when it is interior).

**What moves** :math:`T_{opt}`. :math:`dP/dT` is the sum of three terms, one per coefficient
(:math:`C_{body}` does not enter it): :math:`-2C_{sw}V/T^3` and :math:`-4C_{up}/(VT^5)` (P falls
with T: slower swings) and :math:`+2C_{sp}TV` (P rises with T: longer strides loaded on the
support legs); :func:`dpdt_terms` gives them at any T. Each is linear in its coefficient, so the
value of one coefficient that puts the root of :math:`dP/dT = 0` at a target period :math:`T^*`,
the others held, is closed-form (:func:`coefficient_for_t_opt`):

.. math:: C_{sw}^* = C_{sp}T^{*4} - 2C_{up}/(V^2T^{*2}), \quad
          C_{up}^* = V^2(C_{sp}T^{*6} - C_{sw}T^{*2})/2, \quad
          C_{sp}^* = C_{sw}/T^{*4} + 2C_{up}/(V^2T^{*6}).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from scipy.optimize import nnls

from quadruped_dyn.exceptions import InvalidInput
from quadruped_dyn.typing import FloatArray
from quadruped_dyn.validation import positive_real

__all__ = [
    "COEFFICIENTS",
    "EnergyFit",
    "DPDT_TERMS",
    "coefficient_for_t_opt",
    "constancy_check",
    "dpdt_terms",
    "energy_model_features",
    "fit_energy_model",
    "t_opt_grid",
    "t_opt_model",
]

COEFFICIENTS = ("C_sw", "C_up", "C_sp", "C_body")
"""Names of the coefficients of eq. (23), in the order of :func:`energy_model_features`."""


def _speeds_periods(V: ArrayLike, T: ArrayLike) -> tuple[FloatArray, FloatArray]:
    v = np.asarray(V, dtype=float).ravel()
    t = np.asarray(T, dtype=float).ravel()
    if v.shape != t.shape:
        raise InvalidInput("V, T", f"shapes {v.shape}, {t.shape} differ")
    if not (np.all(np.isfinite(v)) and np.all(np.isfinite(t))) or np.any(v <= 0) or np.any(t <= 0):
        raise InvalidInput("V, T", "speeds and periods must be finite and > 0")
    return v, t


def _grid(V: ArrayLike, T: ArrayLike, P: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
    v, t = _speeds_periods(V, T)
    p = np.asarray(P, dtype=float).ravel()
    if p.shape != v.shape:
        raise InvalidInput("P", f"shape {p.shape}; expected {v.shape}")
    if not np.all(np.isfinite(p)) or np.any(p <= 0):
        raise InvalidInput("P", "energy consumptions must be finite and > 0 [J/m]")
    return v, t, p


def energy_model_features(V: ArrayLike, T: ArrayLike) -> FloatArray:
    r"""The four terms of eq. (23) per unit coefficient, shape (N, 4).

    Columns :math:`V/T^2`, :math:`1/(VT^4)`, :math:`T^2V`, :math:`1/V` (order of
    :data:`COEFFICIENTS`).

    Args:
        V: Speeds :math:`V_G` [m/s], > 0, shape (N,).
        T: Periods [s], > 0, shape (N,).

    Raises:
        InvalidInput: On non-positive values or mismatched shapes.
    """
    v, t = _speeds_periods(V, T)
    return np.column_stack([v / t**2, 1.0 / (v * t**4), t**2 * v, 1.0 / v])


@dataclass(frozen=True)
class EnergyFit:
    r"""The fitted eq. (23) of one gait.

    Attributes:
        C_sw: Coefficient of :math:`V/T^2` [J s/m²].
        C_up: Coefficient of :math:`1/(VT^4)` [J s³].
        C_sp: Coefficient of :math:`T^2V` [J/(m² s)].
        C_body: Coefficient of :math:`1/V` [J/s].
        r2: :math:`R^2` of the fitted P on the grid.
        rel_rms: RMS of :math:`(P_{model} - P)/P`.
        max_rel_error: Largest :math:`|P_{model} - P|/P`.
        n_points: Number of grid points fitted.
        active_bounds: Coefficients held at 0 by the non-negativity constraint.
    """

    C_sw: float
    C_up: float
    C_sp: float
    C_body: float
    r2: float
    rel_rms: float
    max_rel_error: float
    n_points: int
    active_bounds: tuple[str, ...]

    @property
    def coefficients(self) -> dict[str, float]:
        """The four coefficients by name."""
        return {name: getattr(self, name) for name in COEFFICIENTS}

    def predict(self, V: ArrayLike, T: ArrayLike) -> FloatArray:
        """P of the model [J/m] at speeds V [m/s] and periods T [s] (broadcast, flattened).

        Args:
            V: Speeds [m/s], > 0.
            T: Periods [s], > 0.
        """
        v, t = np.broadcast_arrays(np.asarray(V, float), np.asarray(T, float))
        c = np.array([self.C_sw, self.C_up, self.C_sp, self.C_body])
        return energy_model_features(v, t) @ c


def fit_energy_model(V: ArrayLike, T: ArrayLike, P: ArrayLike) -> EnergyFit:
    r"""Least-squares fit of eq. (23) to a grid (relative residuals, coefficients :math:`\ge 0`).

    Args:
        V: Speeds :math:`V_G` [m/s], > 0, shape (N,).
        T: Periods [s], > 0, shape (N,).
        P: Energy consumptions [J/m], > 0, shape (N,), N >= 4.

    Raises:
        InvalidInput: On bad values, mismatched shapes or fewer than 4 points.
    """
    v, t, p = _grid(V, T, P)
    if v.size < 4:
        raise InvalidInput("P", f"{v.size} points; the four coefficients need at least 4")
    X = energy_model_features(v, t)
    A = X / p[:, None]
    scale = np.linalg.norm(A, axis=0)  # column scaling: the terms differ by orders of magnitude
    c_scaled, _ = nnls(A / scale, np.ones_like(p))
    c: FloatArray = c_scaled / scale
    model = X @ c
    rel = (model - p) / p
    ss_tot = float(np.sum((p - p.mean()) ** 2))
    r2 = 1.0 - float(np.sum((model - p) ** 2)) / ss_tot if ss_tot > 0 else math.nan
    C_sw, C_up, C_sp, C_body = (float(x) for x in c)
    return EnergyFit(
        C_sw=C_sw,
        C_up=C_up,
        C_sp=C_sp,
        C_body=C_body,
        r2=r2,
        rel_rms=float(np.sqrt(np.mean(rel**2))),
        max_rel_error=float(np.max(np.abs(rel))),
        n_points=int(v.size),
        active_bounds=tuple(name for name, x in zip(COEFFICIENTS, c, strict=True) if x == 0.0),
    )


def constancy_check(V: ArrayLike, T: ArrayLike, P: ArrayLike) -> dict:
    r"""Test of the claim that the coefficients of eq. (23) are constant in :math:`V_G` and T.

    Refits on the halves of the grid split at the median period and at the median speed (halves
    with fewer than 6 points are skipped) and reports, per coefficient, the largest relative
    deviation of a sub-grid fit from the full fit, and the correlation of the full fit's relative
    residuals with T and with V.

    Args:
        V: Speeds [m/s], shape (N,).
        T: Periods [s], shape (N,).
        P: Energy consumptions [J/m], shape (N,).

    Returns:
        ``{"subfits": {name: coefficients}, "max_rel_deviation": {coefficient: value},
        "residual_corr_T": r, "residual_corr_V": r}``; a deviation is NaN when the full-fit
        coefficient is 0.

    Raises:
        InvalidInput: On bad values.
    """
    v, t, p = _grid(V, T, P)
    full = fit_energy_model(v, t, p)
    subsets = {
        "T_low": t <= np.median(t),
        "T_high": t > np.median(t),
        "V_low": v <= np.median(v),
        "V_high": v > np.median(v),
    }
    subfits: dict[str, dict[str, float]] = {}
    for name, mask in subsets.items():
        if np.count_nonzero(mask) >= 6:
            subfits[name] = fit_energy_model(v[mask], t[mask], p[mask]).coefficients
    dev: dict[str, float] = {}
    for coef in COEFFICIENTS:
        ref = full.coefficients[coef]
        vals = [fit[coef] for fit in subfits.values()]
        if ref == 0.0 or not vals:
            dev[coef] = math.nan
        else:
            dev[coef] = float(max(abs(val - ref) / abs(ref) for val in vals))
    rel = (full.predict(v, t) - p) / p

    def corr(x: FloatArray) -> float:
        if np.std(x) == 0 or np.std(rel) == 0:
            return math.nan
        return float(np.corrcoef(x, rel)[0, 1])

    return {
        "subfits": subfits,
        "max_rel_deviation": dev,
        "residual_corr_T": corr(t),
        "residual_corr_V": corr(v),
    }


def t_opt_model(fit: EnergyFit, speed: float) -> float:
    r"""Period minimizing the fitted P at a speed, from :math:`dP/dT = 0` [s].

    The positive root of :math:`C_{sp}x^3 - C_{sw}x - 2C_{up}/V^2 = 0`, :math:`T = \sqrt x`
    (module docstring). ``inf`` when :math:`C_{sp} = 0` (P decreases for ever with T), NaN when
    no positive root exists (all of :math:`C_{sw}, C_{up}` zero as well).

    Args:
        fit: The fitted model.
        speed: Speed :math:`V_G` [m/s], > 0.

    Raises:
        InvalidInput: If speed is not positive.
    """
    V = positive_real("speed", speed, unit="m/s")
    if fit.C_sp == 0.0:
        return math.inf
    roots = np.roots([fit.C_sp, 0.0, -fit.C_sw, -2.0 * fit.C_up / V**2])
    pos = [r.real for r in roots if abs(r.imag) <= 1e-9 * max(1.0, abs(r)) and r.real > 0]
    return math.sqrt(max(pos)) if pos else math.nan


DPDT_TERMS = ("C_sw", "C_up", "C_sp")
"""The coefficients whose terms make up :math:`dP/dT` (:math:`C_{body}/V` does not depend on T)."""


def dpdt_terms(fit: EnergyFit, speed: float, period: float) -> dict[str, float]:
    r"""The terms of :math:`dP/dT` of the fitted eq. (23) at one speed and period [J/(m s)].

    ``{"C_sw": -2 C_sw V/T^3, "C_up": -4 C_up/(V T^5), "C_sp": 2 C_sp T V}`` (module docstring);
    their sum is :math:`dP/dT`, zero at :math:`T_{opt}`.

    Args:
        fit: The fitted model.
        speed: Speed :math:`V_G` [m/s], > 0.
        period: Period T [s], > 0.

    Raises:
        InvalidInput: If speed or period is not finite and positive.
    """
    V, T = _positive("speed", speed, "m/s"), _positive("period", period, "s")
    return {
        "C_sw": -2.0 * fit.C_sw * V / T**3,
        "C_up": -4.0 * fit.C_up / (V * T**5),
        "C_sp": 2.0 * fit.C_sp * T * V,
    }


def coefficient_for_t_opt(fit: EnergyFit, name: str, speed: float, period: float) -> float:
    r"""The value of one coefficient that makes ``period`` the root of :math:`dP/dT = 0`.

    The other coefficients are held at the fit's; closed form of the module docstring. The value
    can be negative (no non-negative value of that coefficient alone gives that optimum); with
    :math:`C_{sp}^* > 0` and :math:`C_{sw}^*, C_{up}^* \ge 0` the root is the minimum of P.

    Args:
        fit: The fitted model.
        name: ``"C_sw"``, ``"C_up"`` or ``"C_sp"`` (:data:`DPDT_TERMS`; :math:`C_{body}` does
            not enter :math:`dP/dT`).
        speed: Speed :math:`V_G` [m/s], > 0.
        period: The target :math:`T_{opt}` [s], > 0.

    Returns:
        The coefficient, in its unit (:class:`EnergyFit`).

    Raises:
        InvalidInput: On another name, or a speed or period not finite and positive.
    """
    V, T = _positive("speed", speed, "m/s"), _positive("period", period, "s")
    if name == "C_sw":
        return fit.C_sp * T**4 - 2.0 * fit.C_up / (V**2 * T**2)
    if name == "C_up":
        return V**2 * (fit.C_sp * T**6 - fit.C_sw * T**2) / 2.0
    if name == "C_sp":
        return fit.C_sw / T**4 + 2.0 * fit.C_up / (V**2 * T**6)
    raise InvalidInput("name", f"{name!r}; dP/dT depends on {', '.join(DPDT_TERMS)} only")


def _positive(name: str, x: float, unit: str) -> float:
    """``x`` as a float, checked finite and > 0."""
    v = float(x)
    if not (math.isfinite(v) and v > 0):
        raise InvalidInput(name, f"{x!r}; must be finite and > 0 [{unit}]")
    return v


def t_opt_grid(T: ArrayLike, P: ArrayLike) -> tuple[float, bool]:
    r"""Period of least P on a grid at one speed, refined by a parabola [s].

    Args:
        T: Periods [s], shape (M,), distinct (any order).
        P: Energy consumptions [J/m], shape (M,); NaN for infeasible points (ignored).

    Returns:
        ``(T_opt, interior)``: the vertex of the parabola through the least P and its two
        neighbours when the minimum is interior to the feasible periods (``interior`` True),
        else the grid period of least P at the end of the range (``interior`` False). NaN if no
        point is feasible.

    Raises:
        InvalidInput: On mismatched shapes.
    """
    t = np.asarray(T, dtype=float).ravel()
    p = np.asarray(P, dtype=float).ravel()
    if t.shape != p.shape:
        raise InvalidInput("T, P", f"shapes {t.shape}, {p.shape} differ")
    ok = np.isfinite(p)
    if not np.any(ok):
        return math.nan, False
    order = np.argsort(t[ok])
    Ts, Ps = t[ok][order], p[ok][order]
    i = int(np.argmin(Ps))
    if i == 0 or i == len(Ts) - 1:
        return float(Ts[i]), False
    x, y = Ts[i - 1 : i + 2], Ps[i - 1 : i + 2]
    a, b, _ = np.polyfit(x, y, 2)
    vertex = -b / (2.0 * a) if a > 0 else Ts[i]
    return float(np.clip(vertex, x[0], x[2])), True
