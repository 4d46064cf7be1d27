"""Two episodes of ``solo_sim/SoloAttitude-v0``: random actions, then a PD law on the observation.

    python examples/gym_random_policy.py [--seed 0] [--plant paper|solo]

The observation is (attitude error e (3, rad), body rates p, q, r (rad/s), reference (3, rad),
previous action); a PD policy is τ = I (k_p e - k_d ω), normalised by the torque scale. Random
actions at full scale leave the ±90 deg envelope within a fraction of a second (termination);
the PD policy tracks the random steps for the whole 5 s episode (truncation).
"""

import argparse
import time

import gymnasium as gym
import numpy as np

import solo_sim.envs  # noqa: F401  registers solo_sim/SoloAttitude-v0
from solo_sim import params
from solo_sim.envs import DEFAULT_MAX_TORQUE_N_M, ENV_ID

INERTIA_KG_M2 = np.array(params.INERTIA_KG_M2)
KP_1_S2 = np.array([36.0, 36.0, 16.0])
KD_1_S = np.array([12.0, 12.0, 8.0])


def pd_policy(obs: np.ndarray) -> np.ndarray:
    torque_n_m = INERTIA_KG_M2 * (KP_1_S2 * obs[0:3] - KD_1_S * obs[3:6])
    return np.clip(torque_n_m / np.array(DEFAULT_MAX_TORQUE_N_M), -1.0, 1.0).astype(np.float32)


def episode(env: gym.Env, policy, seed: int) -> tuple[float, int, str, float]:
    obs, _ = env.reset(seed=seed)
    total, steps, start = 0.0, 0, time.perf_counter()
    while True:
        obs, reward, terminated, truncated, _ = env.step(policy(obs))
        total += reward
        steps += 1
        if terminated or truncated:
            end = "terminated (left the envelope)" if terminated else "truncated (time limit)"
            return total, steps, end, time.perf_counter() - start


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--plant", default="paper", choices=["paper", "solo"])
    args = ap.parse_args()
    env = gym.make(ENV_ID, plant=args.plant)
    env.action_space.seed(args.seed)
    for name, policy in (("random", lambda obs: env.action_space.sample()), ("PD", pd_policy)):
        total, steps, end, wall_s = episode(env, policy, args.seed)
        print(f"{name:>6} policy: return {total:10.2f} over {steps} steps, {end}; "
              f"{steps / wall_s:,.0f} steps/s")  # fmt: skip
    env.close()


if __name__ == "__main__":
    main()
