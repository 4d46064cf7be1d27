"""Mean wind plus Dryden turbulence: statistics, spectra, axes, seeding and validation."""

import math

import numpy as np
import pytest

from solo_sim.errors import InputError
from solo_sim.plant.wind import (
    WindConfig,
    dryden_lengths_m,
    dryden_psd,
    dryden_rotation_psd,
    dryden_sigmas,
    sample_wind,
)

DT_S = 0.01  # 100 Hz
N_LONG = 2**20  # 10 486 s of record
# Mean wind toward north, so the turbulence axes u, v, w are the NED columns N, E, D.
# At the default 2 m (clamped to 10 ft): L_u = L_v = 23.05 m, L_w = 3.048 m; with V = 20 m/s the
# correlation times L/V are 1.15 s and 0.15 s, corners at 0.14 Hz and 1.0 Hz.
CFG = WindConfig(mean_ned_m_s=(3.0, 0.0, 0.0), turbulence_w20_m_s=10.0, airspeed_m_s=20.0)
SPAN_M = 0.29  # the Solo's left-right rotor spacing, l √2: p's corner πV/(4b) at 8.6 Hz


def u_form(sigma, length, v, omega):
    """The standard's longitudinal form, one-sided in ω (rad/s), written out independently."""
    return sigma**2 * 2 * length / (math.pi * v) / (1 + (length * omega / v) ** 2)


def v_form(sigma, length, v, omega):
    """The standard's lateral / vertical form, one-sided in ω (rad/s)."""
    x2 = (length * omega / v) ** 2
    return sigma**2 * length / (math.pi * v) * (1 + 3 * x2) / (1 + x2) ** 2


def welch_rad_s(x, dt_s, nseg=2**13):
    """Averaged periodogram (Hann window, 50 % overlap): ω (rad/s) and one-sided Φ per rad/s."""
    win = np.hanning(nseg)
    starts = range(0, x.size - nseg + 1, nseg // 2)
    spec = np.mean([np.abs(np.fft.rfft(win * x[s : s + nseg])) ** 2 for s in starts], axis=0)
    psd_per_hz = 2.0 * spec * dt_s / np.sum(win**2)  # one-sided: both signs of f folded in
    f_hz = np.fft.rfftfreq(nseg, dt_s)
    return 2 * np.pi * f_hz, psd_per_hz / (2 * np.pi)  # dω = 2π df


def lag_corr(x, lag):
    return float(np.mean(x[:-lag] * x[lag:]) / np.mean(x * x))


@pytest.fixture(scope="module")
def turb():
    """CFG's turbulence alone, (N_LONG, 6) in u, v, w, p, q, r order."""
    out = sample_wind(CFG, DT_S, N_LONG, np.random.default_rng(2024), SPAN_M)
    return out - np.r_[CFG.mean_ned_m_s, 0.0, 0.0, 0.0]


def test_calm_is_exactly_the_mean_and_draws_nothing():
    cfg = WindConfig(mean_ned_m_s=(1.5, -2.0, 0.25))
    rng = np.random.default_rng(11)
    out = sample_wind(cfg, DT_S, 1000, rng, SPAN_M)
    assert out.shape == (1000, 6)
    assert np.array_equal(out, np.tile([1.5, -2.0, 0.25, 0.0, 0.0, 0.0], (1000, 1)))
    assert rng.random() == np.random.default_rng(11).random()
    # ... whereas turbulence does draw, so the comparison above can tell.
    rng = np.random.default_rng(11)
    sample_wind(CFG, DT_S, 10, rng, SPAN_M)
    assert rng.random() != np.random.default_rng(11).random()


def test_standard_deviations_match_sigmas(turb):
    # The std error of a sample σ over a record D of a process with correlation time T is about
    # σ √(T / 2D): 0.74 % for u (T = 1.15 s, D = 10 486 s), less for v and w. 4 % is > 5 of them.
    sigmas = np.array(dryden_sigmas(CFG))
    np.testing.assert_allclose(sigmas, [1.9629782, 1.9629782, 1.0], rtol=1e-6)
    np.testing.assert_allclose(turb[:, :3].std(axis=0), sigmas, rtol=0.04)


def test_psd_convention_is_one_sided_and_integrates_to_variance():
    omega = np.geomspace(1e-7, 1e7, 400_001)
    phi = dryden_psd(CFG, omega)
    sigmas, lengths, v = dryden_sigmas(CFG), dryden_lengths_m(CFG), CFG.airspeed_m_s
    np.testing.assert_allclose(phi[:, 0], u_form(sigmas[0], lengths[0], v, omega), rtol=1e-12)
    np.testing.assert_allclose(phi[:, 1], v_form(sigmas[1], lengths[1], v, omega), rtol=1e-12)
    np.testing.assert_allclose(phi[:, 2], v_form(sigmas[2], lengths[2], v, omega), rtol=1e-12)
    np.testing.assert_allclose(np.trapezoid(phi, omega, axis=0), np.square(sigmas), rtol=1e-4)


BANDS_HZ = np.array([0.2, 0.5, 1.0, 2.0, 5.0])  # all far below the 50 Hz Nyquist
# A band of width Δf (here ±30 % of its centre f) over a record D holds about D Δf independent
# periodogram values, so its mean has a relative std error of about 1/√(D Δf): 2.8 % at 0.2 Hz,
# 0.8 % at 5 Hz (measured over 30 seeds: 2.7 % and 0.7 %). Each band's tolerance is 4.5 of those
# plus 1 % for bias (aliasing and window leakage, 0.75 % at 5 Hz, less below).
BAND_RTOL = 0.01 + 4.5 / np.sqrt(N_LONG * DT_S * 0.6 * BANDS_HZ)


def band_means(omega, phi, centre_hz):
    """Mean of phi over the bins within ±30 % of each centre_hz."""
    f_hz = omega / (2 * np.pi)
    return np.array([phi[np.abs(f_hz / f - 1) <= 0.3].mean() for f in centre_hz])


@pytest.mark.parametrize(
    ("j", "own", "other"), [(0, u_form, v_form), (1, v_form, u_form), (2, v_form, u_form)]
)
def test_spectrum_matches_its_dryden_form_and_not_the_other(turb, j, own, other):
    omega, phi = welch_rad_s(turb[:, j], DT_S)
    args = (dryden_sigmas(CFG)[j], dryden_lengths_m(CFG)[j], CFG.airspeed_m_s)
    measured = band_means(omega, phi, BANDS_HZ)
    for analytic in (dryden_psd(CFG, omega)[:, j], own(*args, omega)):
        error = np.abs(measured / band_means(omega, analytic, BANDS_HZ) - 1)
        assert np.all(error < BAND_RTOL), (error, BAND_RTOL)
    # The other form with the same σ and L is off by 33 % or more somewhere in the bands (the v/w
    # form is flatter near the corner and 1.5 times higher far above it), far outside BAND_RTOL.
    assert np.max(np.abs(measured / band_means(omega, other(*args, omega), BANDS_HZ) - 1)) > 0.2


def test_vertical_spectrum_shape_high_over_low(turb):
    # w's corner (1 Hz) lies inside the bands, so its roll-off from 0.2 Hz to 5 Hz tells the two
    # forms apart: the v/w form falls by 1/4.4 of what the u form would with the same L.
    omega, phi = welch_rad_s(turb[:, 2], DT_S)
    lo, hi = band_means(omega, phi, (0.2, 5.0))
    args = (dryden_sigmas(CFG)[2], dryden_lengths_m(CFG)[2], CFG.airspeed_m_s)
    ratio_v = np.divide(*band_means(omega, v_form(*args, omega), (5.0, 0.2)))
    ratio_u = np.divide(*band_means(omega, u_form(*args, omega), (5.0, 0.2)))
    assert hi / lo == pytest.approx(ratio_v, rel=0.15)
    assert ratio_v / ratio_u > 2.0


@pytest.mark.parametrize(
    ("mean", "u_dir_ne"),
    [
        ((0.0, 5.0, 0.0), (0.0, 1.0)),  # toward east: u along east
        ((-3.0, -3.0, 1.0), (-math.sqrt(0.5), -math.sqrt(0.5))),  # toward south-west
        ((0.0, 0.0, 0.0), (1.0, 0.0)),  # calm mean: u along north
    ],
)
def test_u_lies_along_the_mean_wind(mean, u_dir_ne):
    # At low altitude σ_u = σ_v and L_u = L_v, so only the form tells u from v: at lag 2L/V the
    # u form's autocorrelation exp(-τV/L) is e^-2 = 0.135 while the v form's (1 - τV/2L)
    # exp(-τV/L) is 0. The estimates' std error is about √(T/D) ≈ 0.01; the tolerance is 0.04.
    cfg = WindConfig(mean_ned_m_s=mean, turbulence_w20_m_s=10.0, airspeed_m_s=20.0)
    turb = sample_wind(cfg, DT_S, N_LONG, np.random.default_rng(5), SPAN_M)[:, :3] - mean
    lag = round(2 * dryden_lengths_m(cfg)[0] / cfg.airspeed_m_s / DT_S)
    n_dir = np.asarray(u_dir_ne)
    along = turb[:, :2] @ n_dir
    across = turb[:, :2] @ np.array([-n_dir[1], n_dir[0]])
    sigma_u, sigma_v, sigma_w = dryden_sigmas(cfg)
    assert along.std() == pytest.approx(sigma_u, rel=0.04)
    assert across.std() == pytest.approx(sigma_v, rel=0.04)
    assert turb[:, 2].std() == pytest.approx(sigma_w, rel=0.04)
    assert lag_corr(along, lag) == pytest.approx(math.exp(-2), abs=0.04)
    assert lag_corr(across, lag) == pytest.approx(0.0, abs=0.04)


def test_same_seed_same_wind_other_seed_other_wind():
    a = sample_wind(CFG, DT_S, 5000, np.random.default_rng(3), SPAN_M)
    b = sample_wind(CFG, DT_S, 5000, np.random.default_rng(3), SPAN_M)
    c = sample_wind(CFG, DT_S, 5000, np.random.default_rng(4), SPAN_M)
    assert np.array_equal(a, b)
    assert not np.any(np.all(a == c, axis=0))


def test_length_scales_altitude_clamp_and_airspeed_floor():
    # 100 ft: L_w = 100 ft, L_u = 100 / 0.2593^1.2 ft = 505.3 ft.
    l_u, l_v, l_w = dryden_lengths_m(WindConfig(altitude_m=30.48))
    assert (l_u, l_w) == (pytest.approx(505.3 * 0.3048, rel=1e-3), pytest.approx(30.48))
    assert l_v == l_u
    assert dryden_lengths_m(WindConfig(altitude_m=0.5)) == dryden_lengths_m(
        WindConfig(altitude_m=3.048)
    )
    assert dryden_lengths_m(WindConfig(altitude_m=900.0))[2] == pytest.approx(304.8)
    omega = np.linspace(0.0, 10.0, 11)
    slow = dryden_psd(WindConfig(turbulence_w20_m_s=5.0, airspeed_m_s=0.0), omega)
    np.testing.assert_array_equal(
        slow, dryden_psd(WindConfig(turbulence_w20_m_s=5.0, airspeed_m_s=0.5), omega)
    )


@pytest.mark.parametrize(
    ("changes", "key"),
    [
        ({"turbulence_w20_m_s": -1.0}, "turbulence_w20_m_s"),
        ({"turbulence_w20_m_s": math.nan}, "turbulence_w20_m_s"),
        ({"altitude_m": math.nan}, "altitude_m"),
        ({"airspeed_m_s": -0.1}, "airspeed_m_s"),
        ({"mean_ned_m_s": (0.0, math.nan, 0.0)}, "mean_ned_m_s"),
        ({"mean_ned_m_s": (0.0, 0.0, math.inf)}, "mean_ned_m_s"),
    ],
)
def test_problems_name_the_key(changes, key):
    assert WindConfig().problems() == []
    cfg = WindConfig(**changes)
    assert [k for k, _ in cfg.problems()] == [key]
    with pytest.raises(InputError, match=key):
        sample_wind(cfg, DT_S, 10, np.random.default_rng(0), SPAN_M)


# --------------------------------------------------------------------------------------------
# The rotational components p, q, r


def p_form(sigma_w, length_w, b, v, omega):
    """MIL-F-8785C's p_g form, one-sided in ω (rad/s), written out independently."""
    return (sigma_w**2 / (v * length_w) * 0.8 * (math.pi * length_w / (4 * b)) ** (1 / 3)
            / (1 + (4 * b * omega / (math.pi * v)) ** 2))  # fmt: skip


def test_rotational_psds_are_the_standards_forms():
    omega = np.geomspace(1e-3, 1e4, 2001)
    phi = dryden_rotation_psd(CFG, SPAN_M, omega)
    sigmas, lengths, v = dryden_sigmas(CFG), dryden_lengths_m(CFG), CFG.airspeed_m_s
    np.testing.assert_allclose(phi[:, 0], p_form(sigmas[2], lengths[2], SPAN_M, v, omega),
                               rtol=1e-12)  # fmt: skip
    x = omega / v
    q = (
        x**2
        / (1 + (4 * SPAN_M * omega / (math.pi * v)) ** 2)
        * v_form(sigmas[2], lengths[2], v, omega)
    )
    r = (
        x**2
        / (1 + (3 * SPAN_M * omega / (math.pi * v)) ** 2)
        * v_form(sigmas[1], lengths[1], v, omega)
    )
    np.testing.assert_allclose(phi[:, 1], q, rtol=1e-12)
    np.testing.assert_allclose(phi[:, 2], r, rtol=1e-12)
    # σ_p² in closed form: 0.1 π² σ_w² (π L_w / 4b)^(1/3) / (b L_w).
    var_p = 0.1 * math.pi**2 * sigmas[2] ** 2 * (math.pi * lengths[2] / (4 * SPAN_M)) ** (1 / 3)
    var_p /= SPAN_M * lengths[2]
    dense = np.geomspace(1e-6, 1e7, 400_001)
    assert np.trapezoid(dryden_rotation_psd(CFG, SPAN_M, dense)[:, 0], dense) == pytest.approx(
        var_p, rel=1e-4
    )


def test_rotational_variances_match_the_integrated_forms(turb):
    # Correlation times are at most L_w / V = 0.15 s, so over 10 486 s the sample σ's std error
    # is below 0.3 %; 4 % is far outside it and far inside a wrong form (b or 4b vs 3b: > 10 %).
    dense = np.geomspace(1e-6, 1e7, 400_001)
    sigma = np.sqrt(np.trapezoid(dryden_rotation_psd(CFG, SPAN_M, dense), dense, axis=0))
    np.testing.assert_allclose(turb[:, 3:].std(axis=0), sigma, rtol=0.04)
    assert np.all(sigma > 0.0)


ROT_BANDS_HZ = np.array([0.5, 1.0, 2.0, 5.0, 10.0, 20.0])


@pytest.mark.parametrize("j", [0, 1, 2])
def test_rotational_spectra_match_the_forms(turb, j):
    # p's and r's corners (8.6 and 11.5 Hz) are within a decade of the 50 Hz Nyquist frequency,
    # so the samples' spectrum is the form aliased: Σ_k Φ(|ω + k ω_s|) (exactly so for exact
    # samples of the continuous process). Tolerances as for the linear ones.
    omega, phi = welch_rad_s(turb[:, 3 + j], DT_S)
    omega_s = 2 * np.pi / DT_S
    aliased = sum(
        dryden_rotation_psd(CFG, SPAN_M, np.abs(omega + k * omega_s))[:, j]
        for k in range(-100, 101)
    )
    measured = band_means(omega, phi, ROT_BANDS_HZ)
    ratio = measured / band_means(omega, aliased, ROT_BANDS_HZ)
    rtol = 0.01 + 4.5 / np.sqrt(N_LONG * DT_S * 0.6 * ROT_BANDS_HZ)
    assert np.all(np.abs(ratio - 1) < rtol), (ratio, rtol)
    # Unaliased, the top band would be off by more than its tolerance for p: the test can tell.
    if j == 0:
        plain = band_means(omega, dryden_rotation_psd(CFG, SPAN_M, omega)[:, j], ROT_BANDS_HZ)
        assert abs(measured[-1] / plain[-1] - 1) > rtol[-1]


def _coherence(x, y, dt_s, nseg=2**12):
    win = np.hanning(nseg)
    starts = range(0, x.size - nseg + 1, nseg // 2)
    fx = np.array([np.fft.rfft(win * x[s : s + nseg]) for s in starts])
    fy = np.array([np.fft.rfft(win * y[s : s + nseg]) for s in starts])
    sxy = np.mean(fx * np.conj(fy), axis=0)
    c = np.abs(sxy) ** 2 / (np.mean(np.abs(fx) ** 2, 0) * np.mean(np.abs(fy) ** 2, 0))
    return np.fft.rfftfreq(nseg, dt_s), c


def test_q_and_r_are_filtered_w_and_v_of_the_same_air_and_p_is_its_own():
    # At 1 kHz (aliasing, which mixes frequencies with different q/w ratios, is negligible in
    # 2-20 Hz) q is w through a linear filter, so their coherence is 1 but for the discrete
    # noise of the extra state (h^5 small); p's noise is its own.
    dt = 0.001
    turb = sample_wind(CFG, dt, 2**19, np.random.default_rng(6), SPAN_M)
    f, c_qw = _coherence(turb[:, 4], turb[:, 2], dt)
    _, c_rv = _coherence(turb[:, 5], turb[:, 1], dt)
    _, c_pw = _coherence(turb[:, 3], turb[:, 2], dt)
    band = (f > 2.0) & (f < 20.0)
    assert np.all(c_qw[band] > 0.99) and np.all(c_rv[band] > 0.99)
    assert np.mean(c_pw[band]) < 0.02  # independent: coherence ~ 1 / segments
    # The signs: q = +(s/V) H w leads w, so E[w(t+h) q(t)] - E[w(t) q(t+h)] = -2 c R_w'(h) > 0;
    # r = -(s/V) H v gives the opposite sign with v.
    dq = np.mean(turb[1:, 2] * turb[:-1, 4] - turb[:-1, 2] * turb[1:, 4])
    dr = np.mean(turb[1:, 1] * turb[:-1, 5] - turb[:-1, 1] * turb[1:, 5])
    assert dr < 0.0 < dq


def test_the_rotation_leaves_the_linear_turbulence_and_its_draws_as_they_were():
    # u, v, w draw first and in the same order as without p, q, r; every rotational draw comes
    # after: two spans give the same u, v, w and different p (b sets its filter).
    a = sample_wind(CFG, DT_S, 4000, np.random.default_rng(8), SPAN_M)
    b = sample_wind(CFG, DT_S, 4000, np.random.default_rng(8), 2 * SPAN_M)
    assert np.array_equal(a[:, :3], b[:, :3])
    assert a[:, 3].std() > 1.1 * b[:, 3].std()


@pytest.mark.parametrize("dt_s", [0.001, 0.0025, 0.02])
def test_rotational_variance_holds_at_any_sample_period(dt_s):
    # The exact discretisation: the samples' variance is the continuous one at any dt.
    cfg = WindConfig(turbulence_w20_m_s=10.0, airspeed_m_s=5.0)
    out = sample_wind(cfg, dt_s, 400_000, np.random.default_rng(1), SPAN_M)
    dense = np.geomspace(1e-6, 1e7, 400_001)
    sigma = np.sqrt(np.trapezoid(dryden_rotation_psd(cfg, SPAN_M, dense), dense, axis=0))
    np.testing.assert_allclose(out[:, 3:].std(axis=0), sigma, rtol=0.06)
