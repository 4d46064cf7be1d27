"""Every controller meets the interface; ATSMC implements Eqs. 10-24 as written."""

import math

import numpy as np
import pytest

from solo_sim import params
from solo_sim.controllers import REGISTRY, controller_class
from solo_sim.controllers.atsmc import ATSMC, ATSMCGains, alpha_without_cap
from solo_sim.controllers.base import OUT_SIZE
from solo_sim.errors import InputError

DT = 1e-3


@pytest.mark.parametrize("name", sorted(REGISTRY))
def test_controller_meets_the_interface(name):
    cls = REGISTRY[name]
    ctl = cls(DT)
    prm, st = ctl.parameter_vector(), ctl.initial_state()
    assert prm.dtype == np.float64 and st.dtype == np.float64
    assert prm[0] == DT
    out = np.full(OUT_SIZE, 7.0)
    # At hover with zero error a controller asks for no torque.
    cls.kernel(np.zeros(9), np.zeros(9), prm, st, out)
    np.testing.assert_array_equal(out[:3], 0.0)
    assert out[9] == 7.0  # a torque controller leaves the thrust slot to the loop
    assert np.all(np.isfinite(st))


@pytest.mark.parametrize("name", sorted(REGISTRY))
def test_controller_opposes_an_error_on_every_axis(name):
    cls = REGISTRY[name]
    ctl = cls(DT)
    prm, st = ctl.parameter_vector(), ctl.initial_state()
    out = np.zeros(OUT_SIZE)
    x = np.zeros(9)
    x[:3] = [0.1, -0.1, 0.2]  # positive roll, negative pitch, positive yaw error
    cls.kernel(x, np.zeros(9), prm, st, out)
    assert out[0] < 0 and out[1] > 0 and out[2] < 0


def test_unknown_controller_is_an_input_error_listing_the_known_ones():
    with pytest.raises(InputError, match=r"--controller: unknown controller 'lqr' \(known: ") as e:
        controller_class("lqr")
    for name in REGISTRY:
        assert name in str(e.value)
    assert "FILE.py:NAME" in str(e.value)


def test_unknown_gain_is_an_input_error():
    with pytest.raises(InputError, match=r"s.toml: controller.gains.kappa: unknown gain"):
        ATSMC.gains_from_mapping({"kappa": 1.0}, "s.toml")
    with pytest.raises(InputError, match=r"controller.gains.mu: expected a list of 3 numbers"):
        ATSMC.gains_from_mapping({"mu": 0.5}, "s.toml")


def test_table_2_defaults():
    g = ATSMCGains()
    assert g.lambda_ == (4.68, 4.68, 3.84)
    assert g.mu == (0.25,) * 3 and g.rho == (3.0,) * 3 and g.epsilon == (0.6,) * 3
    assert g.omega_bar == (200.0,) * 3 and g.eta == (0.01,) * 3
    assert g.alpha_min == (2.001,) * 3 and g.alpha_max == (2.12,) * 3


def _tick(ctl, st, x, ref):
    out = np.zeros(OUT_SIZE)
    ATSMC.kernel(np.asarray(x, float), np.asarray(ref, float), ctl.parameter_vector(), st, out)
    return out


def test_atsmc_first_tick_is_eq_16_plus_eq_17_with_zero_sigma_dot():
    ctl = ATSMC(DT)
    st = ctl.initial_state()
    ixx, iyy, izz = params.INERTIA_KG_M2
    p, q, r = 0.3, -0.2, 0.1
    e = (0.1, -0.05, 0.02)
    edot = (0.2, 0.1, -0.3)
    x = [*e, p, q, r, *edot]
    ref_acc = (1.0, -2.0, 0.5)
    out = _tick(ctl, st, x, [0, 0, 0, 0, 0, 0, *ref_acc])
    lam, mu, a = (4.68, 4.68, 3.84), 0.25, 2.001
    f = ((iyy - izz) * q * r, (izz - ixx) * p * r, (ixx - iyy) * p * q)
    for i, inertia in enumerate((ixx, iyy, izz)):
        sigma = edot[i] + lam[i] * e[i]
        u_eq = inertia * (ref_acc[i] - lam[i] * edot[i]) - f[i]
        u_t = -mu * a * math.copysign(1.0, sigma)  # σ̇ = 0 on the first tick: σσ̇ <= 0
        assert out[i] == pytest.approx(u_eq + u_t, rel=1e-12)
        assert out[3 + i] == pytest.approx(sigma)
        assert out[6 + i] == a


def test_atsmc_uses_full_gain_when_sigma_grows():
    ctl = ATSMC(DT)
    st = ctl.initial_state()
    _tick(ctl, st, [0.01, 0, 0, 0, 0, 0, 0, 0, 0], np.zeros(9))
    out = _tick(ctl, st, [0.02, 0, 0, 0, 0, 0, 0, 0, 0], np.zeros(9))  # σ σ̇ > 0
    # ė = 0, so u_eq = 0 and the torque is the full twisting gain -α sign(σ), not -μα.
    assert out[0] == -out[6]
    assert out[6] > 2.0


def test_atsmc_adaptation_follows_eq_24_within_the_bounds():
    ctl = ATSMC(DT)
    st = ctl.initial_state()
    # At α = α_m, α grows at η.
    _tick(ctl, st, np.zeros(9), np.zeros(9))
    assert st[3] == pytest.approx(2.001 + DT * 0.01)
    # Above α_m and |σ|^ρ > ε: α grows at ω̄|σ|, capped at α_M.
    x = [0.5, 0, 0, 0, 0, 0, 0, 0, 0]  # σ = 4.68 * 0.5 = 2.34, |σ|^3 = 12.8 > 0.6
    _tick(ctl, st, x, np.zeros(9))
    assert st[3] == pytest.approx(min(2.12, 2.00101 + DT * 200 * 2.34))
    for _ in range(10):
        _tick(ctl, st, x, np.zeros(9))
    assert st[3] == 2.12
    # |σ|^ρ < ε: α decays at ω̄|σ| down to α_m, never below.
    x = [0.1, 0, 0, 0, 0, 0, 0, 0, 0]  # σ = 0.468, |σ|^3 = 0.10 < 0.6
    _tick(ctl, st, x, np.zeros(9))
    assert st[3] == pytest.approx(2.12 - DT * 200 * 0.468)
    for _ in range(100):
        _tick(ctl, st, x, np.zeros(9))
    # At the floor, Eq. 24's η branch and the decay branch alternate within one η step.
    assert 2.001 <= st[3] <= 2.001 + DT * 0.01 + 1e-15


def test_atsmc_wraps_the_yaw_error():
    ctl = ATSMC(DT)
    st = ctl.initial_state()
    out = _tick(
        ctl,
        st,
        [0, 0, math.radians(175.0), 0, 0, 0, 0, 0, 0],
        [0, 0, math.radians(-175.0), 0, 0, 0, 0, 0, 0],
    )
    assert out[5] == pytest.approx(3.84 * math.radians(-10.0))  # σ_yaw from a -10 deg error
    assert out[2] > 0  # so it turns the short way, towards +ψ


def test_alpha_without_cap_matches_the_kernel_below_the_cap():
    rng = np.random.default_rng(1)
    sigma = rng.uniform(-0.5, 0.5, size=(200, 3))  # |σ|^3 < ε: never reaches the cap
    ctl = ATSMC(DT)
    st = ctl.initial_state()
    alphas = []
    for s in sigma:
        st[6] = 0.0  # hold σ̇ = 0 so only the adaptation matters
        x = np.zeros(9)
        x[:3] = s / np.array([4.68, 4.68, 3.84])
        alphas.append(_tick(ctl, st, x, np.zeros(9))[6:9])
    np.testing.assert_allclose(alpha_without_cap(sigma, DT, ATSMCGains()), alphas, atol=1e-12)


# --- the comparison controllers -------------------------------------------------------------

HOVER = "duration_s = 1.0\n"
STEPS = (
    "duration_s = 4.0\n[reference]\nroll_deg = [[0.5, -10.0]]\npitch_deg = [[1.0, 10.0]]\n"
    "yaw_deg = [[2.0, 45.0]]\n"
)


@pytest.mark.parametrize("name", sorted(REGISTRY))
def test_every_controller_holds_hover(name):
    from solo_sim.scenario import with_overrides
    from solo_sim.sim import run

    from .conftest import scenario_from

    res = run(with_overrides(scenario_from(HOVER), controller=name))
    assert res.status == "ok"
    for a in ("roll", "pitch", "yaw"):
        assert np.abs(res.trace[a]).max() < 1e-9


@pytest.mark.parametrize("name", sorted(REGISTRY))
def test_every_controller_tracks_the_nominal_steps(name):
    from solo_sim.scenario import with_overrides
    from solo_sim.sim import run

    from .conftest import scenario_from

    res = run(with_overrides(scenario_from(STEPS), controller=name))
    assert res.status == "ok"
    final = [math.degrees(res.trace[a][-1]) for a in ("roll", "pitch", "yaw")]
    # Within 2.5 deg of -10, +10 and +45 deg after the steps (measured values: compare report).
    np.testing.assert_allclose(final, [-10.0, 10.0, 45.0], atol=2.5)


def _one_tick(cls, x, ref=None, state=None, gains=None):
    ref = np.zeros(9) if ref is None else ref
    ctl = cls(DT, gains=gains)
    st = ctl.initial_state() if state is None else state
    out = np.full(OUT_SIZE, np.nan)  # as the loop hands it over
    cls.kernel(np.asarray(x, float), np.asarray(ref, float), ctl.parameter_vector(), st, out)
    return out, st


def test_smc_is_equivalent_control_minus_k_sign_sigma():
    from solo_sim.controllers.smc import SMC, SMCGains

    out, _ = _one_tick(SMC, [0.1, 0, 0, 0, 0, 0, 0.3, 0, 0])
    assert out[0] == pytest.approx(params.INERTIA_KG_M2[0] * (-4.68 * 0.3) - 2.001)
    assert out[6] == 2.001
    out, _ = _one_tick(
        SMC, [0.01, 0, 0, 0, 0, 0, 0, 0, 0], gains=SMCGains(boundary_layer=(0.1, 0.1, 0.1))
    )
    assert out[0] == pytest.approx(-2.001 * 4.68 * 0.01 / 0.1)  # inside the layer: linear


def test_atsm_gain_grows_with_sigma():
    from solo_sim.controllers.atsm import ATSM, ATSMGains

    g = ATSMGains()
    small, _ = _one_tick(ATSM, [0.01, 0, 0, 0, 0, 0, 0, 0, 0])
    big, _ = _one_tick(ATSM, [0.5, 0, 0, 0, 0, 0, 0, 0, 0])
    assert small[6] == g.alpha_star[0]
    sigma = 4.68 * 0.5
    assert big[6] == pytest.approx(max(g.alpha_star[0], g.gamma[0] * sigma**3))
    assert big[0] == pytest.approx(-g.mu[0] * big[6])  # first tick: σ̇ = 0, so the μ branch


def test_aqcsm_is_the_quasi_continuous_law():
    from solo_sim.controllers.aqcsm import AQCSM, AQCSMGains

    g = AQCSMGains()
    _, st = _one_tick(AQCSM, [0.02, 0, 0, 0, 0, 0, 0, 0, 0])
    alpha = st[3]
    out, _ = _one_tick(AQCSM, [0.03, 0, 0, 0, 0, 0, 0, 0, 0], state=st)
    sigma, sigma_prev = 4.68 * 0.03, 4.68 * 0.02
    sd = (sigma - sigma_prev) / DT
    root = g.beta[0] * math.sqrt(sigma)
    assert out[0] == pytest.approx(-alpha * (sd + root) / (abs(sd) + root))
    # Zero σ and σ̇: no switching term, no 0/0.
    out, _ = _one_tick(AQCSM, np.zeros(9))
    assert out[0] == 0.0


def test_pid_gains_come_from_the_logs_parm_records():
    from solo_sim.controllers.pid import PID, PIDGains
    from solo_sim.validation.flightlog import default_log_path, read_params

    g = PID.default_gains()
    assert g == PIDGains.from_params(read_params(default_log_path()))
    assert g.stb_p == pytest.approx((9.5, 8.0, 7.0))
    assert g.rate_p == pytest.approx((0.1288, 0.168, 0.66))
    assert g.rate_i == pytest.approx((0.1288, 0.168, 0.066))
    assert g.rate_d == pytest.approx((0.0072, 0.008, 0.0))
    assert g.rate_imax == (3000.0, 3000.0, 1000.0)
    assert g.accel_max_cdeg_s2 == (72000.0, 72000.0, 12600.0)
    assert g.smoothing_gain == 8.0  # 2 + RC_FEEL_RP 60 / 10
    assert PID.native_rate_hz == 400


def test_pid_rate_loop_scaling_into_torque():
    from solo_sim.controllers.pid import CDS_PER_RAD_S, PID

    g = PID(DT).gains
    # Level, no reference change, rolling at -0.1 rad/s: only the roll rate loop acts.
    out, _st = _one_tick(PID, [0, 0, 0, -0.1, 0, 0, -0.1, 0, 0])
    err = 0.1 * CDS_PER_RAD_S
    expected = (g.rate_p[0] * err + g.rate_i[0] * err * DT) / 4500 * g.torque_full_scale_n_m[0]
    assert out[0] == pytest.approx(expected, rel=1e-9)
    assert out[1] == 0.0 and out[2] == 0.0
    assert np.isnan(out[3:]).all()  # no σ, no α, and the loop's own thrust
    assert g.torque_full_scale_n_m == pytest.approx((0.205 * 9.94, 0.205 * 9.94, 2 * 0.0164 * 9.94))


def test_pid_output_is_clamped_at_the_firmwares_roll_limit():
    from solo_sim.controllers.pid import PID

    # AC_ATTITUDE_RATE_RP_CONTROLLER_OUT_MAX = 5000 in the unit where 4500 is full scale.
    out, _ = _one_tick(PID, [0, 0, 0, -50.0, 0, 0, -50.0, 0, 0])
    assert out[0] == pytest.approx(5000 / 4500 * PID(1 / 400).gains.torque_full_scale_n_m[0])


def test_pid_runs_at_the_solos_400_hz(paper_scenarios):
    from solo_sim.scenario import with_overrides

    s = with_overrides(paper_scenarios["nominal"], controller="pid")
    assert (s.sim.control_rate_hz, s.sim.physics_rate_hz) == (400, 2000)


def test_pid_rate_mode_tracks_body_rate_targets_on_the_solo_plant(paper_scenarios):
    """rate_mode = 1 is the rate loop alone: body-rate targets in, the body rates follow them
    (sign and size), and the angle loop does not pull the attitude back."""
    from dataclasses import replace

    from solo_sim.controllers import controller_class
    from solo_sim.plant.wind import WindConfig
    from solo_sim.references import BodyRateReference
    from solo_sim.scenario import ControllerConfig, resolve_rates, with_overrides
    from solo_sim.sim import run

    t = np.array([0.0, 0.3, 0.301, 1.0])
    rates = np.radians([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [40.0, -25.0, 20.0], [40.0, -25.0, 20.0]])
    gains = replace(controller_class("pid").default_gains(), rate_mode=1.0)
    s = with_overrides(paper_scenarios["nominal"], plant="solo")
    # In still air, with no airspeed moment: the identified blade flapping (0.08 N m per m/s)
    # resists the sideways speed a 40 deg/s roll builds, a plant effect, not the rate loop's.
    s = replace(s, plant=replace(s.plant, flapping_n_m_s_m=0.0, wind=WindConfig()))
    s = replace(
        s,
        reference=BodyRateReference(t, rates),
        duration_s=1.0,
        controller=ControllerConfig("pid", gains),
        sim=resolve_rates(s.sim, "pid"),
    )
    tr = run(s).trace
    late = tr["t_s"] > 0.7
    for axis, want in zip(("p", "q", "r"), (40.0, -25.0, 20.0), strict=True):
        assert np.degrees(np.mean(tr[axis][late])) == pytest.approx(want, abs=4.0), axis
    # 0.4 s at +40 deg/s of roll rate: the roll angle kept going, not held at zero.
    assert np.degrees(tr["roll"][-1]) > 15.0
