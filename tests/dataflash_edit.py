"""Real DataFlash logs edited for tests: the same bytes less some record types, or with one
message's text changed (what a log of another vehicle, or one missing a record, would be)."""

from pathlib import Path

HEAD = b"\xa3\x95"
FMT_TYPE, FMT_LENGTH = 0x80, 89  # the FMT record describes itself: type 128, 89 bytes


def _records(data: bytes):
    """(start, end, name) of every record, from the FMT records' lengths and names."""
    lengths, names = {FMT_TYPE: FMT_LENGTH}, {FMT_TYPE: "FMT"}
    pos = 0
    while pos + 3 <= len(data):
        if data[pos : pos + 2] != HEAD or data[pos + 2] not in lengths:
            pos += 1  # a torn or unknown record: resynchronise, as the reader does
            continue
        rtype = data[pos + 2]
        end = pos + lengths[rtype]
        if rtype == FMT_TYPE:
            described = data[pos + 3]
            lengths[described] = data[pos + 4]
            names[described] = data[pos + 5 : pos + 9].rstrip(b"\x00").decode()
        yield pos, end, names[rtype]
        pos = end


def without(src: Path, dst: Path, drop: set[str]) -> Path:
    """``src`` with every record of the types named in ``drop`` left out (their FMT kept)."""
    data = src.read_bytes()
    dst.write_bytes(b"".join(data[a:b] for a, b, name in _records(data) if name not in drop))
    return dst


def replaced(src: Path, dst: Path, old: bytes, new: bytes) -> Path:
    """``src`` with the bytes ``old`` (in a fixed-width text field) replaced by ``new``, padded
    with NUL to the same length."""
    assert len(new) <= len(old)
    data = src.read_bytes()
    assert old in data
    dst.write_bytes(data.replace(old, new.ljust(len(old), b"\x00")))
    return dst
