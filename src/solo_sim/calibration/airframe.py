"""What a flight log cannot give a calibration: the airframe's mass, arm and inertia, and its
rotors' inertia and hover speed.

``calibrate`` takes them from ``--mass``, ``--arm``, ``--inertia``, ``--rotor-inertia`` and
``--hover-rotor-speed`` and writes each with its source into the calibration's [meta]. Left out,
each is the 3DR Solo's (Table 1 of the paper; the rotors': the solo preset's assumed values,
``plant.config.SOLO_ASSUMED``, with their derivations). The rotors' two set the spin-up reaction
on yaw, which the 4.x rate fit models (``rate_response4x.spin_up_lead_s``).
An inertia not given for an airframe whose mass or arm is is assumed to be the Solo's scaled by
mass x arm² (the same shape at another size: I ∝ m l²), and said so. The yaw coefficient c (the
rotors' drag torque per thrust) stays the Solo's: a log cannot tell it from the yaw mode's thrust
slope, which absorbs it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from ..errors import InputError
from ..params import ARM_LENGTH_M, INERTIA_KG_M2, MASS_KG, YAW_COEFFICIENT_M
from ..plant.config import SOLO_ASSUMED

TABLE_1 = "Table 1 of the paper (the 3DR Solo)"
YAW_SOURCE = "the Solo's propellers (params.py: UIUC APC 10x4.7 SF static data)"
SCALED = "assumed: Table 1's inertia scaled by mass x arm² (the Solo's shape at this size)"
MASS_RANGE_KG = (0.05, 50.0)  # a quadrotor ArduCopter flies, from a micro to a heavy lifter
ARM_RANGE_M = (0.03, 2.0)
# A 2 in micro's rotor (about 1e-8 kg m²) to a 30 in heavy lifter's (about 1e-2).
ROTOR_INERTIA_RANGE_KG_M2 = (1e-9, 1e-2)
HOVER_ROTOR_SPEED_RANGE_RAD_S = (50.0, 5000.0)  # 500 to 48000 rpm
ROTOR_KEYS = ("rotor_inertia_kg_m2", "hover_rotor_speed_rad_s")
SOLO_ROTOR_SOURCE = {k: f"the Solo's, {SOLO_ASSUMED[k][1]}" for k in ROTOR_KEYS}
META_KEYS = ("mass_kg", "arm_m", "inertia_kg_m2", "yaw_coefficient_m", *ROTOR_KEYS)


@dataclass(frozen=True)
class Airframe:
    """Mass (kg), arm length (m, centre to rotor), principal inertia (kg m², FRD about the centre
    of mass), yaw coefficient (m), one rotor's inertia about its shaft (kg m²) and speed at hover
    (rad/s), and where each came from."""

    mass_kg: float = MASS_KG
    arm_m: float = ARM_LENGTH_M
    inertia_kg_m2: tuple[float, float, float] = INERTIA_KG_M2
    yaw_coefficient_m: float = YAW_COEFFICIENT_M
    rotor_inertia_kg_m2: float = SOLO_ASSUMED["rotor_inertia_kg_m2"][0]
    hover_rotor_speed_rad_s: float = SOLO_ASSUMED["hover_rotor_speed_rad_s"][0]
    sources: dict[str, str] = field(
        default_factory=lambda: (
            dict.fromkeys(("mass_kg", "arm_m", "inertia_kg_m2"), TABLE_1)
            | {"yaw_coefficient_m": YAW_SOURCE}
            | SOLO_ROTOR_SOURCE
        )
    )

    @property
    def is_solo(self) -> bool:
        return self.sources == Airframe().sources

    def meta(self) -> dict[str, object]:
        """The calibration's [meta] keys: each number and its source."""
        out: dict[str, object] = {}
        for key in META_KEYS:
            value = getattr(self, key)
            out[key] = list(value) if isinstance(value, tuple) else value
            out[f"{key}_source"] = self.sources[key]
        return out


def airframe(mass_kg: float | None, arm_m: float | None, inertia: str | None,
             rotor_inertia_kg_m2: float | None = None,
             hover_rotor_speed_rad_s: float | None = None) -> Airframe:  # fmt: skip
    """The airframe of ``--mass``, ``--arm``, ``--inertia IXX,IYY,IZZ``, ``--rotor-inertia`` and
    ``--hover-rotor-speed`` (None: not given); one line naming the option for a value no
    quadrotor has."""
    sources = dict(Airframe().sources)
    rotor = {}
    for key, option, value, bounds, unit in (
        ("rotor_inertia_kg_m2", "--rotor-inertia", rotor_inertia_kg_m2,
         ROTOR_INERTIA_RANGE_KG_M2, "kg m^2"),
        ("hover_rotor_speed_rad_s", "--hover-rotor-speed", hover_rotor_speed_rad_s,
         HOVER_ROTOR_SPEED_RANGE_RAD_S, "rad/s"),
    ):  # fmt: skip
        if value is not None:
            rotor[key] = _within(option, value, bounds, unit)
            sources[key] = option
    mass, arm = MASS_KG, ARM_LENGTH_M
    if mass_kg is not None:
        mass = _within("--mass", mass_kg, MASS_RANGE_KG, "kg")
        sources["mass_kg"] = "--mass"
    if arm_m is not None:
        arm = _within("--arm", arm_m, ARM_RANGE_M, "m")
        sources["arm_m"] = "--arm"
    if inertia is not None:
        moments = _inertia(inertia)
        sources["inertia_kg_m2"] = "--inertia"
    elif mass_kg is not None or arm_m is not None:
        k = (mass / MASS_KG) * (arm / ARM_LENGTH_M) ** 2
        moments = tuple(k * i for i in INERTIA_KG_M2)
        sources["inertia_kg_m2"] = SCALED
    else:
        moments = INERTIA_KG_M2
    return Airframe(mass, arm, moments, YAW_COEFFICIENT_M, sources=sources, **rotor)


def _within(option: str, value: float, bounds: tuple[float, float], unit: str) -> float:
    lo, hi = bounds
    if not (math.isfinite(value) and lo <= value <= hi):
        raise InputError(f"{option}: must be between {lo:g} and {hi:g} {unit}, got {value:g}")
    return float(value)


def _inertia(text: str) -> tuple[float, float, float]:
    try:
        moments = tuple(float(x) for x in text.split(","))
    except ValueError:
        raise InputError(f"--inertia: expected IXX,IYY,IZZ in kg m^2, got {text!r}") from None
    if len(moments) != 3 or not all(math.isfinite(x) and x > 0 for x in moments):
        raise InputError(f"--inertia: expected three positive numbers IXX,IYY,IZZ in kg m^2, "
                         f"got {text!r}")  # fmt: skip
    a, b, c = sorted(moments)
    if a + b < c:
        raise InputError(f"--inertia: {text} breaks the triangle inequality (the two smaller "
                         "principal moments must sum to at least the largest): no body has "
                         "it")  # fmt: skip
    return moments  # type: ignore[return-value]
