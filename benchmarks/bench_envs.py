"""Speed of the gymnasium environments (``solo_sim.envs``): env steps/s, one vehicle and many.

    python benchmarks/bench_envs.py [--quick]

Prints each figure against its target (>= 20,000 steps/s for one vehicle, >= 100,000
vehicle-steps/s vectorised with 64 vehicles) and a breakdown of where a step's time goes, and
writes benchmarks/results_envs.md. ``--quick`` (a CI smoke check) measures once on small sizes,
asserts nothing about the times and writes no file.

Steps use a constant zero action, so what is timed is the environment, not a policy, and no
episode ends early; the cost of a reset (a new episode's ``prepare``) is reported on its own.
"""

import argparse
import os
import platform
import statistics
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "disable")

import gymnasium as gym
import mujoco
import numpy as np

import solo_sim.envs as envs
from solo_sim.envs import vector
from solo_sim.sim import prepare

ROOT = Path(__file__).resolve().parent.parent
SINGLE_TARGET = 20_000
VEC_TARGET = 100_000
SCALING_TARGET = 1.8  # issue 12: 2 threads against 1, on 2 cores


def median_rate(fn, items: int, repeat: int, setup=None) -> float:
    """Items per second of ``fn`` (which does ``items`` items), the median of ``repeat`` runs,
    each after an untimed ``setup``: this machine's speed drifts by tens of percent over
    seconds."""
    rates = []
    for _ in range(repeat):
        if setup is not None:
            setup()
        t = time.perf_counter()
        fn()
        rates.append(items / (time.perf_counter() - t))
    return statistics.median(rates)


def single_rate(env, steps: int, repeat: int) -> float:
    zero = np.zeros(env.action_space.shape, np.float32)

    def go() -> None:
        env.reset(seed=0)
        for _ in range(steps):
            _, _, terminated, truncated, _ = env.step(zero)
            if terminated or truncated:  # uncontrolled on the solo plant: it tips over
                env.reset()

    go()  # compile
    # Resets are in the timed part: one per ``steps`` steps, as in training with full episodes.
    return median_rate(go, steps, repeat)


def vec_rates(n: int, steps: int, repeat: int, **kwargs) -> tuple[float, float, float]:
    """(1 thread, 2 threads, the median ratio of neighbouring runs) in vehicle-steps/s, the two
    timed in turn: this machine's speed drifts by tens of percent over seconds."""
    vecs = [envs.make_vec(n, threads=k, **kwargs) for k in (1, 2)]
    zero = np.zeros(vecs[0].action_space.shape)
    rates: list[list[float]] = [[], []]
    for v in vecs:  # compile, and a first pass
        v.reset(seed=0)
        for _ in range(steps):
            v.step(zero)
    for _ in range(repeat):
        for k, v in enumerate(vecs):
            # Resets are not timed: 64 of them (83 ms) would be a sixth of 1000 steps, not the
            # 1/5000 of full episodes.
            v.reset(seed=0)
            t = time.perf_counter()
            for _ in range(steps):
                v.step(zero)
            rates[k].append(n * steps / (time.perf_counter() - t))
    for v in vecs:
        v.close()
    ratio = statistics.median(b / a for a, b in zip(*rates, strict=True))
    return statistics.median(rates[0]), statistics.median(rates[1]), ratio


def breakdown_us(steps: int, repeat: int) -> dict[str, float]:
    """µs per step of the pieces of one environment step, paper plant."""
    env = envs.SoloAttitudeEnv()
    env.reset(seed=0)
    task, ep = env.task, env._episode
    model = task.vehicle.model
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("hover").id)
    bare = 1e6 / median_rate(lambda: mujoco.mj_step(model, data, nstep=steps), steps, repeat)
    flag = np.zeros(1)
    held = {}

    def setup() -> None:  # prepare is timed on its own (the reset line)
        held["run"] = prepare(ep.scenario, ep.data)

    def one_call() -> None:  # all ticks of an episode in one Prepared.loop call
        held["run"].loop(0, steps, flag)

    def per_tick() -> None:  # the same ticks, one Prepared.loop call each
        run = held["run"]
        for j in range(steps):
            run.loop(j, j + 1, flag, per_tick=True)

    tick_one_call = 1e6 / median_rate(one_call, steps, repeat, setup)
    tick_per_call = 1e6 / median_rate(per_tick, steps, repeat, setup)
    step = 1e6 / single_rate(env, steps, repeat)
    reset_ms = 1e3 / median_rate(lambda: env.reset(seed=1), 1, repeat * 20)
    return {
        "bare": bare,
        "tick_one_call": tick_one_call,
        "tick_per_call": tick_per_call,
        "step": step,
        "reset_ms": reset_ms,
    }


def vec_breakdown_us(n: int, steps: int, repeat: int) -> tuple[float, float]:
    """(µs per vehicle-step of the compiled ``step_vehicles`` call alone, of ``vec.step``)."""
    vec = envs.make_vec(n, threads=1)  # the caller's thread alone, as kernel_only runs
    task = vec.task
    zero = np.zeros((n, task.n_act))
    flag = np.zeros(1)

    def kernel_only() -> None:
        for _ in range(steps):
            vector.step_vehicles(vec._items, zero, 0, n, flag, *vec._rest)

    def full() -> None:
        for _ in range(steps):
            vec.step(zero)

    def setup() -> None:
        vec.reset(seed=0)

    setup()
    kernel_only()
    k = 1e6 / median_rate(kernel_only, n * steps, repeat, setup)
    f = 1e6 / median_rate(full, n * steps, repeat, setup)
    return k, f


def verdict(value: float, target: float) -> str:
    return "met" if value >= target else "missed"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="smoke check: small sizes, no targets")
    quick = ap.parse_args().quick
    repeat, steps, n_vec, vec_steps = (1, 200, 8, 50) if quick else (7, 4000, 64, 1000)
    n_big, big_steps = (16, 20) if quick else (256, 250)

    single = single_rate(envs.SoloAttitudeEnv(), steps, repeat)
    wrapped = single_rate(gym.make(envs.ENV_ID), steps, repeat)
    solo = single_rate(envs.SoloAttitudeEnv(plant="solo"), steps, repeat)
    v1, v2, v_ratio = vec_rates(n_vec, vec_steps, repeat)
    big1, big2, big_ratio = vec_rates(n_big, big_steps, max(1, repeat // 2))
    vs1, vs2, vs_ratio = vec_rates(n_vec, vec_steps, repeat, plant="solo")
    b = breakdown_us(steps, repeat)
    k_us, f_us = vec_breakdown_us(n_vec, vec_steps, repeat)

    rows = [
        ("one vehicle, `SoloAttitudeEnv` (unwrapped)", f"{single:,.0f} steps/s",
         f">= {SINGLE_TARGET:,}", verdict(single, SINGLE_TARGET)),
        ("one vehicle, `gym.make` (checker + order wrappers)", f"{wrapped:,.0f} steps/s",
         "", ""),
        ("one vehicle, solo plant (unwrapped)", f"{solo:,.0f} steps/s", "", ""),
        (f"{n_vec} vehicles, `make_vec`, 1 thread", f"{v1:,.0f} vehicle-steps/s",
         f">= {VEC_TARGET:,}", verdict(v1, VEC_TARGET)),
        (f"{n_vec} vehicles, `make_vec`, 2 threads", f"{v2:,.0f} vehicle-steps/s",
         f">= {VEC_TARGET:,}", verdict(v2, VEC_TARGET)),
        (f"{n_vec} vehicles, 2 threads / 1 thread (timed in turn)", f"{v_ratio:.2f}x",
         f">= {SCALING_TARGET}x", verdict(v_ratio, SCALING_TARGET)),
        (f"{n_big} vehicles, `make_vec`, 1 thread", f"{big1:,.0f} vehicle-steps/s", "", ""),
        (f"{n_big} vehicles, `make_vec`, 2 threads", f"{big2:,.0f} vehicle-steps/s = "
         f"{big_ratio:.2f}x 1 thread", "", ""),
        (f"{n_vec} vehicles, solo plant, 1 thread", f"{vs1:,.0f} vehicle-steps/s", "", ""),
        (f"{n_vec} vehicles, solo plant, 2 threads", f"{vs2:,.0f} vehicle-steps/s = "
         f"{vs_ratio:.2f}x 1 thread", "", ""),
    ]  # fmt: skip
    where = [
        ("bare `mj_step` (C, nstep)", f"{b['bare']:.2f} µs"),
        ("loop tick incl. physics, all ticks in one `Prepared.loop` call",
         f"{b['tick_one_call']:.2f} µs"),
        ("loop tick, one `Prepared.loop(j, j + 1, per_tick=True)` call per tick (numba "
         "dispatch of 22 arguments from Python)", f"{b['tick_per_call']:.2f} µs"),
        ("environment step (the above + action, observation, reward, MuJoCo warning capture)",
         f"{b['step']:.2f} µs"),
        ("environment reset (`prepare` of a 5 s episode + tick 0)", f"{b['reset_ms']:.2f} ms"),
        (f"vectorised, compiled `step_vehicles` only, per vehicle ({n_vec} vehicles)",
         f"{k_us:.2f} µs"),
        ("vectorised, `vec.step` per vehicle (+ Python: checks, flags, copies)", f"{f_us:.2f} µs"),
    ]  # fmt: skip
    head = (
        f"`python benchmarks/bench_envs.py{' --quick' if quick else ''}` on {platform.machine()},"
        f" {os.cpu_count()} cores, Python {platform.python_version()}, MuJoCo "
        f"{mujoco.__version__}; paper plant and torque actions unless named; a constant zero "
        f"action (on the solo plant the uncontrolled vehicle tips over after 3 to 5 s and is "
        f"reset); medians of {repeat} runs of {steps} steps (one vehicle, its reset included) or "
        f"{vec_steps} steps ({n_vec} vehicles, resets not timed)."
    )
    lines = ["# Environment speed", "", head, "",
             "| measurement | result | target | |", "|---|---|---|---|"]  # fmt: skip
    lines += [f"| {a} | {r} | {t} | {v} |" for a, r, t, v in rows]
    lines += ["", "Where a step's time goes (one vehicle unless named):", "",
              "| piece | time |", "|---|---|"]  # fmt: skip
    lines += [f"| {a} | {r} |" for a, r in where]
    lines += [
        "",
        "A step of one vehicle is the loop's tick (physics and the plant's stages, as in a whole "
        "run) plus the cost of entering the compiled loop from Python once per tick and of the "
        "environment's own bookkeeping. Vectorised, the Python entry is paid once per step for "
        "all vehicles; what remains above the loop's tick is that every vehicle's MjData, rows and "
        "references are visited in turn (cache misses), not one vehicle's for thousands of ticks. "
        "With threads, the caller and the workers each step a share of the vehicles; the "
        "workers wait for the next step spinning in compiled code, and sleep only after about "
        "0.5 ms without one (`envs/crew.py`). Waking a sleeping thread per step, as a thread pool "
        "does, cost tens to hundreds of µs on this virtual machine, and two threads measured "
        "0.64x to 1.38x one. What still runs on the caller alone (argument checks, MuJoCo's "
        "warning handler, copies of the results, resets) and the machine's own 2-core scaling "
        "(1.48x to 1.99x, results_speed.md) bound the ratio; the machine's speed itself drifts "
        "by up to 2x between runs (compare the bare mj_step line with results_speed.md).",
    ]
    text = "\n".join(lines) + "\n"
    print(text)
    if not quick:
        (ROOT / "benchmarks" / "results_envs.md").write_text(text, encoding="utf-8")


if __name__ == "__main__":
    main()
