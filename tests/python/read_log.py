#!/usr/bin/env python3
"""Read an arcmap echo log with the third-party Python `mcap` package.

Usage: python3 tests/python/read_log.py FILE|-

Checks, without any arcmap code, that the log is what docs/echo-log.md
says: one channel /arcmap/echoes with message encoding json and a
jsonschema schema, every message valid against that schema (required
fields and types), sequence = index, log_time = publish_time = time in ns,
and the arcmap.scenario metadata with its keys. Prints a JSON summary on
stdout (compared by tests/echolog_interop.rs); on any failed check prints
the problems on stderr and exits 1. With `-` it reads standard input, which
exercises the package's non-seeking reader.
"""

import json
import sys

try:
    from mcap.reader import make_reader
    from mcap.records import Channel, Message, Metadata, Schema
    from mcap.stream_reader import StreamReader
except ImportError:
    sys.stderr.write(
        "read_log.py: the Python 'mcap' package is missing; install it with "
        "`python3 -m pip install -r tests/requirements.txt`\n"
    )
    sys.exit(3)

TOPIC = "/arcmap/echoes"
FIRINGS = ("aa", "ab", "ba", "bb")
TYPES = {
    "number": lambda v: isinstance(v, (int, float)) and not isinstance(v, bool),
    "integer": lambda v: isinstance(v, int) and not isinstance(v, bool),
    "string": lambda v: isinstance(v, str),
    "array": lambda v: isinstance(v, list),
    "object": lambda v: isinstance(v, dict),
}


def check_against_schema(schema, msg, where, problems):
    """A small JSON Schema check: the keywords the echo schema uses."""
    if not isinstance(msg, dict):
        problems.append(f"{where}: not a JSON object")
        return
    for key in schema.get("required", []):
        if key not in msg:
            problems.append(f"{where}: missing required field '{key}'")
    for key, prop in schema.get("properties", {}).items():
        if key not in msg:
            continue
        v = msg[key]
        t = prop.get("type")
        if t and not TYPES[t](v):
            problems.append(f"{where}: '{key}' is not of type {t}: {v!r}")
            continue
        if "enum" in prop and v not in prop["enum"]:
            problems.append(f"{where}: '{key}' = {v!r} is not one of {prop['enum']}")
        if t == "array":
            item_t = prop.get("items", {}).get("type")
            if not prop.get("minItems", 0) <= len(v) <= prop.get("maxItems", len(v)):
                problems.append(f"{where}: '{key}' has {len(v)} items")
            if item_t and not all(TYPES[item_t](x) for x in v):
                problems.append(f"{where}: '{key}' has items not of type {item_t}")
        if "minimum" in prop and v < prop["minimum"]:
            problems.append(f"{where}: '{key}' = {v} is below {prop['minimum']}")
        if "exclusiveMinimum" in prop and v <= prop["exclusiveMinimum"]:
            problems.append(f"{where}: '{key}' = {v} is not above {prop['exclusiveMinimum']}")


def read_file(path):
    """Messages and metadata through the seeking reader (uses the summary)."""
    with open(path, "rb") as f:
        reader = make_reader(f)
        messages = list(reader.iter_messages(log_time_order=False))
        metadata = list(reader.iter_metadata())
    return messages, metadata


def read_stream(stream):
    """Messages and metadata in one pass of the streaming reader, with CRCs
    checked (what a reader of a pipe can do)."""
    schemas, channels, messages, metadata = {}, {}, [], []
    for r in StreamReader(stream, validate_crcs=True).records:
        if isinstance(r, Schema):
            schemas[r.id] = r
        elif isinstance(r, Channel):
            channels[r.id] = r
        elif isinstance(r, Message):
            ch = channels[r.channel_id]
            messages.append((schemas.get(ch.schema_id), ch, r))
        elif isinstance(r, Metadata):
            metadata.append(r)
    return messages, metadata


def main(argv):
    if len(argv) != 2:
        sys.stderr.write("usage: read_log.py FILE|-\n")
        return 2
    problems = []
    try:
        if argv[1] == "-":
            messages, all_metadata = read_stream(sys.stdin.buffer)
        else:
            messages, all_metadata = read_file(argv[1])
    except Exception as e:  # the reader's own exceptions vary by version
        sys.stderr.write(f"read_log.py: the mcap package cannot read the log: {e!r}\n")
        return 1

    summary = {
        "count": 0,
        "per_firing": {f: 0 for f in FIRINGS},
        "path_length_sum": 0.0,
        "first": None,
        "last": None,
    }
    channels = set()
    schema_info = None
    index = 0
    for schema, channel, message in messages:
        channels.add(channel.topic)
        if channel.topic != TOPIC:
            continue
        if schema_info is None:
            if schema is None:
                problems.append("the echo channel has no schema")
                break
            schema_info = {
                "name": schema.name,
                "encoding": schema.encoding,
                "message_encoding": channel.message_encoding,
                "schema": json.loads(schema.data),
            }
        msg = json.loads(message.data)
        where = f"message {index}"
        check_against_schema(schema_info["schema"], msg, where, problems)
        if message.sequence != index:
            problems.append(f"{where}: sequence {message.sequence}")
        if message.log_time != message.publish_time:
            problems.append(f"{where}: log_time != publish_time")
        if isinstance(msg.get("time"), (int, float)):
            if message.log_time != max(0, round(msg["time"] * 1e9)):
                problems.append(f"{where}: log_time {message.log_time} != time {msg['time']} s")
        if msg.get("firing") in FIRINGS:
            summary["per_firing"][msg["firing"]] += 1
        if isinstance(msg.get("path_length"), (int, float)):
            summary["path_length_sum"] += msg["path_length"]
            if abs(msg.get("range", 0) - msg["path_length"] / 2) > 1e-12:
                problems.append(f"{where}: range is not path_length / 2")
        if summary["first"] is None:
            summary["first"] = msg
        summary["last"] = msg
        summary["count"] += 1
        index += 1

    metadata = [m for m in all_metadata if m.name == "arcmap.scenario"]
    if len(metadata) != 1:
        problems.append(f"{len(metadata)} arcmap.scenario metadata records, expected 1")
        meta = {}
    else:
        meta = dict(metadata[0].metadata)
    for key in ("scenario", "world", "planner", "seed", "arcmap_version", "format_version"):
        if key not in meta:
            problems.append(f"metadata lacks '{key}'")
    scenario = json.loads(meta.get("scenario", "{}"))
    if scenario.get("world", {}).get("name") != meta.get("world"):
        problems.append("metadata 'world' differs from the scenario's world name")
    if str(scenario.get("seed")) != meta.get("seed"):
        problems.append("metadata 'seed' differs from the scenario's seed")
    if meta.get("echo_count") != str(summary["count"]):
        problems.append(f"metadata echo_count {meta.get('echo_count')} != {summary['count']} messages")
    if schema_info is None and not problems:
        problems.append(f"no message on {TOPIC} (topics: {sorted(channels)})")

    summary.update(
        {
            "topics": sorted(channels),
            "schema_name": schema_info and schema_info["name"],
            "schema_encoding": schema_info and schema_info["encoding"],
            "message_encoding": schema_info and schema_info["message_encoding"],
            "world": meta.get("world"),
            "planner": meta.get("planner"),
            "seed": meta.get("seed"),
            "arcmap_version": meta.get("arcmap_version"),
            "format_version": meta.get("format_version"),
            "poses": len(scenario.get("poses", [])),
            "sensor_half_beamwidth": scenario.get("sensor", {}).get("half_beamwidth"),
        }
    )
    if problems:
        for p in problems[:20]:
            sys.stderr.write(f"read_log.py: {p}\n")
        return 1
    json.dump(summary, sys.stdout)
    sys.stdout.write("\n")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
