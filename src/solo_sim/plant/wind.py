"""Wind: a mean wind plus Dryden turbulence (MIL-F-8785C low-altitude forms, MIL-HDBK-1797),
linear (u, v, w) and rotational (p, q, r).

The turbulence is generated for a whole run before it starts, as an (n, 3) array in NED, so the
per-step loop only indexes it. It is seeded from the run's generator and, with turbulence off,
draws nothing from it, so adding a calm wind to a scenario leaves every other random stream as
it was.

Axes. The turbulence components are u along the mean horizontal wind (north when the mean wind
has no horizontal part), v horizontal and 90° to the right of u (east when u is north), and w
down; u and v are rotated into north and east, w is the down component.

Spectra. ``dryden_psd`` and the tests use the ONE-SIDED convention in temporal angular frequency
ω (rad/s): Φ(ω) is defined for ω >= 0 and ∫_0^∞ Φ(ω) dω = σ². With Taylor's frozen-turbulence
hypothesis (Ω = ω / V):

    Φ_u(ω) = σ_u² (2 L_u / (π V)) / (1 + (L_u ω / V)²)
    Φ_v(ω) = σ_v² (L_v / (π V)) (1 + 3 (L_v ω / V)²) / (1 + (L_v ω / V)²)²,  Φ_w likewise.

They are |H(jω)|² of the standard's shaping filters, H_u(s) = σ_u √(2 L_u/(π V)) / (1 + (L_u/V) s)
and H_v(s) = σ_v √(L_v/(π V)) (1 + √3 (L_v/V) s) / (1 + (L_v/V) s)², driven by the "unit" white
noise of this convention: autocorrelation π δ(τ) (one-sided PSD 1 per rad/s).

Rotational components, with b the span (``span_m``; for a multirotor the distance between the
rotor centres of a left-right pair) and the same one-sided convention:

    Φ_p(ω) = σ_w² 0.8 (π L_w / (4 b))^(1/3) / (L_w V (1 + (4 b ω / (π V))²))
    Φ_q(ω) = (ω / V)² / (1 + (4 b ω / (π V))²) Φ_w(ω)
    Φ_r(ω) = (ω / V)² / (1 + (3 b ω / (π V))²) Φ_v(ω),

the shaping filters H_p = σ_w √(0.8 / V) (π / (4 b))^(1/6) / (L_w^(1/3) (1 + 4 b s / (π V))),
H_q = (s / V) / (1 + 4 b s / (π V)) H_w and H_r = -(s / V) / (1 + 3 b s / (π V)) H_v
(MIL-HDBK-1797 §B.3.7.1.4; q_g = ∂w_g/∂x and r_g = -∂v_g/∂x with Taylor's hypothesis). p_g is
driven by noise of its own; q_g and r_g are the filtered w_g and v_g of the same realisation, so
they are generated from the w and v filters' own states and draws, augmented by one state each.

Discretisation. Each filter is written in Jordan form, z1' = -a z1 + n, z2' = -a z2 + z1 with
a = V/L and output y = c·z, and sampled EXACTLY: z[k+1] = A_d z[k] + e[k] with A_d = exp(A dt)
and e[k] ~ N(0, Q_d), Q_d = π ∫_0^dt exp(Aτ) B Bᵀ exp(Aᵀτ) dτ. Unlike zero-order-holding the noise,
this gives samples of the continuous process itself, so their variance is σ² at any dt, and
the state starts from its stationary distribution, so there is no start-up transient. The
augmented (rotational) filters are sampled exactly in the same sense: A_d by the matrix
exponential, Q_d by Gauss-Legendre quadrature of its rank-one integrand (positive definite by
construction), the stationary covariance from the Lyapunov equation. Their noise reuses the
linear filters' draws for the shared states (the Cholesky factor is lower triangular), so adding
them leaves u, v, w exactly as they were; their own draws come after every linear one.
"""

import functools
import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..jit import entry, njit
from ..linalg import expm

Vec3 = tuple[float, float, float]

FT_M = 0.3048
ALTITUDE_MIN_FT = 10.0  # MIL-F-8785C low-altitude model: valid for 10 ft <= h <= 1000 ft
ALTITUDE_MAX_FT = 1000.0
AIRSPEED_FLOOR_M_S = 0.5  # Taylor's hypothesis breaks down as V -> 0; L/V must stay finite
_SQRT3 = math.sqrt(3.0)


@dataclass(frozen=True)
class WindConfig:
    """A mean wind plus Dryden turbulence.

    Parameters
    ----------
    mean_ned_m_s
        Mean velocity of the air in NED, m/s: the direction the wind blows TOWARD (a wind "from
        the west" at 5 m/s is ``(0, 5, 0)``).
    turbulence_w20_m_s
        Wind speed at 20 ft (6.096 m), m/s. It sets the vertical intensity σ_w = 0.1 W20 (the
        standard's light/moderate/severe are W20 = 15/30/45 kt). 0 turns turbulence off.
    altitude_m
        Height above ground, m. The length scales and intensities use it clamped to the
        low-altitude model's validity range, 10 ft..1000 ft (3.048 m..304.8 m), so a vehicle
        flying lower than 10 ft sees the 10 ft turbulence.
    airspeed_m_s
        V, the mean speed of the vehicle relative to the air, m/s, which converts the spatial
        spectra to temporal ones (Taylor's frozen-turbulence hypothesis). Assumed, not computed
        from the flight, and floored at 0.5 m/s because a hovering vehicle would make the
        correlation time L/V infinite.
    """

    mean_ned_m_s: Vec3 = (0.0, 0.0, 0.0)
    turbulence_w20_m_s: float = 0.0
    altitude_m: float = 2.0
    airspeed_m_s: float = 1.0

    def problems(self) -> list[tuple[str, str]]:
        """(key, message) for each value that is not finite or out of range."""
        out = []
        mean = tuple(self.mean_ned_m_s)
        if len(mean) != 3 or not all(math.isfinite(x) for x in mean):
            out.append(("mean_ned_m_s", f"must be three finite numbers, got {mean}"))
        for key in ("turbulence_w20_m_s", "altitude_m", "airspeed_m_s"):
            value = getattr(self, key)
            if not (math.isfinite(value) and value >= 0.0):
                out.append((key, f"must be finite and >= 0, got {value}"))
        return out

    @property
    def turbulent(self) -> bool:
        """Whether the config has turbulence (W20 > 0)."""
        return self.turbulence_w20_m_s > 0.0


def _altitude_ft(cfg: WindConfig) -> float:
    return min(max(cfg.altitude_m / FT_M, ALTITUDE_MIN_FT), ALTITUDE_MAX_FT)


def _airspeed_m_s(cfg: WindConfig) -> float:
    return max(cfg.airspeed_m_s, AIRSPEED_FLOOR_M_S)


def dryden_lengths_m(cfg: WindConfig) -> Vec3:
    """Length scales (L_u, L_v, L_w), m: L_w = h, L_u = L_v = h / (0.177 + 0.000823 h)^1.2.

    The formulas take h in ft (clamped to 10..1000 ft); the results are converted to metres.
    """
    h = _altitude_ft(cfg)
    l_uv = h / (0.177 + 0.000823 * h) ** 1.2
    return (l_uv * FT_M, l_uv * FT_M, h * FT_M)


def dryden_sigmas(cfg: WindConfig) -> Vec3:
    """Intensities (σ_u, σ_v, σ_w), m/s.

    σ_w = 0.1 W20 and σ_u = σ_v = σ_w / (0.177 + 0.000823 h)^0.4, h in ft clamped to 10..1000 ft.
    """
    sigma_w = 0.1 * cfg.turbulence_w20_m_s
    sigma_uv = sigma_w / (0.177 + 0.000823 * _altitude_ft(cfg)) ** 0.4
    return (sigma_uv, sigma_uv, sigma_w)


def dryden_psd(cfg: WindConfig, omega_rad_s: np.ndarray) -> np.ndarray:
    """Analytic one-sided PSDs (Φ_u, Φ_v, Φ_w), (m/s)² per rad/s, at ω >= 0 (rad/s).

    Columns are the turbulence axes u, v, w (not NED); ∫_0^∞ Φ dω = σ² for each.
    """
    omega = np.asarray(omega_rad_s, dtype=float)
    v = _airspeed_m_s(cfg)
    out = np.empty((omega.size, 3))
    for j, (sigma, length) in enumerate(
        zip(dryden_sigmas(cfg), dryden_lengths_m(cfg), strict=True)
    ):
        x2 = (length * omega.ravel() / v) ** 2
        if j == 0:
            out[:, j] = sigma**2 * 2.0 * length / (math.pi * v) / (1.0 + x2)
        else:
            out[:, j] = sigma**2 * length / (math.pi * v) * (1.0 + 3.0 * x2) / (1.0 + x2) ** 2
    return out


def _exp_moments(x: float) -> tuple[float, float, float]:
    """g_k(x) = ∫_0^1 s^k exp(-x s) ds for k = 0, 1, 2.

    The closed forms cancel catastrophically for small x (a dt much shorter than L/V, the usual
    case), so there the Taylor series is summed instead; its terms fall below 1e-24 by m = 20.
    """
    if x < 0.5:
        terms = np.cumprod(np.r_[1.0, -x / np.arange(1.0, 21.0)])  # (-x)^m / m!
        m = np.arange(21.0)
        return tuple(float(np.sum(terms / (m + k + 1.0))) for k in range(3))
    e = math.exp(-x)
    g0 = -math.expm1(-x) / x
    g1 = (g0 - e) / x  # integration by parts: g_k = (k g_{k-1} - e^{-x}) / x
    g2 = (2.0 * g1 - e) / x
    return g0, g1, g2


def _filter_matrices(sigma: float, length_m: float, v_m_s: float, dt_s: float, dryden_u: bool):
    """(A_d, chol(Q_d), c, chol(P)) of one component's exact discrete-time Jordan-form filter."""
    a, h = v_m_s / length_m, dt_s
    ad = math.exp(-a * h) * np.array([[1.0, 0.0], [h, 1.0]])
    g0, g1, g2 = _exp_moments(2.0 * a * h)
    qd = math.pi * np.array([[h * g0, h * h * g1], [h * h * g1, h**3 * g2]])
    # Stationary covariance, the solution of A P + P Aᵀ + π B Bᵀ = 0.
    p = math.pi * np.array([[1 / (2 * a), 1 / (4 * a * a)], [1 / (4 * a * a), 1 / (4 * a**3)]])
    if dryden_u:  # σ √(2L/(πV)) / (1 + s/a) = σ √(2a/π) / (s + a): only z1
        c = np.array([sigma * math.sqrt(2.0 * a / math.pi), 0.0])
    else:  # K (1 + √3 s/a) / (1 + s/a)² = K a (√3 s + a) / (s + a)², K = σ/√(πa)
        k = sigma / math.sqrt(math.pi * a)
        c = np.array([k * _SQRT3 * a, k * a * a * (1.0 - _SQRT3)])
    return ad, np.linalg.cholesky(qd), c, np.linalg.cholesky(p)


def dryden_rotation_psd(cfg: WindConfig, span_m: float, omega_rad_s: np.ndarray) -> np.ndarray:
    """Analytic one-sided PSDs (Φ_p, Φ_q, Φ_r), (rad/s)² per rad/s, at ω >= 0 (rad/s), for a
    vehicle of span ``span_m`` (m). Axes as the linear ones: p about u, q about v, r about w."""
    omega = np.asarray(omega_rad_s, dtype=float).ravel()
    v = _airspeed_m_s(cfg)
    b = span_m
    sigma_w, length_w = dryden_sigmas(cfg)[2], dryden_lengths_m(cfg)[2]
    lin = dryden_psd(cfg, omega)
    out = np.empty((omega.size, 3))
    x_p = (4.0 * b * omega / (math.pi * v)) ** 2
    out[:, 0] = (
        sigma_w**2
        * 0.8
        * (math.pi * length_w / (4.0 * b)) ** (1 / 3)
        / (length_w * v * (1.0 + x_p))
    )
    out[:, 1] = (omega / v) ** 2 / (1.0 + x_p) * lin[:, 2]
    out[:, 2] = (omega / v) ** 2 / (1.0 + (3.0 * b * omega / (math.pi * v)) ** 2) * lin[:, 1]
    return out


def _exact_lti(a: np.ndarray, b: np.ndarray, dt_s: float) -> tuple[np.ndarray, ...]:
    """(A_d, chol(Q_d), chol(P)) of x' = A x + B n, n the unit noise of this module's convention
    (autocorrelation π δ): A_d = exp(A dt), Q_d = π ∫_0^dt exp(Aτ) B Bᵀ exp(Aᵀτ) dτ by Van Loan's
    method (one exponential of [[-A, π B Bᵀ], [0, Aᵀ]] dt: its lower-right block is A_dᵀ and
    Q_d = A_d times its upper-right block; C. F. Van Loan, IEEE TAC 23(3), 1978), exact to
    rounding; P from A P + P Aᵀ + π B Bᵀ = 0."""
    m = len(a)
    q = math.pi * np.outer(b, b)
    block = np.zeros((2 * m, 2 * m))
    block[:m, :m], block[:m, m:], block[m:, m:] = -a, q, a.T
    f = expm(block * dt_s)
    ad = f[m:, m:].T
    qd = ad @ f[:m, m:]
    eye = np.eye(m)
    p = np.linalg.solve(np.kron(eye, a) + np.kron(a, eye), -q.ravel()).reshape(m, m)
    return ad, np.linalg.cholesky(0.5 * (qd + qd.T)), np.linalg.cholesky(0.5 * (p + p.T))


def _gust_rate_filter(sigma: float, length_m: float, v_m_s: float, pole: float, sign: float):
    """(A, B, c) of the v or w Jordan filter augmented by x' = -pole x + pole y, y its output;
    the output is sign (pole / V) (y - x), i.e. sign (s / V) / (1 + s / pole) applied to y."""
    a = v_m_s / length_m
    k = sigma / math.sqrt(math.pi * a)
    cy = np.array([k * _SQRT3 * a, k * a * a * (1.0 - _SQRT3)])
    am = np.array([[-a, 0.0, 0.0], [1.0, -a, 0.0], [pole * cy[0], pole * cy[1], -pole]])
    c = sign * pole / v_m_s * np.array([cy[0], cy[1], -1.0])
    return am, np.array([1.0, 0.0, 0.0]), c


@njit(cache=True)
def _run_filter(ad, lq, c, z0, e, y, z, zn):
    """y[k] = c·z[k], z[k+1] = ad z[k] + lq e[k], for an m-state filter and n samples (n up to
    ~1e6). ``y`` and the work vectors ``z``, ``zn`` (m) are given, not allocated: the function
    runs from saved machine code."""
    n, m = e.shape[0], z0.shape[0]
    for i in range(m):
        z[i] = z0[i]
    for k in range(n):
        acc = 0.0
        for i in range(m):
            acc += c[i] * z[i]
        y[k] = acc
        for i in range(m):
            acc = 0.0
            for j in range(m):
                acc += ad[i, j] * z[j]
            for j in range(m):
                acc += lq[i, j] * e[k, j]
            zn[i] = acc
        for i in range(m):
            z[i] = zn[i]


_RUN_FILTER = entry(_run_filter)  # what Python calls: saved machine code when there is some


def _filtered(ad, lq, c, z0, e) -> np.ndarray:
    y = np.empty(e.shape[0])
    m = len(z0)
    args = (ad, lq, c, z0, e)
    _RUN_FILTER(*map(np.ascontiguousarray, args), y, np.empty(m), np.empty(m))
    return y


@functools.lru_cache(maxsize=64)
def _filters(sigmas: Vec3, lengths: Vec3, v: float, dt_s: float, span_m: float) -> tuple:
    """The exact discrete filters (A_d, chol Q_d, c, chol P) of u, v, w and of p_g, q_g, r_g:
    pure functions of their floats, kept for the next run of the same wind (a sweep, a batch)."""
    linear = tuple(
        _filter_matrices(sigma, length, v, dt_s, dryden_u=j == 0)
        for j, (sigma, length) in enumerate(zip(sigmas, lengths, strict=True))
    )
    a_p = math.pi * v / (4.0 * span_m)
    gain_p = sigmas[2] * math.sqrt(0.8 / v) * (math.pi / (4.0 * span_m)) ** (1 / 6)
    gain_p /= lengths[2] ** (1 / 3)
    ad, lq, lp = _exact_lti(np.array([[-a_p]]), np.array([1.0]), dt_s)
    rotation = [(ad, lq, np.array([gain_p * a_p]), lp)]
    for j, pole, sign in ((2, a_p, 1.0), (1, math.pi * v / (3.0 * span_m), -1.0)):
        am, bm, c = _gust_rate_filter(sigmas[j], lengths[j], v, pole, sign)
        ad, lq, lp = _exact_lti(am, bm, dt_s)
        rotation.append((ad, lq, c, lp))
    for m in (*linear, *rotation):  # shared between runs: nobody may change them
        for x in m:
            x.setflags(write=False)
    return linear, tuple(rotation)


def sample_wind(
    cfg: WindConfig, dt_s: float, n: int, rng: np.random.Generator, span_m: float
) -> np.ndarray:
    """n samples, dt_s apart, of the wind (air velocity) and the air's rotation, in NED.

    Parameters
    ----------
    cfg
        The wind; an invalid one raises ``InputError`` naming the key.
    dt_s
        Sample period, s (> 0).
    n
        Number of samples (>= 0).
    rng
        Source of the turbulence's randomness; not drawn from when W20 = 0.
    span_m
        b of the rotational components, m (> 0): the vehicle's rotor spacing.

    Returns
    -------
    np.ndarray
        (n, 6) float64: columns north, east, down of the air's velocity (m/s; mean plus
        turbulence), then of its rotation (p_g, q_g, r_g rotated into NED axes, rad/s; 0 in calm
        air).
    """
    for key, message in cfg.problems():
        raise InputError(f"wind.{key}: {message}")
    if not (math.isfinite(dt_s) and dt_s > 0.0) or n < 0:
        raise ValueError(f"need dt_s > 0 and n >= 0, got dt_s={dt_s}, n={n}")
    if not (math.isfinite(span_m) and span_m > 0.0):
        raise ValueError(f"need span_m > 0, got {span_m}")
    out = np.zeros((n, 6))
    out[:, :3] = np.asarray(cfg.mean_ned_m_s, dtype=float)
    if not cfg.turbulent or n == 0:
        return out
    v = _airspeed_m_s(cfg)
    uvw, pqr = np.empty((3, n)), np.empty((3, n))
    linear, rotation = _filters(dryden_sigmas(cfg), dryden_lengths_m(cfg), v, dt_s, span_m)
    draws = []
    for j, (ad, lq, c, lp) in enumerate(linear):
        xi = rng.standard_normal(2)
        e = rng.standard_normal((n, 2))
        uvw[j] = _filtered(ad, lq, c, lp @ xi, e)  # stationary start: no warm-up transient
        draws.append((xi, e))
    # The rotational ones, drawn after every linear draw: p from noise of its own, q and r from
    # the w and v filters' draws plus one more each (the factors are lower triangular, so the
    # shared states see exactly the linear filters' noise and start).
    ad, lq, c, lp = rotation[0]
    pqr[0] = _filtered(ad, lq, c, lp @ rng.standard_normal(1), rng.standard_normal((n, 1)))
    for row, j in ((1, 2), (2, 1)):
        ad, lq, c, lp = rotation[row]
        xi, e_lin = draws[j]
        z0 = lp @ np.r_[xi, rng.standard_normal(1)]
        pqr[row] = _filtered(ad, lq, c, z0, np.column_stack([e_lin, rng.standard_normal(n)]))
    north, east = cfg.mean_ned_m_s[0], cfg.mean_ned_m_s[1]
    psi = math.atan2(east, north) if (north or east) else 0.0
    cos_p, sin_p = math.cos(psi), math.sin(psi)
    for col, comp in ((0, uvw), (3, pqr)):
        out[:, col] += cos_p * comp[0] - sin_p * comp[1]
        out[:, col + 1] += sin_p * comp[0] + cos_p * comp[1]
        out[:, col + 2] += comp[2]
    return out
