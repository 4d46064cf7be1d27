"""Gymnasium environments on solo-sim's compiled loop: attitude tracking for reinforcement learning.

``import solo_sim.envs`` registers ``solo_sim/SoloAttitude-v0``::

    import gymnasium as gym
    import solo_sim.envs

    env = gym.make("solo_sim/SoloAttitude-v0")                    # paper plant, torque actions
    env = gym.make("solo_sim/SoloAttitude-v0", plant="solo", action_mode="rotors")
    obs, info = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())

    vec = solo_sim.envs.make_vec(64)                                # 64 vehicles, one call a step
    ctl = solo_sim.envs.policy_controller(policy)                   # policy(obs) -> action
    solo_sim.simulate("nominal", controller=ctl)                    # flown as any controller

**Task.** Track step references of roll, pitch and yaw: each episode draws ``steps_per_axis``
(2) steps per axis at uniform random times within the episode, uniform within ±20 deg (roll,
pitch) and ±45 deg (yaw), from hover; ``reference="scenario"`` flies the base scenario's own
reference instead. The plant is ``plant="paper"`` (the default) or ``"solo"`` (X frame,
firmware mixer, motors, IMU, estimator, wind), or ``vehicle="my_quad/"``: a vehicle file's (or a
``solo-sim calibrate`` folder's) body and plant. ``reset(seed=s)`` makes the episode (its
reference and every random stream of the plant) from ``s`` alone, so the same seed and the same
actions give the same observations, bit for bit.

**Step.** One control period (1 ms: the scenario's 1 kHz control rate), one tick of the very
same compiled loop every solo-sim controller flies in: the action's wrench is written into a
compiled action controller (``injected.py``), then ``Prepared.loop(j, j + 1)`` senses,
estimates, runs that controller, allocates and steps the physics. Nothing is reimplemented.
The episode is truncated after ``episode_s`` (5 s) x the control rate steps and terminated when
|roll| or |pitch| exceeds 90 deg (the loop's envelope status).

**Actions.** ``action_mode="torque"``: Box(-1, 1, (3,)), τ = a ⊙ ``max_torque_n_m`` (N m, FRD);
the default is what the rotor limits allow, from ``solo_sim.params``: l F_max = 0.205 x 9.94 =
2.04 N m on roll and pitch, 2 c F_max = 2 x 0.0164 x 9.94 = 0.326 N m on yaw; the loop adds
its thrust m g / (cos φ cos θ). ``action_mode="rotors"``: Box(0, 1, (4,)), rotor thrust
F_i = a_i F_max (N, the model's rotor order, F_max the plant's rotor limit), delivered through
the loop's total-thrust slot and the torques those thrusts make on the plant's frame.

**Observation** (Box float32, 12 values; 13 with rotor actions), in order:

====  =================================================================================
0-2   attitude error e = ref - att, roll, pitch, yaw (rad), wrapped into [-π, π)
3-5   body rates p, q, r (rad/s, FRD), clipped to ±100 rad/s
6-8   reference φd, θd, ψd (rad)
9-    the action in effect when the observation was sensed (normalised, as given)
====  =================================================================================

The attitude and rates are what the controller sees: the truth on the paper plant, the
estimator's angles and the IMU's rates (the ``est_*`` columns) on the solo plant. The
observation that ``step(a)`` returns was sensed at the start of the tick in which ``a`` acts:
an action shows in the next observation (one control period from sensing to actuation).

**Reward** per step: ``-(e_roll² + e_pitch² + 0.5 e_yaw²) - 0.01 |a - a_prev|²`` (e in rad,
a normalised; the weights are ``error_weights`` and ``action_rate_penalty``), and
``-crash_penalty`` (100) more on the step that terminates.

**Rendering.** ``render_mode="rgb_array"``: ``render()`` gives the latest pose as an (H, W, 3)
uint8 frame (``render_size``, default 320 x 240) from the project's offscreen renderer. Set
``MUJOCO_GL=egl`` (or ``osmesa``) before ``mujoco`` is imported.

**Vectorised.** ``make_vec(n, threads=None, **kwargs)`` (also ``gymnasium.make_vec(ENV_ID, n)``):
one MjData and ``Prepared`` run per vehicle, all stepped by one compiled call that runs the same
loop per vehicle, split over one thread per core the process may use (``threads=k`` for fewer);
next-step autoreset.

**Policies as controllers.** ``policy_controller(policy, **env_kwargs)`` is a plain-Python
controller callback: it builds the same observation from ``state`` and ``ref`` and keeps the
environment's one-tick timing, so an episode replayed with ``solo_sim.simulate(env.scenario,
controller=ctl)`` gives the environment's rows bit for bit. ``solo_sim.api.controller_name(ctl)``
names it for ``solo_sim.paper.compare.compare`` (in this process).
"""

try:
    import gymnasium
except ImportError:  # an optional extra: say which, not a bare ModuleNotFoundError
    raise ImportError(
        "solo_sim.envs needs gymnasium: pip install 'solo-sim[gym]' (or pip install gymnasium)"
    ) from None

from .attitude import SoloAttitudeEnv
from .injected import CONTROLLER_NAME, ActionController
from .kernels import RATE_LIMIT_RAD_S
from .policy import PolicyController, policy_controller
from .task import DEFAULT_MAX_TORQUE_N_M, TaskConfig
from .vector import SoloAttitudeVec, make_vec

ENV_ID = "solo_sim/SoloAttitude-v0"

if ENV_ID not in gymnasium.registry:
    gymnasium.register(
        id=ENV_ID,
        entry_point="solo_sim.envs.attitude:SoloAttitudeEnv",
        vector_entry_point="solo_sim.envs.vector:SoloAttitudeVec",
    )

__all__ = [
    "CONTROLLER_NAME",
    "DEFAULT_MAX_TORQUE_N_M",
    "ENV_ID",
    "RATE_LIMIT_RAD_S",
    "ActionController",
    "PolicyController",
    "SoloAttitudeEnv",
    "SoloAttitudeVec",
    "TaskConfig",
    "make_vec",
    "policy_controller",
]
