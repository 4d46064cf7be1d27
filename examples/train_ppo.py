"""Train a small PPO policy on ``solo_sim/SoloAttitude-v0``, then fly it as a controller.

    pip install 'solo-sim[rl]'        # stable-baselines3 (and torch)
    python examples/train_ppo.py [--timesteps 2000] [--plant paper|solo] [--save ppo.zip]
                                 [--control-rate-hz 1000]

The default budget is a smoke test (seconds), not a useful policy: at 1 kHz an episode is
thousands of steps and a step's effect is tiny, so learning needs millions of steps; a lower
control rate (``--control-rate-hz 100``: 10 ms steps, physics still at 1 kHz) shortens the
horizon tenfold. After training, the policy is wrapped by ``solo_sim.envs.policy_controller``
and flown on the paper's nominal scenario (at the same rates) through ``solo_sim.simulate``,
like any other controller; its metrics are printed. Without stable-baselines3 the script says
so and exits with status 0.
"""

import argparse
import sys

import gymnasium as gym
import numpy as np

import solo_sim
import solo_sim.envs
from solo_sim.api import scenario_text
from solo_sim.envs import ENV_ID, policy_controller
from solo_sim.resources import scenarios_dir


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--timesteps", type=int, default=2000, help="environment steps to train")
    ap.add_argument("--plant", default="paper", choices=["paper", "solo"])
    ap.add_argument("--episode-s", type=float, default=2.0, help="training episode length, s")
    ap.add_argument("--control-rate-hz", type=int, default=1000, help="one step per period")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--save", default=None, help="write the trained model here (.zip)")
    args = ap.parse_args()
    try:
        from stable_baselines3 import PPO
    except ImportError:
        print("stable-baselines3 is not installed (pip install 'solo-sim[rl]'); nothing to train.")
        return 0

    rates = {"sim": {"physics_rate_hz": 1000, "control_rate_hz": args.control_rate_hz}}
    env = gym.make(ENV_ID, plant=args.plant, episode_s=args.episode_s, scenario=rates)
    n_steps = max(64, min(2048, args.timesteps // 64 * 64))  # a multiple of the batch
    model = PPO("MlpPolicy", env, n_steps=n_steps, batch_size=64, gamma=0.995, seed=args.seed,
                verbose=0)  # fmt: skip
    model.learn(total_timesteps=args.timesteps)
    if args.save:
        model.save(args.save)

    def policy(obs: np.ndarray) -> np.ndarray:
        return model.predict(obs, deterministic=True)[0]

    # One training-style episode, then the nominal scenario flown as a controller.
    obs, _ = env.reset(seed=args.seed + 1)
    total, done = 0.0, False
    while not done:
        obs, reward, terminated, truncated, _ = env.step(policy(obs))
        total += reward
        done = terminated or truncated
    print(f"trained {args.timesteps} steps; evaluation episode return {total:.2f} "
          f"({'terminated' if terminated else 'truncated'})")  # fmt: skip
    nominal = scenario_text(scenarios_dir() / "nominal.toml")
    nominal["sim"].update(rates["sim"])
    controller = policy_controller(policy, plant=args.plant, scenario=nominal)
    result = solo_sim.simulate(nominal, controller=controller, plant=args.plant)
    print(f"nominal scenario flown by the policy: {result.status}"
          + (f" ({result.reason})" if result.reason else ""))  # fmt: skip
    for axis in ("roll", "pitch", "yaw"):
        m = result.metrics["axes"][axis]
        settling = m.get("settling_time_s")
        settled = "not settled" if settling is None else f"settles {settling:.2f} s after its step"
        print(f"  {axis:>5}: {settled}, IAE {m['iae_rad_s']:.3f} rad s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
