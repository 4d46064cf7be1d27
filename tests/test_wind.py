"""Mean wind plus Dryden turbulence: statistics, spectra, axes, seeding and validation."""

import math

import numpy as np
import pytest

from solo_sim.errors import InputError
from solo_sim.plant.wind import (
    WindConfig,
    dryden_lengths_m,
    dryden_psd,
    dryden_sigmas,
    sample_wind,
)

DT_S = 0.01  # 100 Hz
N_LONG = 2**20  # 10 486 s of record
# Mean wind toward north, so the turbulence axes u, v, w are the NED columns N, E, D.
# At the default 2 m (clamped to 10 ft): L_u = L_v = 23.05 m, L_w = 3.048 m; with V = 20 m/s the
# correlation times L/V are 1.15 s and 0.15 s, corners at 0.14 Hz and 1.0 Hz.
CFG = WindConfig(mean_ned_m_s=(3.0, 0.0, 0.0), turbulence_w20_m_s=10.0, airspeed_m_s=20.0)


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
    """CFG's turbulence alone, (N_LONG, 3) in u, v, w order."""
    return sample_wind(CFG, DT_S, N_LONG, np.random.default_rng(2024)) - CFG.mean_ned_m_s


def test_calm_is_exactly_the_mean_and_draws_nothing():
    cfg = WindConfig(mean_ned_m_s=(1.5, -2.0, 0.25))
    rng = np.random.default_rng(11)
    out = sample_wind(cfg, DT_S, 1000, rng)
    assert out.shape == (1000, 3)
    assert np.array_equal(out, np.tile([1.5, -2.0, 0.25], (1000, 1)))
    assert rng.random() == np.random.default_rng(11).random()
    # ... whereas turbulence does draw, so the comparison above can tell.
    rng = np.random.default_rng(11)
    sample_wind(CFG, DT_S, 10, rng)
    assert rng.random() != np.random.default_rng(11).random()


def test_standard_deviations_match_sigmas(turb):
    # The std error of a sample σ over a record D of a process with correlation time T is about
    # σ √(T / 2D): 0.74 % for u (T = 1.15 s, D = 10 486 s), less for v and w. 4 % is > 5 of them.
    sigmas = np.array(dryden_sigmas(CFG))
    np.testing.assert_allclose(sigmas, [1.9629782, 1.9629782, 1.0], rtol=1e-6)
    np.testing.assert_allclose(turb.std(axis=0), sigmas, rtol=0.04)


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
    turb = sample_wind(cfg, DT_S, N_LONG, np.random.default_rng(5)) - mean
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
    a = sample_wind(CFG, DT_S, 5000, np.random.default_rng(3))
    b = sample_wind(CFG, DT_S, 5000, np.random.default_rng(3))
    c = sample_wind(CFG, DT_S, 5000, np.random.default_rng(4))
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
        sample_wind(cfg, DT_S, 10, np.random.default_rng(0))
