#!/usr/bin/env python3
"""Validate a fleet MCAP log with the official Python reader
(`pip install mcap mcap-protobuf-support`).

Usage: validate_mcap.py [--sample N] FILE

Checks, reading FILE twice — once through its summary and indexes (the way Foxglove seeks), once
linearly from the first byte to the last — with CRCs validated:

- the file has a summary with statistics, chunk indexes and a metadata index;
- every channel is `json` over a `jsonschema` schema whose text is JSON, or `protobuf` over a
  `protobuf` schema (a FileDescriptorSet naming the message); the scene, frame and log topics
  carry Foxglove's schema names;
- every message decodes: json.loads, or protobuf by its schema with no unknown fields (a field
  written with another wire type than its schema says would land there); with `--sample N`,
  only the first N messages of each channel are decoded (the rest are read, CRC-checked and
  counted): decoding is pure Python, ~100 s for a 30 s run's 1.5 M messages on two cores, and
  one encoder writes every message of a channel;
- both readings and the summary's statistics agree on the message count of every topic;
- the `scenario` and `run` metadata records exist.

Prints one JSON object on stdout, `{"_summary": true, "topics": {TOPIC: COUNT, ...}}` (every
channel of the file, zero counts included), and exits 0; on any problem, prints the problems on
stderr and exits 1.
"""

import json
import sys
from collections import Counter

from google.protobuf.unknown_fields import UnknownFieldSet
from mcap.reader import NonSeekingReader, make_reader
from mcap.decoder import DecoderFactory as McapDecoderFactory
from mcap_protobuf.decoder import DecoderFactory

class JsonDecoderFactory(McapDecoderFactory):
    """`json` messages decode with json.loads; a message that is not JSON is reported, not raised."""

    def decoder_for(self, message_encoding, schema):
        if message_encoding != "json":
            return None

        def decode(data):
            try:
                return json.loads(data)
            except ValueError as e:
                return e

        return decode


FOXGLOVE = {
    "/scene": "foxglove.SceneUpdate",
    "/tf": "foxglove.FrameTransforms",
    "/events": "foxglove.Log",
}


def main(argv):
    sample = None
    if len(argv) == 4 and argv[1] == "--sample":
        sample = int(argv[2])
        argv = [argv[0], argv[3]]
    if len(argv) != 2:
        print(__doc__.strip().splitlines()[2], file=sys.stderr)
        return 2
    path = argv[1]
    problems = []

    with open(path, "rb") as f:
        factories = [DecoderFactory(), JsonDecoderFactory()]
        reader = make_reader(f, validate_crcs=True)
        summary = reader.get_summary()
        if summary is None:
            print(f"{path}: no summary section", file=sys.stderr)
            return 1
        if summary.statistics is None:
            problems.append("no statistics record")
        if not summary.chunk_indexes:
            problems.append("no chunk index")
        if not summary.metadata_indexes:
            problems.append("no metadata index")
        for ch in summary.channels.values():
            schema = summary.schemas.get(ch.schema_id)
            if schema is None:
                problems.append(f"{ch.topic}: no schema")
                continue
            pair = (ch.message_encoding, schema.encoding)
            if pair == ("json", "jsonschema"):
                try:
                    json.loads(schema.data)
                except ValueError as e:
                    problems.append(f"{ch.topic}: schema {schema.name} is not JSON: {e}")
            elif pair != ("protobuf", "protobuf"):
                problems.append(f"{ch.topic}: encoding {pair!r}, neither json nor protobuf")
            want = FOXGLOVE.get(ch.topic)
            if want is not None and schema.name != want:
                problems.append(f"{ch.topic}: schema {schema.name!r}, Foxglove needs {want!r}")

        indexed = Counter()
        decoders = {}
        for schema, channel, message in reader.iter_messages():
            indexed[channel.topic] += 1
            if sample is not None and indexed[channel.topic] > sample:
                continue
            decoder = decoders.get(channel.id)
            if decoder is None:
                decoder = next(
                    (d for d in (f.decoder_for(channel.message_encoding, schema) for f in factories) if d),
                    None,
                )
                if decoder is None:
                    problems.append(f"{channel.topic}: no decoder for {channel.message_encoding}")
                    decoder = lambda data: None
                decoders[channel.id] = decoder
            decoded = decoder(message.data)
            if decoded is None:
                continue
            if channel.message_encoding == "json":
                if isinstance(decoded, ValueError):
                    problems.append(f"{channel.topic} #{message.sequence}: not JSON: {decoded}")
            elif len(UnknownFieldSet(decoded)) != 0:
                problems.append(f"{channel.topic} #{message.sequence}: fields its schema does not name")
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}

    with open(path, "rb") as f:
        linear = Counter(ch.topic for _s, ch, _m in NonSeekingReader(f, validate_crcs=True).iter_messages())

    topics = {ch.topic for ch in summary.channels.values()}
    stats = {}
    if summary.statistics is not None:
        for cid, n in summary.statistics.channel_message_counts.items():
            stats[summary.channels[cid].topic] = stats.get(summary.channels[cid].topic, 0) + n
    for t in sorted(topics):
        a, b, c = indexed.get(t, 0), linear.get(t, 0), stats.get(t, 0)
        if not a == b == c:
            problems.append(f"{t}: {a} messages through the index, {b} linearly, {c} in the statistics")
    for name in ("scenario", "run"):
        if name not in metadata:
            problems.append(f"no `{name}` metadata")
    if "scenario" in metadata:
        try:
            json.loads(metadata["scenario"].get("json", ""))
        except ValueError as e:
            problems.append(f"metadata scenario.json is not JSON: {e}")

    if problems:
        for p in problems:
            print(f"{path}: {p}", file=sys.stderr)
        return 1
    out = {"_summary": True, "topics": {t: indexed.get(t, 0) for t in sorted(topics)}}
    print(json.dumps(out, sort_keys=True))
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main(sys.argv))
    except Exception as e:  # a broken file: say so in one line, fail
        print(f"{sys.argv[1] if len(sys.argv) > 1 else '?'}: unreadable: {type(e).__name__}: {e}", file=sys.stderr)
        sys.exit(1)
