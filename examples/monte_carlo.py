"""A Monte-Carlo batch: the disturbance scenario with random torque noise, many seeds, one plot.

python examples/monte_carlo.py [--vehicles N] [--duration S] [--out FILE.png]
"""

import argparse
import dataclasses
import math

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import solo_sim

ap = argparse.ArgumentParser()
ap.add_argument("--vehicles", type=int, default=32)
ap.add_argument("--duration", type=float, default=3.0)
ap.add_argument("--out", default="monte_carlo.png")
args = ap.parse_args()

scn = solo_sim.load("disturbance")
noisy = dataclasses.replace(scn.disturbance, std_n_m=(0.2, 0.2, 0.2))
scn = dataclasses.replace(scn, duration_s=args.duration, disturbance=noisy)
batch = solo_sim.run_batch(scn, seeds=list(range(args.vehicles)))  # on every usable core

fig, ax = plt.subplots(figsize=(6, 3.5))
for tr in batch.traces:
    ax.plot(tr["t_s"], np.degrees(tr["roll"]), color="tab:blue", alpha=0.2, lw=0.8)
ax.plot(tr["t_s"], np.degrees(tr["roll_ref"]), "k--", lw=1, label="reference")
ax.set(xlabel="t (s)", ylabel="roll (deg)", title=f"{args.vehicles} seeds, 0.2 N m noise")
ax.legend()
fig.tight_layout()
fig.savefig(args.out, dpi=120)
final = [math.degrees(tr["roll"][-1]) for tr in batch.traces]
print(f"{batch.status.count('ok')}/{len(batch.status)} ok; final roll {np.mean(final):+.2f} "
      f"± {np.std(final):.2f} deg; figure {args.out}")  # fmt: skip
