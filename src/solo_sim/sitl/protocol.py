"""ArduPilot's JSON physics backend on the wire (``libraries/SITL/SIM_JSON.cpp``).

ArduPilot to physics, UDP, little-endian, packed: ``uint16 magic, uint16 frame_rate,
uint32 frame_count, uint16 pwm[16]`` (magic 18458, 40 bytes), or with ``SERVO_32_ENABLE``
``pwm[32]`` (magic 29569, 72 bytes). PWM in µs, 1000 when disarmed.

Physics to ArduPilot (written by ``physics.write_reply``): one ASCII JSON record per packet,
``"\\n" + json + "\\n"``: SITL reads only the last complete newline-delimited record (without
the leading newline the first reply is dropped), and its parser is ``sscanf``-based, so the
separators are compact (``"gyro":[``; with a space after the colon it fails and SITL stalls).
"""

import struct
from typing import NamedTuple

MAGIC_16, MAGIC_32 = 18458, 29569
_HEAD = struct.Struct("<HHI")
SIZES = {MAGIC_16: _HEAD.size + 2 * 16, MAGIC_32: _HEAD.size + 2 * 32}


class ServoHeader(NamedTuple):
    frame_rate_hz: int
    frame_count: int
    channels: int  # 16 or 32: the PWMs (uint16 µs) follow the header


def parse_servos(data: bytes) -> ServoHeader | str:
    """The packet's header (checked against its length), or why it is not a servo packet (one
    line). The PWMs are read by the compiled frame (``physics.sitl_frame``)."""
    if len(data) < _HEAD.size:
        return f"{len(data)} bytes, shorter than a servo packet's header"
    magic, rate, count = _HEAD.unpack_from(data)
    size = SIZES.get(magic)
    if size is None:
        return f"magic {magic}, not {MAGIC_16} (16 channels) or {MAGIC_32} (32 channels)"
    if len(data) != size:
        return f"magic {magic} wants {size} bytes, got {len(data)}"
    if rate == 0:
        return "frame rate 0"
    return ServoHeader(rate, count, (size - _HEAD.size) // 2)


def servo_packet(frame_rate_hz: int, frame_count: int, pwm_us, channels: int = 16) -> bytes:
    """A servo packet as ArduPilot sends it (for tests and fakes of the ArduPilot side)."""
    magic = MAGIC_16 if channels == 16 else MAGIC_32
    pwm = list(pwm_us) + [0] * (channels - len(pwm_us))
    return _HEAD.pack(magic, frame_rate_hz, frame_count) + struct.pack(f"<{channels}H", *pwm)
