"""Physiological waveforms: Fourier series, rescalings, fitting, Windkessel (docs/physics.md §10).

Convention (physics.md §10): y(t) = ȳ + Σ_{n=1}^N [a_n cos nΩt + b_n sin nΩt], Ω the heart rate in
rad/s, t = 0 the onset of systole; travelling forms replace t by t − x/c0 (physics.md §7.1). The
coefficient lists are 1-based in the formula and 0-based in Python (``a[0]`` is a_1).

Numeric functions take numbers or numpy arrays; the ``*_expr`` functions take CasADi
expressions (t, and coefficients that may themselves be runtime-parameter symbols).
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass
from importlib import resources

import casadi as ca
import numpy as np
import scipy.linalg
from scipy.optimize import minimize_scalar


# ---------------------------------------------------------------- evaluation
def fourier(t, mean, a, b, Omega):
    """y(t) = ȳ + Σ a_n cos nΩt + b_n sin nΩt, numpy (t scalar or array, s).

    Parameters
    ----------
    t : float or array, time, s
    mean : ȳ (units of y)
    a, b : sequences of equal length N, cosine and sine coefficients (units of y)
    Omega : circular frequency, rad/s

    >>> round(float(fourier(0.0, 1.0, [0.5], [2.0], 3.0)), 3)
    1.5
    """
    a, b = _coeffs(a, b)
    t = np.asarray(t, dtype=float)
    n = np.arange(1, a.size + 1)
    ph = np.multiply.outer(t, n * Omega)
    return mean + np.cos(ph) @ a + np.sin(ph) @ b


def derivative_coefficients(a, b, Omega, order: int = 1):
    """Coefficients (a⁽ᵏ⁾, b⁽ᵏ⁾) of the ``order``-th time derivative of the series.

    d/dt (a cos nΩt + b sin nΩt) = nΩ b cos nΩt − nΩ a sin nΩt, so one derivative maps
    (a_n, b_n) → (nΩ b_n, −nΩ a_n); the mean drops out. Entries may be numbers or CasADi
    scalars (returned as lists), or numpy arrays (returned as arrays).

    >>> derivative_coefficients([1.0, 0.0], [0.0, 2.0], 3.0, 2)
    ([-9.0, -0.0], [-0.0, -72.0])
    """
    _check_lengths(a, b)
    if int(order) != order or order < 0:
        raise ValueError(f"order: must be an integer >= 0, got {order}")
    as_array = isinstance(a, np.ndarray) or isinstance(b, np.ndarray)
    a, b = list(a), list(b)
    for _ in range(int(order)):
        a, b = ([n * Omega * bn for n, bn in enumerate(b, start=1)],
                [-n * Omega * an for n, an in enumerate(a, start=1)])
    if as_array:
        return np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return a, b


def fourier_dt(t, a, b, Omega, order: int = 1):
    """d^k y/dt^k of the series, numpy (units of y per s^k; default k = 1, dy/dt).

    >>> round(float(fourier_dt(0.0, [0.5], [2.0], 3.0)), 3)
    6.0
    """
    return fourier(t, 0.0, *derivative_coefficients(*_coeffs(a, b), Omega, order), Omega)


def fourier_expr(t, mean, a, b, Omega):
    """The series as a CasADi expression of ``t`` (which may be t − x/c0).

    ``mean``, ``Omega`` and the entries of ``a``, ``b`` may be numbers or SX/MX scalars.

    >>> t = ca.SX.sym("t")
    >>> float(ca.Function("y", [t], [fourier_expr(t, 1.0, [0.5], [2.0], 3.0)])(0.0))
    1.5
    """
    _check_lengths(a, b)
    y = mean
    for k, (an, bn) in enumerate(zip(a, b), start=1):
        y = y + an * ca.cos(k * Omega * t) + bn * ca.sin(k * Omega * t)
    return y


def fourier_dt_expr(t, a, b, Omega, order: int = 1):
    """d^k y/dt^k of the series as a CasADi expression of ``t`` (default k = 1)."""
    return fourier_expr(t, 0.0, *derivative_coefficients(a, b, Omega, order), Omega)


def travelling(t, x, c0, mean, a, b, Omega, d_t: int = 0, d_x: int = 0):
    """y(x, t) = f(t − x/c0) and its derivatives ∂^{d_t+d_x} y/∂t^{d_t}∂x^{d_x}, numpy.

    Travelling form of physics.md §7.1 (waves travel downstream, +x; t referred to the inlet x = 0):
    ∂y/∂t = f'(τ), ∂y/∂x = −f'(τ)/c0, ∂²y/∂x∂t = −f''(τ)/c0 with τ = t − x/c0; in general
    (−1/c0)^{d_x} f^{(d_t+d_x)}(τ). ``c0 = math.inf`` gives y(t) (spatial derivatives 0).
    t and x broadcast against each other.

    Parameters
    ----------
    t : time, s; x : axial position, m (numbers or arrays)
    c0 : wave speed, m/s; mean, a, b : series coefficients (units of y); Omega : rad/s
    d_t, d_x : orders of the time and space derivatives (integers >= 0)

    >>> round(float(travelling(0.0, 1.0, 2.0, 0.0, [0.0], [1.0], 1.0, d_x=1)), 12)
    -0.438791280945
    """
    t, x = np.broadcast_arrays(np.asarray(t, dtype=float), np.asarray(x, dtype=float))
    order, factor, tau = _travelling_parts(t, x, c0, d_t, d_x)
    if factor == 0.0:
        return np.zeros(tau.shape)
    if order == 0:
        return fourier(tau, mean, a, b, Omega)
    return factor * fourier_dt(tau, a, b, Omega, order)


def travelling_expr(t, x, c0, mean, a, b, Omega, d_t: int = 0, d_x: int = 0):
    """y(x, t) = series at t − x/c0 (physics.md §7.1) and its derivatives, as a CasADi expression.

    Same conventions as :func:`travelling`; ``c0 = math.inf`` gives y(t).

    Parameters
    ----------
    t : time, s; x : axial position, m (both numbers or CasADi expressions)
    c0 : wave speed, m/s (number, CasADi expression, or math.inf for no propagation)
    d_t, d_x : orders of the time and space derivatives, e.g. (0, 1) ∂y/∂x, (1, 1) ∂²y/∂x∂t
    """
    order, factor, tau = _travelling_parts(t, x, c0, d_t, d_x)
    if isinstance(factor, float) and factor == 0.0:
        return 0.0
    if order == 0:
        return fourier_expr(tau, mean, a, b, Omega)
    return factor * fourier_dt_expr(tau, a, b, Omega, order)


def _travelling_parts(t, x, c0, d_t, d_x):
    """(derivative order, factor (−1/c0)^{d_x}, phase time τ) of a travelling form; factor 0.0
    for a spatial derivative without propagation (c0 = ∞)."""
    for name, d in (("d_t", d_t), ("d_x", d_x)):
        if int(d) != d or d < 0:
            raise ValueError(f"{name}: must be an integer >= 0, got {d}")
    if isinstance(c0, (int, float)):
        if not c0 > 0.0:
            raise ValueError(f"c0: the wave speed must be > 0 (or math.inf), got {c0}")
        if math.isinf(c0):
            return int(d_t), (0.0 if d_x else 1.0), t
    return int(d_t + d_x), (-1.0 / c0) ** int(d_x), t - x / c0


# ---------------------------------------------------------------- extremes and rescaling
def series_extrema(a, b, Omega, samples_per_harmonic: int = 64):
    """Minimum and maximum of the pulsatile part Σ(a_n cos nΩt + b_n sin nΩt) over a period.

    Dense sampling (``samples_per_harmonic`` × N points) then a bounded Brent refinement
    around the best samples.

    Returns
    -------
    (y_min, t_min, y_max, t_max) : values (units of y) and times in [0, 2π/Ω), s

    >>> [round(v, 6) for v in series_extrema([0.0], [1.0], 2.0 * math.pi)]
    [-1.0, 0.75, 1.0, 0.25]
    """
    a, b = _coeffs(a, b)
    if a.size == 0:
        return 0.0, 0.0, 0.0, 0.0
    if Omega <= 0.0:
        raise ValueError(f"Omega: must be > 0 for the extremes of a series, got {Omega}")
    T = 2.0 * math.pi / Omega
    m = max(samples_per_harmonic * a.size, 64)
    ts = np.arange(m) * T / m
    ys = fourier(ts, 0.0, a, b, Omega)
    out = []
    for sign in (1.0, -1.0):
        k = int(np.argmin(sign * ys))
        res = minimize_scalar(lambda s: sign * float(fourier(s, 0.0, a, b, Omega)),
                              bounds=(ts[k] - T / m, ts[k] + T / m), method="bounded",
                              options={"xatol": 1e-12 * T})
        out += [sign * float(res.fun), float(res.x) % T]
    return tuple(out)


def series_max(a, b, Omega) -> float:
    """Maximum over a period of the pulsatile part of the series (units of y).

    The peak of the full waveform is ȳ + series_max; the result does not depend on Ω.

    >>> round(series_max([3.0], [4.0], 1.0), 9)
    5.0
    """
    if len(a) == 0:
        return 0.0
    return series_extrema(a, b, Omega if Omega > 0.0 else 1.0)[2]


def peak_scale(mean, a, b, U_peak) -> float:
    """s_v = (U_peak − Ū) / max_t Σ(…), the rest rescaling of the coefficients (physics.md §10).

    >>> round(peak_scale(0.0, [3.0], [4.0], 10.0), 9)
    2.0
    """
    smax = series_max(a, b, 1.0)
    if smax <= 0.0:
        raise ValueError("the series has no positive maximum: cannot rescale to a peak")
    return (U_peak - mean) / smax


def rescale_to_peak(mean, a, b, U_peak):
    """Keep the mean, scale the coefficients by :func:`peak_scale` (docs/physics.md §10).

    Returns
    -------
    (mean, a, b) with a, b as tuples of float
    """
    return rescale_to_mean_and_peak(a, b, mean, U_peak)


def rescale_to_mean_and_peak(a, b, mean, peak):
    """Set the mean to ``mean`` and scale the coefficients so that the maximum is ``peak``.

    The coefficients are multiplied by s = (peak − mean)/max_t Σ(…) (physics.md §10: the JSV 2016
    rest rescaling is mean 0.07387 m/s, peak 0.61 m/s); the shape in phase is kept.

    Returns
    -------
    (mean, a, b) with a, b as tuples of float

    >>> m, a, b = rescale_to_mean_and_peak([3.0], [4.0], 1.0, 11.0)
    >>> m, a, b
    (1.0, (6.0,), (8.0,))
    """
    s = peak_scale(mean, a, b, peak)
    return float(mean), tuple(s * float(v) for v in a), tuple(s * float(v) for v in b)


def scale_waveform(mean, a, b, factor):
    """Multiply mean and coefficients by ``factor`` (the exercise rescaling of physics.md §10)."""
    return (float(mean) * factor, tuple(factor * float(v) for v in a),
            tuple(factor * float(v) for v in b))


def rescale_radius(mean, a, b, R, R_ref: float = 0.015):
    """Velocities at equal flow rate in a tube of radius R: factor (R_ref/R)² (docs/physics.md §10).

    R, R_ref : radii, m (the stand-in is given at R_ref = 15 mm).
    """
    return scale_waveform(mean, a, b, (R_ref / R) ** 2)


REST_MEAN = 0.07387      # m/s, JSV 2016 rest mean velocity (docs/physics.md §10)
REST_PEAK = 0.61         # m/s, JSV 2016 rest peak velocity (docs/physics.md §10)
EXERCISE_PEAK = 2.31     # m/s, exercise peak velocity (docs/physics.md §10)


def rest_waveform(wave: dict | None = None, mean: float = REST_MEAN,
                  peak: float = REST_PEAK) -> dict:
    """The rest variant of docs/physics.md §10 (JSV 2016 style): Ū → ``mean``, a_v, b_v × s_v.

    s_v = (peak − Ū)/max_t Σ(…) (0.9164 for the stand-in). ``wave`` is a dict with the keys of
    :func:`stand_in` (default: the stand-in); the pressure and the period are kept.
    Returns a new dict with ``variant = "rest"`` and ``velocity_scale`` = s_v.
    """
    wave = dict(stand_in() if wave is None else wave)
    s = peak_scale(mean, wave["a_v"], wave["b_v"], peak)
    U, a, b = rescale_to_mean_and_peak(wave["a_v"], wave["b_v"], mean, peak)
    wave.update(U_mean=U, a_v=list(a), b_v=list(b), variant="rest", velocity_scale=s)
    return wave


def exercise_waveform(rest: dict, peak: float = EXERCISE_PEAK) -> dict:
    """The exercise variant of physics.md §10: mean and coefficients of the rest waveform in use
    multiplied by ``peak`` / (its maximum Ū + max_t Σ(…)); the heart rate is set separately.

    ``rest`` is a dict with the keys of :func:`stand_in` (e.g. the stand-in itself, the Dacron
    cases' rest waveform, or :func:`rest_waveform`); the pressure is kept. Returns a new dict
    with ``variant = "exercise"`` and ``velocity_scale`` = the factor.
    """
    wave = dict(rest)
    top = wave["U_mean"] + series_max(wave["a_v"], wave["b_v"], 1.0)
    if top <= 0.0:
        raise ValueError(f"exercise_waveform: the rest waveform has no positive maximum ({top})")
    U, a, b = scale_waveform(wave["U_mean"], wave["a_v"], wave["b_v"], peak / top)
    wave.update(U_mean=U, a_v=list(a), b_v=list(b), variant="exercise",
                velocity_scale=peak / top)
    return wave


def flow_overrides(wave: dict) -> dict:
    """Runtime-parameter overrides ``{"flow.U": Ū, "flow.a_v[1]": …}`` setting a case's
    velocity waveform to ``wave`` (keys of :func:`stand_in`; same number of harmonics as the
    case). For ``Case.with_overrides``; pressure and heart rate are left alone."""
    out = {"flow.U": float(wave["U_mean"])}
    for key in ("a_v", "b_v"):
        out.update({f"flow.{key}[{n}]": float(v) for n, v in enumerate(wave[key], start=1)})
    return out


# ---------------------------------------------------------------- fitting
def fit_fourier(t, y, n_harmonics: int, period: float):
    """Fourier coefficients of periodic samples by linear least squares (docs/physics.md §10).

    Minimizes Σ_k [y_k − ȳ − Σ_n (a_n cos nΩt_k + b_n sin nΩt_k)]², Ω = 2π/T
    (``scipy.linalg.lstsq``); the samples may be non-uniform and need not lie in one period.
    A last sample at t_0 + T (a closed record, as the openBF files) repeats the first phase and
    is dropped. For M uniform samples over one period the result is the DFT
    (ȳ = mean of the samples, a_n = (2/M) Σ y_k cos nΩt_k, …), exact for trigonometric
    polynomials of degree < M/2.

    Parameters
    ----------
    t : array, sample times, s
    y : array, samples
    n_harmonics : N, number of harmonics returned (2N + 1 ≤ number of distinct phases)
    period : T, s

    Returns
    -------
    (mean, a, b) : float and two arrays of length N

    >>> ts = np.linspace(0.0, 2.0, 9)
    >>> m, a, b = fit_fourier(ts, 1.0 + 0.5 * np.sin(np.pi * ts), 2, 2.0)
    >>> round(m, 12), np.round(b, 12).tolist(), bool(np.allclose(a, 0.0))
    (1.0, [0.5, 0.0], True)
    """
    t, y = _periodic_samples(t, y, period)
    if int(n_harmonics) != n_harmonics or n_harmonics < 0:
        raise ValueError(f"fit_fourier: n_harmonics must be an integer >= 0, got {n_harmonics}")
    n_harmonics = int(n_harmonics)
    if 2 * n_harmonics + 1 > t.size:
        raise ValueError(f"fit_fourier: {n_harmonics} harmonics need ≥ {2 * n_harmonics + 1} "
                         f"samples, got {t.size}")
    A = _design_matrix(t, n_harmonics, 2.0 * math.pi / period)
    coef, _, rank, _ = scipy.linalg.lstsq(A, y)
    if rank < A.shape[1]:
        raise ValueError(f"fit_fourier: the sample phases determine only {rank} of the "
                         f"{A.shape[1]} coefficients of {n_harmonics} harmonics (too few "
                         f"distinct phases t mod T); use fewer harmonics")
    return float(coef[0]), coef[1::2].copy(), coef[2::2].copy()


def truncation_error(t, y, mean, a, b, period) -> float:
    """Relative L2 error of a series at the samples: ‖y − y_N‖ / ‖y − ȳ_samples‖.

    Relative to the pulsatile part of the data (its fluctuation about the sample mean), the
    measure of physics §10 (about 7 % for the stand-in velocity with N = 8, 5 % for the pressure).
    """
    t, y = _periodic_samples(t, y, period)
    scale = np.linalg.norm(y - y.mean())
    if scale == 0.0:
        return 0.0 if np.allclose(fourier(t, mean, a, b, 2.0 * math.pi / period), y) else math.inf
    return float(np.linalg.norm(y - fourier(t, mean, a, b, 2.0 * math.pi / period)) / scale)


@dataclass(frozen=True)
class FourierFit:
    """A waveform fitted to samples: y(t) = mean + Σ a_n cos nΩt + b_n sin nΩt, Ω = 2π/period.

    ``rel_error`` is the relative L2 truncation error at the samples (:func:`truncation_error`);
    ``errors`` the same for N = 0, 1, … as tried when N was chosen by a tolerance (else empty);
    ``tol`` that tolerance (None when N was given).
    """

    mean: float
    a: tuple
    b: tuple
    period: float
    rel_error: float
    n_samples: int
    tol: float | None = None
    errors: tuple = ()

    @property
    def n_harmonics(self) -> int:
        return len(self.a)

    @property
    def Omega(self) -> float:
        """Circular frequency of the first harmonic, rad/s."""
        return 2.0 * math.pi / self.period

    def __call__(self, t, order: int = 0):
        """The fitted series (order 0) or its ``order``-th time derivative at t (s)."""
        if order == 0:
            return fourier(t, self.mean, self.a, self.b, self.Omega)
        return fourier_dt(t, self.a, self.b, self.Omega, order)

    def summary(self) -> dict:
        """JSON-ready dict of the fit."""
        return {"period": self.period, "Omega": self.Omega, "n_harmonics": self.n_harmonics,
                "mean": self.mean, "a": list(self.a), "b": list(self.b),
                "rel_error": self.rel_error, "n_samples": self.n_samples, "tol": self.tol,
                "errors_by_n": list(self.errors)}


def fit_waveform(t, y, period: float, n_harmonics: int | None = None,
                 tol: float | None = None, max_harmonics: int | None = None) -> FourierFit:
    """Fit N harmonics to periodic samples, N given or the smallest meeting a tolerance.

    Exactly one of ``n_harmonics`` and ``tol`` is given. With ``tol``, N is the smallest
    number of harmonics whose relative L2 truncation error (:func:`truncation_error`) is
    ≤ tol, trying N = 0, 1, … up to ``max_harmonics`` (default: as many as the samples
    determine, (M − 1)//2); ValueError when even that misses the tolerance.

    Parameters
    ----------
    t : sample times, s; y : samples; period : T, s
    n_harmonics : N; tol : relative L2 tolerance (> 0); max_harmonics : bound on N
    """
    if (n_harmonics is None) == (tol is None):
        raise ValueError("fit_waveform: give exactly one of n_harmonics and tol")
    ts, ys = _periodic_samples(t, y, period)
    if n_harmonics is not None:
        m, a, b = fit_fourier(ts, ys, n_harmonics, period)
        return FourierFit(m, tuple(a), tuple(b), float(period),
                          truncation_error(ts, ys, m, a, b, period), ts.size)
    if not tol > 0.0:
        raise ValueError(f"fit_waveform: tol must be > 0, got {tol}")
    top = (ts.size - 1) // 2 if max_harmonics is None else int(max_harmonics)
    errors = []
    for n in range(top + 1):
        m, a, b = fit_fourier(ts, ys, n, period)
        errors.append(truncation_error(ts, ys, m, a, b, period))
        if errors[-1] <= tol:
            return FourierFit(m, tuple(a), tuple(b), float(period), errors[-1], ts.size,
                              float(tol), tuple(errors))
    raise ValueError(f"fit_waveform: {top} harmonics leave a relative L2 error of "
                     f"{errors[-1]:.3g} > tol = {tol:g}; raise tol or max_harmonics")


def _periodic_samples(t, y, period):
    """Validated 1-D float arrays (t, y), the closing sample of a closed record dropped."""
    t = np.asarray(t, dtype=float).reshape(-1)
    y = np.asarray(y, dtype=float).reshape(-1)
    if t.size != y.size or t.size < 3:
        raise ValueError(f"periodic samples: need matching t and y with ≥ 3 samples, got "
                         f"{t.size} and {y.size}")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(y))):
        raise ValueError("periodic samples: t and y must be finite")
    if not period > 0.0:
        raise ValueError(f"periodic samples: the period must be > 0, got {period}")
    if abs((t[-1] - t[0]) - period) <= 1e-9 * period:
        t, y = t[:-1], y[:-1]
    return t, y


def _design_matrix(t, n_harmonics, Omega):
    """Columns 1, cos Ωt, sin Ωt, cos 2Ωt, sin 2Ωt, … (the order of the lstsq unknowns)."""
    A = np.empty((t.size, 2 * n_harmonics + 1))
    A[:, 0] = 1.0
    ph = np.multiply.outer(t, Omega * np.arange(1, n_harmonics + 1))
    A[:, 1::2], A[:, 2::2] = np.cos(ph), np.sin(ph)
    return A


# ---------------------------------------------------------------- Windkessel
def windkessel_pressure(Q_mean, a_Q, b_Q, Omega, R1, R2, C):
    """Periodic pressure of a 3-element Windkessel, harmonic by harmonic (docs/physics.md §10).

    P = R1 Q + P_c, C dP_c/dt = Q − P_c/R2. With y = Re(ŷ e^{inΩt}), ŷ = a − i b:
    P̂_n = [R1 + R2/(1 + i nΩ R2 C)] Q̂_n, P̄ = (R1 + R2) Q̄.

    Parameters
    ----------
    Q_mean : mean flow rate, m³/s
    a_Q, b_Q : Fourier coefficients of the flow rate, m³/s
    Omega : circular frequency of the first harmonic, rad/s
    R1, R2 : proximal and distal resistances, Pa·s/m³
    C : compliance, m³/Pa

    Returns
    -------
    (p_mean, a_p, b_p) : Pa, arrays of length N, Pa

    >>> p, a, b = windkessel_pressure(1.0, [1.0], [0.0], 1.0, 1.0, 1.0, 1.0)
    >>> p, a.tolist(), b.tolist()
    (2.0, [1.5], [0.5])
    """
    a_Q, b_Q = _coeffs(a_Q, b_Q)
    n = np.arange(1, a_Q.size + 1)
    Z = R1 + R2 / (1.0 + 1j * n * Omega * R2 * C)
    P = Z * (a_Q - 1j * b_Q)
    return float((R1 + R2) * Q_mean), P.real, -P.imag


def stand_in_from_record(t, Q, n_harmonics: int = 8, period: float = 0.955, R: float = 0.015,
                         R1: float = 1.1752e7, R2: float = 1.1167e8, C: float = 1.0163e-8) -> dict:
    """The stand-in waveform of physics.md §10 from a flow-rate record (the openBF ``uta`` inflow).

    Velocity U = Q/(πR²) by DFT (:func:`fit_fourier`); pressure from the 3-element Windkessel
    applied to the DFT of Q (:func:`windkessel_pressure`). Same keys as :func:`stand_in`.

    Parameters
    ----------
    t : sample times, s; Q : flow rate, m³/s (one period, uniformly sampled)
    n_harmonics : N; period : T, s; R : tube radius, m
    R1, R2 : Windkessel resistances, Pa·s/m³; C : compliance, m³/Pa
    """
    Omega = 2.0 * math.pi / period
    q_mean, a_q, b_q = fit_fourier(t, Q, n_harmonics, period)
    area = math.pi * R * R
    p_mean, a_p, b_p = windkessel_pressure(q_mean, a_q, b_q, Omega, R1, R2, C)
    return {"source": "stand_in_from_record", "period": period, "Omega": Omega, "R": R,
            "U_mean": q_mean / area, "a_v": (a_q / area).tolist(), "b_v": (b_q / area).tolist(),
            "p_mean": p_mean, "a_p": a_p.tolist(), "b_p": b_p.tolist(),
            "windkessel": {"R1": R1, "R2": R2, "C": C}}


# ---------------------------------------------------------------- packaged stand-ins
def stand_in() -> dict:
    """The packaged stand-in waveform of physics §10 (coefficients fitted from the openBF record).

    Keys: ``period`` (s), ``Omega`` (rad/s), ``R`` (m), ``U_mean`` (m/s), ``a_v``, ``b_v``
    (m/s), ``p_mean``, ``a_p``, ``b_p`` (Pa), ``windkessel`` (R1, R2 in Pa·s/m³, C in m³/Pa),
    ``source``.
    """
    text = resources.files("casfsi").joinpath("data", "standin_waveform.json").read_text()
    return json.loads(text)


# ---------------------------------------------------------------- helpers
def _check_lengths(a, b):
    if len(a) != len(b):
        raise ValueError(f"waveform coefficients of unequal length: {len(a)} cosine, "
                         f"{len(b)} sine")


def _coeffs(a, b):
    _check_lengths(a, b)
    return np.asarray(a, dtype=float).reshape(-1), np.asarray(b, dtype=float).reshape(-1)


def signal_parameters(case) -> list:
    """The parameters of the signals U(t), p(t) of a case (declared here, read by
    :func:`casfsi.model.from_case.case_signals` and the pulse-wave terms; see
    :mod:`casfsi.physics.parameters`): ``flow.U`` (m/s), ``flow.Omega`` (rad/s, also when the
    file gave ``Omega_bpm``), ``flow.ratio`` (harmonic), ``flow.a_v[k]``, ``flow.b_v[k]``
    (m/s, 1-based), ``flow.wave_speed`` (finite speeds, Moens–Korteweg resolved, m/s),
    ``flow.velocity_scale`` (when given), ``pressure.p_mean``, ``pressure.a_p[k]``,
    ``pressure.b_p[k]`` (Pa). All runtime."""
    from .declare import DIMENSIONLESS, Parameter, indexed
    fl, pr = case.flow, case.pressure
    omega_src = "flow.Omega_bpm" if "Omega_bpm" in (case.raw or {}).get("flow", {}) \
        else "flow.Omega"
    out = [Parameter("flow.U", "m/s", "runtime", fl.U),
           Parameter("flow.Omega", "rad/s", "runtime", fl.Omega, source=omega_src)]
    if fl.waveform == "harmonic":
        out.append(Parameter("flow.ratio", DIMENSIONLESS, "runtime", fl.ratio))
    out += indexed("flow.a_v", "m/s", fl.a_v) + indexed("flow.b_v", "m/s", fl.b_v)
    if fl.wave_speed != "infinite":
        out.append(Parameter("flow.wave_speed", "m/s", "runtime", case.wave_speed))
    if fl.velocity_scale is not None:
        out.append(Parameter("flow.velocity_scale", DIMENSIONLESS, "runtime",
                             fl.velocity_scale))
    out.append(Parameter("pressure.p_mean", "Pa", "runtime", pr.p_mean))
    return out + indexed("pressure.a_p", "Pa", pr.a_p) + indexed("pressure.b_p", "Pa", pr.b_p)
