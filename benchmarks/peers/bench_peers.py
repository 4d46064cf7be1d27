"""solo-sim beside other quadrotor simulators, each in a fresh process of its own environment.

    python benchmarks/peers/bench_peers.py [--install] [--repeat 3]

``--install`` creates one virtual environment per peer under ``benchmarks/peers/.venvs`` (ignored
by git) and installs it from the package index; without it, peers already installed there are
measured and the others reported as not installed. Not part of CI.

Each simulator flies 5 s of hover-and-hold with its own controller, control and physics at
1 kHz. Only the simulation call is timed (imports, model building and a warm-up run excluded);
best and median of ``--repeat`` runs. Normalisation: simulated seconds per wall second, and
control ticks per wall second. The simulators do not do the same work per tick (RotorPy
integrates its rigid body with scipy's ``solve_ivp`` and models rotor dynamics; solo-sim steps
MuJoCo with its paper plant), so this compares what a user waits for, not equal physics.
Results go to ``benchmarks/peers/results_peers.md``.
"""

import argparse
import json
import statistics
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
VENVS = HERE / ".venvs"
DURATION_S, RATE_HZ = 5.0, 1000

# Each child prints a JSON list of wall times (s) of DURATION_S simulated seconds.
SOLO_SIM = """
import json, os, sys, time
os.environ["MUJOCO_GL"] = "disable"
from solo_sim.resources import resolve_file
from solo_sim.scenario import load_scenario, with_overrides
from solo_sim.sim import run
scn = with_overrides(load_scenario(resolve_file("nominal")), duration_s=float(sys.argv[1]))
run(scn)
times = []
for _ in range(int(sys.argv[2])):
    t = time.perf_counter(); run(scn); times.append(time.perf_counter() - t)
print(json.dumps(times))
"""

ROTORPY = """
import json, sys, time
import numpy as np
from rotorpy.controllers.quadrotor_control import SE3Control
from rotorpy.environments import Environment
from rotorpy.trajectories.hover_traj import HoverTraj
from rotorpy.vehicles.crazyflie_params import quad_params
from rotorpy.vehicles.multirotor import Multirotor
def once():
    env = Environment(vehicle=Multirotor(quad_params), controller=SE3Control(quad_params),
                      trajectory=HoverTraj(), sim_rate=int(sys.argv[3]))
    t = time.perf_counter()
    env.run(t_final=float(sys.argv[1]), use_mocap=False, terminate=False, plot=False,
            animate_bool=False, verbose=False)
    return time.perf_counter() - t
once()
print(json.dumps([once() for _ in range(int(sys.argv[2]))]))
"""

GYM_PYBULLET_DRONES = """
import json, sys, time
import numpy as np
from gym_pybullet_drones.control.DSLPIDControl import DSLPIDControl
from gym_pybullet_drones.envs.CtrlAviary import CtrlAviary
from gym_pybullet_drones.utils.enums import DroneModel
def once():
    env = CtrlAviary(drone_model=DroneModel.CF2X, pyb_freq=int(sys.argv[3]),
                     ctrl_freq=int(sys.argv[3]), gui=False)
    ctrl = DSLPIDControl(drone_model=DroneModel.CF2X)
    obs, _ = env.reset()
    target = obs[0][0:3].copy()
    steps = int(float(sys.argv[1]) * int(sys.argv[3]))
    t = time.perf_counter()
    for _ in range(steps):
        action, _, _ = ctrl.computeControlFromState(control_timestep=env.CTRL_TIMESTEP,
                                                    state=obs[0], target_pos=target)
        obs, *_ = env.step(action.reshape(1, 4))
    dt = time.perf_counter() - t
    env.close()
    return dt
once()
print(json.dumps([once() for _ in range(int(sys.argv[2]))]))
"""

# (environment, pip requirement, child script, control and physics rate in Hz) per table row;
# RotorPy also at its default rate, where its per-step cost matters ten times less.
PEERS = {
    "RotorPy": ("RotorPy", "rotorpy", ROTORPY, RATE_HZ),
    "RotorPy at 100 Hz (its default)": ("RotorPy", "rotorpy", ROTORPY, 100),
    # Not on PyPI: pip installs it from its GitHub repository.
    "gym-pybullet-drones": ("gym-pybullet-drones",
                            "gym-pybullet-drones @ git+https://github.com/utiasDSL/gym-pybullet-drones",
                            GYM_PYBULLET_DRONES, RATE_HZ),
}  # fmt: skip


def _python(name: str) -> Path:
    return VENVS / name / "bin" / "python"


def install(name: str, requirement: str) -> str | None:
    """None when installed, else why not (one line)."""
    if not _python(name).exists():
        subprocess.run([sys.executable, "-m", "venv", str(VENVS / name)], check=True)
    r = subprocess.run([str(_python(name)), "-m", "pip", "install", "-q", requirement],
                       capture_output=True, text=True)  # fmt: skip
    if r.returncode == 0:
        return None
    errors = [ln for ln in r.stderr.splitlines() if ln.startswith("ERROR")]
    return (errors or [f"pip exit status {r.returncode}"])[-1]


def measure(python: str, script: str, repeat: int, rate_hz: int) -> list[float] | str:
    r = subprocess.run([python, "-c", script, str(DURATION_S), str(repeat), str(rate_hz)],
                       capture_output=True, text=True, timeout=3600)  # fmt: skip
    if r.returncode != 0:
        return (r.stderr.strip().splitlines() or [f"exit status {r.returncode}"])[-1]
    return json.loads(r.stdout.strip().splitlines()[-1])


def row(name: str, times: list[float] | str, rate_hz: int) -> str:
    if isinstance(times, str):
        return f"| {name} | not measured: {times} | | |"
    best, median = min(times), statistics.median(times)
    ticks = DURATION_S * rate_hz
    return (f"| {name} | {DURATION_S / best:.1f}x (median {DURATION_S / median:.1f}x) | "
            f"{ticks / best:,.0f} (median {ticks / median:,.0f}) | "
            f"{best * 1e3:.0f} ms |")  # fmt: skip


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--install", action="store_true", help="install the peers first")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    solo = measure(sys.executable, SOLO_SIM, args.repeat, RATE_HZ)
    results = {"solo-sim (paper plant, ATSMC)": (solo, RATE_HZ)}
    installed: dict[str, str | None] = {}
    for name, (env, requirement, script, rate_hz) in PEERS.items():
        if env not in installed:
            installed[env] = install(env, requirement) if args.install else None
            if installed[env] is None and not _python(env).exists():
                installed[env] = "not installed (run with --install)"
        why = installed[env]
        times = why if why is not None else measure(str(_python(env)), script, args.repeat,
                                                    rate_hz)  # fmt: skip
        results[name] = (times, rate_hz)
    lines = [
        "# solo-sim beside other simulators",
        "",
        f"`python benchmarks/peers/bench_peers.py` (this machine: see results_speed.md): "
        f"{DURATION_S:g} s of hover, control and physics at {RATE_HZ} Hz unless the row says "
        f"otherwise, each simulator's own controller, best (and median) of {args.repeat} runs, "
        "start-up excluded.",
        "",
        "| simulator | simulated s per wall s | control ticks per wall s | 5 s takes |",
        "|---|---|---|---|",
        *(row(n, t, hz) for n, (t, hz) in results.items()),
        "",
        "Normalisation: simulated seconds per wall second, and control ticks per wall second, of "
        "each simulator's own hover with its own controller (RotorPy integrates its rigid body "
        "with scipy's solve_ivp and models rotor dynamics; gym-pybullet-drones steps PyBullet; "
        "solo-sim steps MuJoCo with its paper plant and compiled ATSMC): what a user waits for, "
        "not equal physics. Each simulator runs in a fresh process of its own environment.",
        "",
    ]
    text = "\n".join(lines)
    print(text)
    (HERE / "results_peers.md").write_text(text, encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
