"""Decodes every message of a contactus run log with PyPI `mcap` and `mcap-protobuf-support`
(protobuf classes built from the descriptors in the file), checks that log times never go
back in file order, and prints one JSON object: messages per topic, records per length on the
schema-less input channel, failures. Exit status 1 when anything failed.

    .venv/bin/python tools/foxglove/check_log.py LOG.mcap
"""

import json
import sys

from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory


def main(path):
    failures, topics, inputs = [], {}, {}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        last, back = -1, 0
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            if message.log_time < last:
                back += 1
            last = message.log_time
            if channel.schema_id == 0:
                inputs[len(message.data)] = inputs.get(len(message.data), 0) + 1
        if back:
            failures.append(f"{back} messages earlier than the one before them (file order)")
        f.seek(0)
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        with_schema = [c.topic for c in reader.get_summary().channels.values() if c.schema_id != 0]
        for schema, channel, message, decoded in reader.iter_decoded_messages(topics=with_schema):
            if schema.encoding != "protobuf":
                failures.append(f"{channel.topic}: schema encoding {schema.encoding}")
                break
            topics[channel.topic] = topics.get(channel.topic, 0) + 1
            if decoded.ByteSize() == 0 and channel.topic != "/contactus/event":
                failures.append(f"{channel.topic}: an empty message")
    print(json.dumps({"topics": topics, "inputs": inputs, "failures": failures[:50]}))
    return 0 if not failures else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
