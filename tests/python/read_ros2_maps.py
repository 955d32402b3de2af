#!/usr/bin/env python3
"""Decode a ROS 2 MCAP file with the third-party `mcap-ros2-support` decoder.

Usage: python3 tests/python/read_ros2_maps.py FILE

Prints one JSON object per line per message, in log order, for
arcmap's tests to compare without any arcmap code:
nav_msgs/msg/OccupancyGrid as {topic, schema, encoding, frame_id, width,
height, resolution, origin [x, y, z, qx, qy, qz, qw], data};
sensor_msgs/msg/Range as {topic, schema, frame_id, stamp_ns,
radiation_type, field_of_view, min_range, max_range, range};
tf2_msgs/msg/TFMessage as {topic, schema, transforms: [[stamp_ns, parent,
child, x, y, z, qx, qy, qz, qw]]}. Also checks that every schema's
encoding is ros2msg and every message's cdr.
"""

import json
import sys

try:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
except ImportError:
    sys.stderr.write(
        "read_ros2_maps.py: install `python3 -m pip install -r tests/requirements.txt`\n"
    )
    sys.exit(3)


def stamp(t):
    return t.sec * 1_000_000_000 + t.nanosec


def main():
    with open(sys.argv[1], "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for schema, channel, message, msg in reader.iter_decoded_messages():
            if schema.encoding != "ros2msg" or channel.message_encoding != "cdr":
                sys.stderr.write(f"bad encodings on {channel.topic}\n")
                sys.exit(1)
            out = {"topic": channel.topic, "schema": schema.name}
            if schema.name == "nav_msgs/msg/OccupancyGrid":
                o = msg.info.origin
                out.update(
                    frame_id=msg.header.frame_id,
                    width=msg.info.width,
                    height=msg.info.height,
                    resolution=msg.info.resolution,
                    origin=[o.position.x, o.position.y, o.position.z,
                            o.orientation.x, o.orientation.y,
                            o.orientation.z, o.orientation.w],
                    data=list(msg.data),
                )
            elif schema.name == "sensor_msgs/msg/Range":
                out.update(
                    frame_id=msg.header.frame_id,
                    stamp_ns=stamp(msg.header.stamp),
                    radiation_type=msg.radiation_type,
                    field_of_view=msg.field_of_view,
                    min_range=msg.min_range,
                    max_range=msg.max_range,
                    range=msg.range,
                )
            elif schema.name == "tf2_msgs/msg/TFMessage":
                out["transforms"] = [
                    [stamp(t.header.stamp), t.header.frame_id, t.child_frame_id,
                     t.transform.translation.x, t.transform.translation.y,
                     t.transform.translation.z, t.transform.rotation.x,
                     t.transform.rotation.y, t.transform.rotation.z,
                     t.transform.rotation.w]
                    for t in msg.transforms
                ]
            print(json.dumps(out))


if __name__ == "__main__":
    main()
