"""Rewrites a keepsight recording with the Python `mcap` package (another MCAP reader and
writer than keepsight's: https://pypi.org/project/mcap/, pinned in requirements.txt), for
the defensive-reading tests of `keepsight replay` (tests/replay_hostile.rs).

usage: mcap_foreign.py SOURCE.mcap VARIANT OUT.mcap

VARIANT:
  copy           every metadata record, attachment, schema, channel and message as read
  renamed        the copy with every channel's topic under `/renamed/`
  metadata-only  the metadata records and attachments only: no schema, channel or message
  bad-header     the copy with frame 5's header (`camera/frame`) saying half the frame's
                 height: it disagrees with the size of its image
  bad-config     the copy with the recorded config's controller.lambda_omega_per_s = -1.0

The source is read with CRC validation in file order (not log-time order), so the copy keeps
each frame header right before its image, as keepsight writes them.
"""

import json
import re
import sys

from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

VARIANTS = ("copy", "renamed", "metadata-only", "bad-header", "bad-config")


def read(path):
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        metadata = [(m.name, dict(m.metadata)) for m in reader.iter_metadata()]
        attachments = list(reader.iter_attachments())
        messages = list(reader.iter_messages(log_time_order=False))
    return metadata, attachments, messages


def changed_metadata(variant, name, data):
    if variant == "bad-config" and name == "keepsight.config":
        toml, n = re.subn(
            r"(?m)^lambda_omega_per_s = .*$", "lambda_omega_per_s = -1.0", data["toml"]
        )
        if n != 1:
            sys.exit("mcap_foreign.py: no controller.lambda_omega_per_s in the config")
        data = dict(data, toml=toml)
    return data


def changed_message(variant, topic, data):
    if variant == "bad-header" and topic == "camera/frame":
        header = json.loads(data)
        if header["seq"] == 5:
            header["height_px"] //= 2
            return json.dumps(header).encode()
    return data


def write(path, variant, metadata, attachments, messages):
    with open(path, "wb") as out:
        writer = Writer(out, compression=CompressionType.ZSTD, enable_data_crcs=True)
        writer.start(profile="", library="python mcap (keepsight conformance test)")
        for name, data in metadata:
            writer.add_metadata(name, changed_metadata(variant, name, data))
        for a in attachments:
            writer.add_attachment(a.create_time, a.log_time, a.name, a.media_type, a.data)
        if variant != "metadata-only":
            write_messages(writer, variant, messages)
        writer.finish()


def write_messages(writer, variant, messages):
    schemas, channels = {}, {}
    for schema, channel, message in messages:
        if schema is not None and schema.id not in schemas:
            schemas[schema.id] = writer.register_schema(schema.name, schema.encoding, schema.data)
        if channel.id not in channels:
            topic = channel.topic
            if variant == "renamed":
                topic = "/renamed" + ("" if topic.startswith("/") else "/") + topic
            channels[channel.id] = writer.register_channel(
                topic,
                channel.message_encoding,
                schemas[schema.id] if schema is not None else 0,
                dict(channel.metadata),
            )
        writer.add_message(
            channels[channel.id],
            message.log_time,
            changed_message(variant, channel.topic, message.data),
            message.publish_time,
            message.sequence,
        )


def main():
    if len(sys.argv) != 4 or sys.argv[2] not in VARIANTS:
        sys.exit(__doc__)
    source, variant, out = sys.argv[1:]
    metadata, attachments, messages = read(source)
    write(out, variant, metadata, attachments, messages)


if __name__ == "__main__":
    main()
