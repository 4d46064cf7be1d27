"""A vehicle description: a quad's own numbers in a small TOML file, applied to any scenario.

    name = "quad-plus"
    arducopter_params = "quad_plus.parm"   # optional: for SITL, from this file's folder

    [vehicle]                  # the MuJoCo body (vehicle.py edits the model with MjSpec)
    mass_kg = 1.2
    arm_length_m = 0.25

    [plant]                    # the plant's table, as in a scenario
    preset = "solo"
    frame = "plus"
    inertia_kg_m2 = [0.012, 0.012, 0.022]
    motor_time_constant_s = 0.04
    ref_thrust_n = 8.0
    thrust_expo = 0.65

The ``[plant]`` table replaces the scenario's, the ``[vehicle]`` keys the scenario's (what the
file does not set, a scenario's payload and ΔI, the scenario keeps); both are read by the same
code as a scenario's (``scenario.vehicle_from_table``, ``plant.config.plant_from_table``), so a
bad value is one line naming this file and the key (``FILE: plant.thrust_expo: ...``, exit 2), an
unphysical body is refused before MuJoCo sees it (``vehicle.check_physical``), and an unknown key
is an error.
"""

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .errors import InputError, checked_path, load_toml, read_input_text
from .plant.config import PlantConfig, check_plant_rates, plant_from_table
from .scenario import Scenario, _Table, vehicle_from_table
from .vehicle import VehicleConfig

_TOP_KEYS = ("name", "description", "arducopter_params", "vehicle", "plant")


@dataclass(frozen=True)
class VehicleFile:
    """A vehicle description as read: its tables, and the ArduCopter parameter file it names."""

    path: Path
    name: str
    description: str
    vehicle: dict
    plant: dict
    arducopter_params: Path | None  # absolute; None: the file names none


def load_vehicle(path: str | Path, option: str = "--vehicle") -> VehicleFile:
    """Read ``path``: a clear one-line error for a missing file, bad TOML or an unknown key
    (the tables' own keys are checked when a scenario takes them: ``with_vehicle``); ``option``
    names what gave the path in the missing file's line."""
    p = Path(path)
    text = read_input_text(p, "vehicle", where=f"{option}: {p}")
    top = _Table(load_toml(text, str(p)), str(p), "")
    name = top.string("name", p.stem)
    description = top.string("description", "")
    params = top.string("arducopter_params", "")
    tables = {}
    for key in ("vehicle", "plant"):
        raw = top.raw(key, {})
        if not isinstance(raw, dict):
            top._fail(key, "expected a table")
        tables[key] = raw
    top.finish()
    params_path = None
    if params:
        params_path = (p.parent / params).resolve()
        if not params_path.is_file():
            top._fail("arducopter_params", f"no such file {params_path} (relative to {p.parent})")
    return VehicleFile(p, name, description, tables["vehicle"], tables["plant"], params_path)


def with_vehicle(scn: Scenario, vf: VehicleFile) -> Scenario:
    """``scn`` flown by the described vehicle: its ``[plant]`` replaced by the file's, its
    ``[vehicle]`` keys by the file's (the payload and ΔI kept unless the file sets them), every
    value checked and named as ``FILE: table.key`` (apply a scenario's
    ``--plant`` override before this: it rereads the scenario's own ``[plant]``)."""
    vehicle, plant = vehicle_and_plant(vf, scn.vehicle)
    check_plant_rates(plant, scn.sim.physics_rate_hz, str(vf.path))
    return dataclasses.replace(scn, vehicle=vehicle, plant=plant, vehicle_name=vf.name)


def vehicle_and_plant(
    vf: VehicleFile, base: VehicleConfig | None = None
) -> tuple[VehicleConfig, PlantConfig]:
    """The file's body and plant as a scenario takes them, each value checked and named as
    ``FILE: table.key``; what its ``[vehicle]`` does not set is ``base``'s (a scenario's
    payload and ΔI; None: the defaults)."""
    where = str(vf.path)
    vehicle = vehicle_from_table(_Table(vf.vehicle, where, "vehicle."), base)
    return vehicle, plant_from_table(_Table(vf.plant, where, "plant."))


def vehicle_path(given: str | Path) -> Path:
    """``--vehicle``'s file: the path itself, or ``vehicle.toml`` in a folder (a folder that
    ``solo-sim calibrate`` wrote)."""
    p = Path(given).expanduser()
    return p / "vehicle.toml" if p.is_dir() else p


# How open_vehicle's messages name the vehicle and the plant: the command line's flags, or the
# arguments as the Python API spells them.
VEHICLE_FLAGS = {"vehicle": "--vehicle", "plant": "--plant"}
VEHICLE_NAMES = {"vehicle": "vehicle", "plant": "plant"}


def open_vehicle(
    given: Any, plant: Any = None, names: Mapping[str, str] = VEHICLE_FLAGS, where: str = ""
) -> VehicleFile:
    """The vehicle file a command or an API call was given (a vehicle.toml, or a folder that
    ``solo-sim calibrate`` wrote: ``vehicle_path``), refused beside a plant preset (``plant``
    not None: one plant flies). ``names`` and ``where`` (a prefix such as ``SoloAttitude: ``)
    name the arguments in each one-line error."""
    if plant is not None:
        raise InputError(f"{where}{names['vehicle']}: it replaces the plant; give "
                         f"{names['vehicle']} or {names['plant']}, not both")  # fmt: skip
    path = checked_path(given, f"{where}{names['vehicle']}")
    return load_vehicle(vehicle_path(path), f"{where}{names['vehicle']}")
