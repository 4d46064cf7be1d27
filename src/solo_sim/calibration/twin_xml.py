"""The twin's MJCF, ``vehicle.xml``: the model solo-sim flies for a calibrate folder's vehicle.

It is built by the simulator's own path, not drawn anew: the bundled ``nominal`` scenario flown
by the folder's ``vehicle.toml`` (as ``solo-sim sitl --vehicle`` flies it), its body from
``scenario_vehicle_config`` and ``vehicle.vehicle_spec`` (the scene's ``models/scene.xml`` with
the twin's mass, inertia, frame and arm put in with ``mujoco.MjSpec``), written with
``MjSpec.to_xml``. So ``mujoco.MjModel.from_xml_path`` gives one self-contained scene (floor,
light, tracking camera, the free body ``base_link``, four thrust actuators ``thrust1..4`` in N)
with the twin's numbers, usable without solo-sim.

Two changes from the model solo-sim compiles, both for a bare MuJoCo user. Each rotor's thrust
is clamped to [0, F_ref] N, F_ref (``rotor_ref_thrust_n``) being the most one rotor gives, at
the firmware's top PWM on a full battery: solo-sim leaves the actuators unclamped because its
firmware mixer limits the PWM (``sim.closed_loop.scenario_vehicle``). The ``hover`` keyframe's
thrusts are the twin's m g / 4, not the model file's Table 1 ones (solo-sim starts every run
from that keyframe, so its model keeps them: its outputs do not move). MuJoCo's XML writer keeps
6 significant digits of each number.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from ..resources import resolve_file
from ..scenario import load_scenario
from ..sim import scenario_vehicle_config
from ..vehicle import composite_inertial, vehicle_spec
from ..vehicle_file import load_vehicle, with_vehicle

TWIN_SCENARIO = "nominal"  # the bundled scenario whose sim rate the model is built for


def vehicle_xml(vehicle_toml: Path, log_name: str) -> str:
    """The MJCF text of the twin that ``vehicle_toml`` describes (made from ``log_name``)."""
    vf = load_vehicle(vehicle_toml)
    scn = with_vehicle(load_scenario(resolve_file(TWIN_SCENARIO)), vf)
    cfg = dataclasses.replace(scenario_vehicle_config(scn),
                              rotor_max_thrust_n=scn.plant.motors.ref_thrust_n)  # fmt: skip
    spec = vehicle_spec(cfg, "rotor", 1.0 / scn.sim.physics_rate_hz, str(vehicle_toml),
                        scn.plant.rotor_layout)  # fmt: skip
    g_m_s2 = -float(spec.option.gravity[2])
    spec.key("hover").ctrl = [composite_inertial(cfg)[0] * g_m_s2 / 4.0] * len(spec.actuators)
    spec.modelname = f"{vf.name} (solo-sim twin)"
    spec.comment = (
        f"The twin of the vehicle that flew {log_name}: solo-sim calibrate's output, written by "
        "MuJoCo from\n  the model solo-sim flies (calibration/twin_xml.py). Every number's "
        "source is in README.md.\n  Do not edit by hand: rerun solo-sim calibrate."
    )
    return spec.to_xml()
