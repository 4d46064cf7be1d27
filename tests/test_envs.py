"""The gymnasium environments (``solo_sim.envs``): API, seeding, timing, actions, reward, the
vectorised form, policies flown as controllers, and rendering.

Every environment step is one tick of the compiled loop; the strongest checks here replay an
environment episode through ``solo_sim.simulate`` with the policy wrapped as a controller and
require the same rows, bit for bit.
"""

import math
import os
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import solo_sim
import solo_sim.envs as envs
from solo_sim import params
from solo_sim.errors import ActionError, InputError
from solo_sim.mixer import thrusts_from_wrench
from solo_sim.trace import INDEX

from .conftest import REPO

INERTIA = np.array(params.INERTIA_KG_M2)
KP, KD = np.array([36.0, 36.0, 16.0]), np.array([12.0, 12.0, 8.0])
MAX_TORQUE = np.array(envs.DEFAULT_MAX_TORQUE_N_M)


def pd_policy(obs):
    """A PD law on the observation: τ = I (k_p e - k_d ω), normalised."""
    return np.clip(INERTIA * (KP * obs[0:3] - KD * obs[3:6]) / MAX_TORQUE, -1.0, 1.0)


def pd_rotor_policy(obs):
    """The same PD, allocated to the paper's "+" rotors at hover thrust."""
    tau = INERTIA * (KP * obs[0:3] - KD * obs[3:6])
    f = thrusts_from_wrench(*tau, params.MASS_KG * params.GRAVITY_M_S2, params.ARM_LENGTH_M,
                            params.YAW_COEFFICIENT_M)  # fmt: skip
    return np.array(f) / params.ROTOR_MAX_THRUST_N


def rollout(env, policy, seed, steps=None):
    obs, _ = env.reset(seed=seed)
    out = [obs]
    rewards, end = [], (False, False)
    for _ in range(steps or 10**9):
        obs, r, terminated, truncated, _ = env.step(policy(obs))
        out.append(obs)
        rewards.append(r)
        end = (terminated, truncated)
        if terminated or truncated:
            break
    return np.array(out), np.array(rewards), end


# --- API ----------------------------------------------------------------------------------------


def test_registered_with_spaces_of_the_documented_shapes():
    env = gym.make(envs.ENV_ID)
    assert env.observation_space.shape == (12,) and env.observation_space.dtype == np.float32
    assert env.action_space.shape == (3,)
    assert np.all(env.action_space.low == -1.0) and np.all(env.action_space.high == 1.0)
    rotors = gym.make(envs.ENV_ID, action_mode="rotors")
    assert rotors.observation_space.shape == (13,) and rotors.action_space.shape == (4,)
    assert np.all(rotors.action_space.low == 0.0) and np.all(rotors.action_space.high == 1.0)
    obs, info = env.reset(seed=0)
    assert obs.dtype == np.float32 and env.observation_space.contains(obs)
    assert info["t_s"] == 0.0


@pytest.mark.parametrize("kwargs", [{}, {"action_mode": "rotors"}, {"plant": "solo"},
                                    {"plant": "solo", "action_mode": "rotors"}])  # fmt: skip
def test_passes_gymnasiums_env_checker(kwargs):
    # Rendering needs an OpenGL backend chosen before MuJoCo's import: checked in a subprocess.
    check_env(gym.make(envs.ENV_ID, **kwargs).unwrapped, skip_render_check=True)


def test_default_torque_scale_is_the_rotor_limits():
    arm, f, c = params.ARM_LENGTH_M, params.ROTOR_MAX_THRUST_N, params.YAW_COEFFICIENT_M
    assert envs.DEFAULT_MAX_TORQUE_N_M == pytest.approx((arm * f, arm * f, 2 * c * f))
    assert envs.DEFAULT_MAX_TORQUE_N_M == pytest.approx((2.0377, 2.0377, 0.32603), rel=1e-4)


@pytest.mark.parametrize("kwargs", [{"action_mode": "thrust"}, {"reference": "sine"},
                                    {"episode_s": 0.0005}, {"max_torque_n_m": (1.0, 0.0, 1.0)},
                                    {"max_step_deg": (95.0, 0.0, 0.0)}, {"no_such_option": 1},
                                    {"plant": "mars"}])  # fmt: skip
def test_bad_options_are_input_errors(kwargs):
    with pytest.raises(InputError, match=r"^SoloAttitude: "):
        envs.SoloAttitudeEnv(**kwargs)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [({"plant": "mars"}, "SoloAttitude: plant: must be one of paper, solo; got 'mars'"),
     ({"max_torque_n_m": 2.0}, "SoloAttitude: max_torque_n_m: expected 3 finite numbers >= 0, "
                               "got 2.0"),
     ({"error_weights": ("a", 1, 1)}, "SoloAttitude: error_weights: expected 3 finite numbers "
                                      ">= 0, got ('a', 1, 1)")],
)  # fmt: skip
def test_bad_option_types_name_the_option(kwargs, message):
    with pytest.raises(InputError) as e:
        envs.SoloAttitudeEnv(**kwargs)
    assert str(e.value) == message


TORQUE_BOX = "Box(-1.0, 1.0, (3,), float32)"


@pytest.mark.parametrize(
    ("action", "got"),
    [("abc", "'abc'"),
     (["a", "b", "c"], "['a', 'b', 'c']"),
     ([[1.0, 2.0], [3.0]], "[[1.0, 2.0], [3.0]]"),
     (np.array([1j, 0, 0]), "array([0.+1.j, 0.+0.j, 0.+0.j])"),
     (None, "None"),
     ([0.0, 0.0], "shape (2,): [0.0, 0.0]"),
     (np.zeros((1, 3)), "shape (1, 3): [[0.0, 0.0, 0.0]]")],
)  # fmt: skip
def test_an_action_that_is_not_numbers_of_the_spaces_shape_names_the_space(action, got):
    env = envs.SoloAttitudeEnv(episode_s=0.003)
    env.reset(seed=0)
    with pytest.raises(ActionError) as e:
        env.step(action)
    expected = f"SoloAttitude: action: expected numbers of shape (3,) in {TORQUE_BOX}, got {got}"
    assert str(e.value) == expected
    assert isinstance(e.value, ValueError) and isinstance(e.value, InputError)
    env.step(np.float32([0.1, 0.0, 0.0]))  # the episode goes on
    env.step([1, 0, 0])  # integers are numbers


def test_bad_actions_raise_and_stepping_past_the_end_is_refused():
    env = envs.SoloAttitudeEnv(episode_s=0.003)
    env.reset(seed=0)
    with pytest.raises(ActionError) as e:
        env.step([np.nan, 0.0, 0.0])
    assert (
        str(e.value)
        == f"SoloAttitude: action: must be finite, in {TORQUE_BOX}; got [nan, 0.0, 0.0]"
    )
    for _ in range(3):
        *_, truncated, _ = env.step([0.0, 0.0, 0.0])
    assert truncated
    with pytest.raises(RuntimeError, match="reset"):
        env.step([0.0, 0.0, 0.0])


# --- seeding, references, episode end -----------------------------------------------------------


@pytest.mark.parametrize("plant", ["paper", "solo"])
def test_same_seed_same_episode_bit_for_bit(plant):
    env = envs.SoloAttitudeEnv(plant=plant, episode_s=0.4)
    actions = np.random.default_rng(7).uniform(-0.05, 0.05, (400, 3))
    it = iter(actions)
    a, ra, _ = rollout(env, lambda obs: next(it), seed=11)
    ref_a = env.scenario.reference
    it = iter(actions)
    b, rb, _ = rollout(env, lambda obs: next(it), seed=11)
    assert np.array_equal(a, b) and np.array_equal(ra, rb)
    assert env.scenario.reference == ref_a
    env.reset(seed=12)
    assert env.scenario.reference != ref_a
    # A second environment, made afresh, flies the same episode too.
    it = iter(actions)
    c, _, _ = rollout(envs.SoloAttitudeEnv(plant=plant, episode_s=0.4), lambda o: next(it), 11)
    assert np.array_equal(a, c)


def test_random_references_are_steps_within_the_stated_limits():
    env = envs.SoloAttitudeEnv()
    limits = np.radians([20.0, 20.0, 45.0])
    for seed in range(20):
        env.reset(seed=seed)
        steps = env.scenario.reference.steps
        assert len(steps) == 6
        for s in steps:
            i = ("roll", "pitch", "yaw").index(s.axis)
            assert abs(s.value_rad) <= limits[i] and 0.0 < s.time_s < 5.0


def test_truncated_after_episode_s_of_control_ticks():
    env = envs.SoloAttitudeEnv(episode_s=0.05)
    _, rewards, (terminated, truncated) = rollout(env, pd_policy, seed=0)
    assert len(rewards) == 50 and truncated and not terminated
    assert len(env.trace()) == 51  # tick 0 (reset) and one tick per step
    assert env.trace()["t_s"][-1] == pytest.approx(0.05)


def test_terminated_when_roll_leaves_the_envelope_with_the_crash_penalty():
    env = envs.SoloAttitudeEnv()
    env.reset(seed=0)
    for _ in range(1000):
        _, reward, terminated, truncated, info = env.step([1.0, 0.0, 0.0])
        if terminated:
            break
    assert terminated and not truncated
    assert abs(env.trace()["roll"][-1]) > math.pi / 2
    assert "90 deg" in info["reason"]
    assert reward < -env.task.cfg.crash_penalty


# --- observation, actions, reward, timing -------------------------------------------------------


def test_observation_is_error_rates_reference_and_the_action_in_effect():
    env = envs.SoloAttitudeEnv(scenario="nominal", reference="scenario")
    obs, _ = env.reset(seed=0)
    assert np.array_equal(obs, np.zeros(12, np.float32))
    a = np.array([0.01, -0.02, 0.03])
    for _ in range(600):  # past the roll step to -10 deg at 0.5 s
        obs, *_ = env.step(a)
    row = env.trace().data[-1]
    att = row[[INDEX["roll"], INDEX["pitch"], INDEX["yaw"]]]
    ref = row[[INDEX["roll_ref"], INDEX["pitch_ref"], INDEX["yaw_ref"]]]
    assert ref[0] == pytest.approx(math.radians(-10.0))
    np.testing.assert_allclose(obs[0:3], ref - att, rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(obs[3:6], row[[INDEX["p"], INDEX["q"], INDEX["r"]]], rtol=1e-6)
    np.testing.assert_allclose(obs[6:9], ref, rtol=1e-6)
    np.testing.assert_allclose(obs[9:12], a, rtol=1e-6)
    # A positive roll torque rolls right side down (FRD): roll and p grow, the error falls.
    assert obs[3] > 0 and att[0] > 0 and obs[0] < ref[0]


def test_yaw_error_is_wrapped():
    scn = {"initial": {"yaw_deg": -170.0}, "reference": {"yaw_deg": [[0.0, 170.0]]}}
    env = envs.SoloAttitudeEnv(scenario=scn, reference="scenario")
    obs, _ = env.reset(seed=0)
    assert obs[2] == pytest.approx(math.radians(-20.0), abs=1e-6)  # not +340 deg


def test_action_acts_one_tick_after_the_observation_it_answers():
    env = envs.SoloAttitudeEnv()
    env.reset(seed=0)
    obs1, *_ = env.step([0.5, 0.0, 0.0])
    obs2, *_ = env.step([0.0, 0.0, 0.0])
    assert obs1[3] == 0.0  # sensed at the start of the tick in which the action acts
    assert obs2[3] > 0.0  # the roll torque has acted for one control period
    tau = env.trace()["tau_roll"]
    assert tau[0] == 0.0 and tau[1] == pytest.approx(0.5 * MAX_TORQUE[0]) and tau[2] == 0.0


def test_torque_actions_are_scaled_and_clipped():
    env = envs.SoloAttitudeEnv(max_torque_n_m=(1.0, 2.0, 0.5))
    env.reset(seed=0)
    env.step([0.5, -3.0, 2.0])
    row = env.trace().data[-1]
    taus = row[[INDEX["tau_roll"], INDEX["tau_pitch"], INDEX["tau_yaw"]]]
    np.testing.assert_array_equal(taus, [0.5, -2.0, 0.5])
    hover = params.MASS_KG * params.GRAVITY_M_S2  # the loop's thrust law, level attitude
    assert row[INDEX["thrust"]] == pytest.approx(hover)


def test_rotor_actions_are_thrust_fractions_delivered_through_the_mixer():
    env = envs.SoloAttitudeEnv(action_mode="rotors")
    obs, _ = env.reset(seed=0)
    hover = params.MASS_KG * params.GRAVITY_M_S2 / (4 * params.ROTOR_MAX_THRUST_N)
    np.testing.assert_allclose(obs[9:13], hover, rtol=1e-6)  # the neutral action: hover
    a = np.array([0.3, 0.4, 0.5, 0.2])
    env.step(a)
    row = env.trace().data[-1]
    rotors = row[[INDEX[f"rotor_thrust{k}"] for k in range(1, 5)]]
    np.testing.assert_allclose(rotors, a * params.ROTOR_MAX_THRUST_N, rtol=1e-12)
    assert row[INDEX["thrust"]] == pytest.approx(a.sum() * params.ROTOR_MAX_THRUST_N)


def test_reward_is_the_stated_formula():
    env = envs.SoloAttitudeEnv()
    obs, _ = env.reset(seed=3)
    prev = np.zeros(3)
    rng = np.random.default_rng(0)
    for _ in range(800):
        a = rng.uniform(-0.02, 0.02, 3)
        obs, reward, *_ = env.step(a)
        e = obs[0:3].astype(np.float64)
        expected = -(e[0] ** 2 + e[1] ** 2 + 0.5 * e[2] ** 2) - 0.01 * np.sum((a - prev) ** 2)
        assert reward == pytest.approx(expected, rel=1e-5, abs=1e-9)
        prev = a


# --- vectorised ---------------------------------------------------------------------------------


@pytest.mark.parametrize("threads", [1, 2])
def test_vector_env_is_the_single_env_per_vehicle(threads):
    n, seed = 3, 20
    vec = envs.make_vec(n, threads=threads, plant="solo", episode_s=0.2)
    singles = [envs.SoloAttitudeEnv(plant="solo", episode_s=0.2) for _ in range(n)]
    obs = vec.reset(seed=seed)[0]
    for i, env in enumerate(singles):
        assert np.array_equal(obs[i], env.reset(seed=seed + i)[0])
    rng = np.random.default_rng(1)
    for _ in range(200):
        actions = rng.uniform(-0.05, 0.05, (n, 3))
        obs, rewards, terminated, truncated, _ = vec.step(actions)
        for i, env in enumerate(singles):
            o, r, te, tr, _ = env.step(actions[i])
            assert np.array_equal(obs[i], o) and rewards[i] == r
            assert (terminated[i], truncated[i]) == (te, tr)
    assert truncated.all()
    vec.close()


def test_vector_env_names_the_space_and_the_vehicle_of_a_bad_action():
    vec = envs.make_vec(3, threads=1, episode_s=0.005)
    vec.reset(seed=0)
    box = "Box(-1.0, 1.0, (3, 3), float32)"
    for actions, message in [
        ("abc", f"expected numbers of shape (3, 3) in {box}, got 'abc'"),
        (np.zeros((3, 2)), f"expected numbers of shape (3, 3) in {box}, got shape (3, 2): "
                           "[[0.0, 0.0], [0.0, 0.0], [0.0, 0.0]]"),
        ([[0, 0, 0], [0, np.inf, 0], [0, 0, 0]], f"must be finite, in {box}; vehicle 1 got "
                                                 "[0.0, inf, 0.0]"),
    ]:  # fmt: skip
        with pytest.raises(ActionError) as e:
            vec.step(actions)
        assert str(e.value) == f"SoloAttitudeVec: actions: {message}"
    vec.close()


def test_vector_env_defaults_to_every_usable_core_and_threads_lowers_it():
    cores = len(os.sched_getaffinity(0))
    for n, threads, expected in [(64, None, min(cores, 64)), (1, None, 1), (64, 1, 1)]:
        vec = envs.make_vec(n, threads=threads, episode_s=0.005)
        assert vec.threads == expected
        vec.close()
    assert gym.make_vec(envs.ENV_ID, num_envs=8, vectorization_mode="vector_entry_point",
                        episode_s=0.005).unwrapped.threads == min(cores, 8)  # fmt: skip
    with pytest.raises(InputError) as e:
        envs.make_vec(2, threads=0)
    assert str(e.value) == ("SoloAttitudeVec: threads: expected an integer >= 1, got 0")


def test_vector_env_autoresets_on_the_next_step():
    vec = envs.make_vec(2, episode_s=0.005)
    vec.reset(seed=0)
    references = [ep.scenario.reference for ep in vec._episodes]
    for _ in range(5):
        *_, truncated, _ = vec.step(np.zeros((2, 3)))
    assert truncated.all()
    obs, rewards, terminated, truncated, _ = vec.step(np.ones((2, 3)))  # ignored: a reset
    assert np.array_equal(rewards, [0.0, 0.0]) and not terminated.any() and not truncated.any()
    assert vec.metadata["autoreset_mode"] == gym.vector.AutoresetMode.NEXT_STEP
    assert np.all(obs[:, 9:12] == 0.0)  # the neutral action again
    # A new episode, drawn from each vehicle's own stream.
    assert all(ep.scenario.reference != r for ep, r in zip(vec._episodes, references, strict=True))


def test_gymnasium_make_vec_uses_the_compiled_vector_env():
    vec = gym.make_vec(envs.ENV_ID, num_envs=4, vectorization_mode="vector_entry_point")
    assert isinstance(vec.unwrapped, envs.SoloAttitudeVec)
    obs, _ = vec.reset(seed=1)
    assert obs.shape == (4, 12) and vec.observation_space.contains(obs)
    obs, rewards, *_ = vec.step(vec.action_space.sample() * 0.0)
    assert rewards.shape == (4,)


# --- a policy is a controller -------------------------------------------------------------------


def test_a_pd_policy_flies_the_nominal_scenario_as_a_controller():
    result = solo_sim.simulate("nominal", controller=envs.policy_controller(pd_policy))
    assert result.status == "ok"
    final = np.degrees([result["roll"][-1], result["pitch"][-1], result["yaw"][-1]])
    np.testing.assert_allclose(final, [-10.0, 10.0, 45.0], atol=0.1)
    last_s = result.t >= 4.0
    for axis in ("roll", "pitch", "yaw"):
        error = result[f"{axis}_ref"][last_s] - result[axis][last_s]
        assert np.abs(error).max() < math.radians(0.2), axis
        assert result.metrics["axes"][axis]["settling_time_s"] < 3.5


def test_compare_flies_a_policy_by_its_registered_name(tmp_path):
    from solo_sim.api import controller_name
    from solo_sim.paper.compare import run_study
    from solo_sim.resources import scenarios_dir

    name = controller_name(envs.policy_controller(pd_policy))  # in-process: compare runs here
    study = run_study([scenarios_dir() / "nominal.toml"], [name], tmp_path, duration_s=0.5,
                      progress=lambda line: None)  # fmt: skip
    assert study.runs[("nominal", name)].result.status == "ok"


@pytest.mark.parametrize(("kwargs", "policy"), [
    ({}, pd_policy),
    ({"plant": "solo"}, pd_policy),
    ({"action_mode": "rotors"}, pd_rotor_policy),
])  # fmt: skip
def test_an_episode_replayed_through_simulate_is_the_same_rows(kwargs, policy):
    env = envs.SoloAttitudeEnv(episode_s=1.0, **kwargs)
    _, _, (terminated, truncated) = rollout(env, policy, seed=5)
    assert truncated and not terminated
    controller = envs.policy_controller(policy, **kwargs)
    result = solo_sim.simulate(env.scenario, controller=controller)
    assert result.status == "ok"
    a, b = env.trace().data, result.output.result.trace.data
    assert a.shape == b.shape
    assert np.array_equal(a, b, equal_nan=True)


# --- rendering ------------------------------------------------------------------------------------

_RENDER_SCRIPT = """
import sys
from solo_sim.render import RenderUnavailable, select_gl_backend
try:
    select_gl_backend(notice=lambda line: None)  # before anything imports mujoco
except RenderUnavailable as exc:
    print("NO_GL", exc)
    sys.exit(0)
import gymnasium as gym
import numpy as np
from gymnasium.utils.env_checker import check_env
import solo_sim.envs as envs
check_env(gym.make(envs.ENV_ID, render_mode="rgb_array", render_size=(160, 120)).unwrapped)
env = gym.make(envs.ENV_ID, render_mode="rgb_array", render_size=(160, 120))
env.reset(seed=0)
first = env.render()
for _ in range(300):
    env.step(np.array([0.05, 0.0, 0.0], np.float32))
last = env.render()
np.save(sys.argv[1], np.stack([first, last]))
"""


def test_rgb_array_frames(tmp_path):
    env = dict(os.environ)
    env.pop("MUJOCO_GL", None)  # the child chooses its own backend
    out = tmp_path / "frames.npy"
    proc = subprocess.run([sys.executable, "-c", _RENDER_SCRIPT, str(out)], capture_output=True,
                          text=True, env=env, timeout=180, cwd=REPO)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    if proc.stdout.startswith("NO_GL"):
        pytest.skip(f"no offscreen OpenGL backend: {proc.stdout.strip()}")
    frames = np.load(out)
    assert frames.shape == (2, 120, 160, 3) and frames.dtype == np.uint8
    assert frames[0].std() > 10.0  # not blank
    assert np.abs(frames[0].astype(float) - frames[1]).mean() > 1.0  # the vehicle rolled


# --- examples -------------------------------------------------------------------------------------


def test_example_scripts_run():
    for script, args in (("gym_random_policy.py", []), ("train_ppo.py", ["--timesteps", "64"])):
        proc = subprocess.run([sys.executable, str(REPO / "examples" / script), *args],
                              capture_output=True, text=True, timeout=300, cwd=REPO)  # fmt: skip
        assert proc.returncode == 0, proc.stderr
        assert "return" in proc.stdout.lower() or "not installed" in proc.stdout


def test_a_crash_costs_the_penalty_and_a_nan_state_is_held_inside_the_observation_space():
    from solo_sim.envs.kernels import crash_reward

    low, high = np.full(3, -2.0, np.float32), np.full(3, 2.0, np.float32)
    obs = np.array([0.5, -1.5, 1.0], np.float32)
    assert crash_reward(obs, -3.0, 100.0, low, high) == -103.0
    assert obs.tolist() == [0.5, -1.5, 1.0]  # a finite state is left as it is
    obs = np.array([np.nan, np.inf, -7.0], np.float32)
    assert crash_reward(obs, -3.0, 100.0, low, high) == -100.0
    assert obs.tolist() == [0.0, 2.0, -2.0]
    obs = np.array([0.5, 3.0, 1.0], np.float32)  # a NaN reward alone counts as a NaN state
    assert crash_reward(obs, np.nan, 100.0, low, high) == -100.0
    assert obs.tolist() == [0.5, 2.0, 1.0]
