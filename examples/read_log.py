"""Read a solo-sim MCAP log into pandas: one DataFrame per channel, indexed by time.

python examples/read_log.py LOG.mcap

Needs pandas, the optional extra ``pandas``: ``pip install -e '.[pandas]'``.
"""

import sys

import pandas as pd
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory


def channels(path: str) -> dict[str, pd.DataFrame]:
    rows: dict[str, list[dict]] = {}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, channel, message, proto in reader.iter_decoded_messages(
            topics=["/solo/state", "/solo/control", "/solo/imu", "/solo/estimate", "/solo/wind"]
        ):
            row = {"t_s": message.log_time / 1e9}
            for field in proto.DESCRIPTOR.fields:  # every field: proto3 omits zeros on the wire
                if field.name == "timestamp":
                    continue
                value = getattr(proto, field.name)
                if not isinstance(value, float):  # the repeated rotor fields
                    row.update({f"{field.name}{i + 1}": v for i, v in enumerate(value)})
                else:
                    row[field.name] = value
            rows.setdefault(channel.topic, []).append(row)
    return {topic: pd.DataFrame(r).set_index("t_s") for topic, r in rows.items()}


if __name__ == "__main__":
    for topic, df in channels(sys.argv[1]).items():
        print(f"{topic}: {len(df)} messages, fields {', '.join(df.columns)}")
