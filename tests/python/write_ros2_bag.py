#!/usr/bin/env python3
"""Write a ROS 2 bag with the third-party `mcap-ros2-support` writer.

Usage: python3 tests/python/write_ros2_bag.py SCENARIO OUT.mcap

Scenarios (zstd chunks, as `ros2 bag record -s mcap` writes):
- robot: a robot moving at constant velocity and yaw rate, dynamic TF
  odom -> base_link at 20 Hz, static TF base_link -> sonar_left and
  base_link -> sonar_right, a Range topic per sonar at 10 Hz, with +inf,
  -inf, NaN and out-of-limits readings and one reading after the TF span.
- corridor: a robot standing still between two parallel walls (y = 1.3
  and y = -0.7 in odom), its pose from nav_msgs/Odometry (no dynamic TF);
  each sonar reads its wall's distance.
- loop: the robot's TF with a static sonar_left -> odom edge (a TF loop).
- unknown_frame: the robot, with its left sonar's Range on frame
  sonar_ghost, which TF never names.
- negative_fov: the robot, with field_of_view -0.35 on the left sonar.

Prints on stdout, as one JSON object, what arcmap must import, computed
here from the motion model (not from the TF samples): the echoes in
(stamp, topic) order with the sensor's position, bearing, range and
half-beamwidth, the expected counts and the earliest Range stamp (echo
times count from it). Exits 3 if the package is missing.
"""

import json
import math
import struct
import sys

try:
    from mcap.writer import CompressionType
    from mcap_ros2.writer import Writer
except ImportError:
    sys.stderr.write(
        "write_ros2_bag.py: the Python 'mcap-ros2-support' package is missing; install "
        "it with `python3 -m pip install -r tests/requirements.txt`\n"
    )
    sys.exit(3)

SEP = "=" * 80 + "\n"
TIME = "MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n"
HEADER = "MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n"
VECTOR3 = "MSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n"
QUATERNION = "MSG: geometry_msgs/Quaternion\nfloat64 x\nfloat64 y\nfloat64 z\nfloat64 w\n"
POINT = "MSG: geometry_msgs/Point\nfloat64 x\nfloat64 y\nfloat64 z\n"

RANGE_DEF = (
    "uint8 ULTRASOUND=0\nuint8 INFRARED=1\nstd_msgs/Header header\nuint8 radiation_type\n"
    "float32 field_of_view\nfloat32 min_range\nfloat32 max_range\nfloat32 range\n"
    + SEP + HEADER + SEP + TIME
)
TF_DEF = (
    "geometry_msgs/TransformStamped[] transforms\n"
    + SEP
    + "MSG: geometry_msgs/TransformStamped\nstd_msgs/Header header\nstring child_frame_id\n"
    "geometry_msgs/Transform transform\n"
    + SEP
    + "MSG: geometry_msgs/Transform\ngeometry_msgs/Vector3 translation\n"
    "geometry_msgs/Quaternion rotation\n"
    + SEP + VECTOR3 + SEP + QUATERNION + SEP + HEADER + SEP + TIME
)
ODOM_DEF = (
    "std_msgs/Header header\nstring child_frame_id\n"
    "geometry_msgs/PoseWithCovariance pose\ngeometry_msgs/TwistWithCovariance twist\n"
    + SEP
    + "MSG: geometry_msgs/PoseWithCovariance\ngeometry_msgs/Pose pose\nfloat64[36] covariance\n"
    + SEP
    + "MSG: geometry_msgs/Pose\ngeometry_msgs/Point position\ngeometry_msgs/Quaternion orientation\n"
    + SEP
    + "MSG: geometry_msgs/TwistWithCovariance\ngeometry_msgs/Twist twist\nfloat64[36] covariance\n"
    + SEP
    + "MSG: geometry_msgs/Twist\ngeometry_msgs/Vector3 linear\ngeometry_msgs/Vector3 angular\n"
    + SEP + POINT + SEP + VECTOR3 + SEP + QUATERNION + SEP + HEADER + SEP + TIME
)

T0 = 1_700_000_000 * 10**9  # the first TF sample, ns
SPAN = 2 * 10**9  # TF samples from T0 to T0 + SPAN
FOV = 0.35
MIN_RANGE, MAX_RANGE = 0.02, 4.0
# Sonar mounts on base_link: (x, y, yaw).
MOUNTS = {"sonar_left": (0.1, 0.15, 0.6), "sonar_right": (0.1, -0.15, -0.6)}
TOPICS = {"sonar_left": "/sonar/left", "sonar_right": "/sonar/right"}


def f32(v):
    """The value a float32 field carries."""
    return struct.unpack("<f", struct.pack("<f", v))[0]


def stamp(ns):
    return {"sec": ns // 10**9, "nanosec": ns % 10**9}


def quat(yaw):
    return {"x": 0.0, "y": 0.0, "z": math.sin(yaw / 2), "w": math.cos(yaw / 2)}


def transform(ns, parent, child, x, y, yaw):
    return {
        "header": {"stamp": stamp(ns), "frame_id": parent},
        "child_frame_id": child,
        "transform": {"translation": {"x": x, "y": y, "z": 0.0}, "rotation": quat(yaw)},
    }


def range_msg(ns, frame, fov, r):
    return {
        "header": {"stamp": stamp(ns), "frame_id": frame},
        "radiation_type": 0,  # ULTRASOUND
        "field_of_view": fov,
        "min_range": MIN_RANGE,
        "max_range": MAX_RANGE,
        "range": r,
    }


def base_pose(ns):
    """The moving robot: constant velocity and yaw rate (so TF's linear
    interpolation is exact)."""
    t = (ns - T0) / 1e9
    return (0.5 + 0.4 * t, -0.2 + 0.1 * t, 0.3 + 0.25 * t)


def sensor_pose(base, mount):
    bx, by, byaw = base
    mx, my, myaw = mount
    c, s = math.cos(byaw), math.sin(byaw)
    return (bx + c * mx - s * my, by + s * mx + c * my, byaw + myaw)


def wrap(a):
    a = math.fmod(a + math.pi, 2 * math.pi)
    if a <= 0:
        a += 2 * math.pi
    return a - math.pi


def robot_readings():
    """(ns, frame, range) per reading: 10 Hz per sonar, 5 ms apart."""
    out = []
    for i in range(20):
        for k, frame in enumerate(MOUNTS):
            ns = T0 + 50_000_000 + i * 100_000_000 + k * 5_000_000
            out.append([ns, frame, 0.8 + 0.05 * i + 0.3 * k])
    # REP-117's special values and a miss, on chosen readings.
    out[3][2] = math.inf
    out[6][2] = -math.inf
    out[9][2] = math.nan
    out[12][2] = 4.5
    # One reading after the last TF sample: no pose, never extrapolated.
    out.append([T0 + SPAN + 500_000_000, "sonar_left", 1.0])
    return out


def write_robot(w, scenario, expected, counts, first):
    range_s = w.register_msgdef("sensor_msgs/msg/Range", RANGE_DEF)
    tf_s = w.register_msgdef("tf2_msgs/msg/TFMessage", TF_DEF)
    statics = [transform(T0, "base_link", f, *m) for f, m in MOUNTS.items()]
    if scenario == "loop":
        statics.append(transform(T0, "sonar_left", "odom", 0.0, 0.0, 0.0))
    w.write_message("/tf_static", tf_s, {"transforms": statics}, log_time=T0)
    msgs = []
    for j in range(0, 41):
        ns = T0 + j * 50_000_000
        tf = transform(ns, "odom", "base_link", *base_pose(ns))
        msgs.append((ns, "/tf", tf_s, {"transforms": [tf]}))
    for ns, frame, r in robot_readings():
        fov = FOV
        name = frame
        if scenario == "unknown_frame" and frame == "sonar_left":
            name = "sonar_ghost"
        if scenario == "negative_fov" and frame == "sonar_left":
            fov = -FOV
        msg = range_msg(ns, name, fov, r)
        # Logged a little after the stamp, as a recorder would.
        msgs.append((ns + 1_000_000, TOPICS[frame], range_s, msg))
        counts["range_messages"] += 1
        first[0] = min(first[0], ns)
        if fov < 0:
            counts["bad_field_of_view"] += 1
        elif math.isnan(r):
            counts["nan"] += 1
        elif r == -math.inf:
            counts["too_close"] += 1
        elif r == math.inf:
            counts["no_return"] += 1
        elif not MIN_RANGE <= r <= MAX_RANGE:
            counts["out_of_limits"] += 1
        elif ns > T0 + SPAN:
            counts["no_pose"] += 1
        else:
            x, y, b = sensor_pose(base_pose(ns), MOUNTS[frame])
            expected.append(echo(ns, TOPICS[frame], x, y, b, r, fov))
    msgs.sort(key=lambda m: m[0])
    for seq, (ns, topic, schema, msg) in enumerate(msgs):
        w.write_message(topic, schema, msg, log_time=ns, sequence=seq)
    counts["transforms"] = len(statics) + 41


def echo(ns, topic, x, y, bearing, r, fov):
    return {
        "stamp_ns": ns,
        "topic": topic,
        "x": x,
        "y": y,
        "bearing": wrap(bearing),
        "range": f32(r),
        "half_beamwidth": f32(fov) / 2,
    }


def write_corridor(w, expected, counts, first):
    range_s = w.register_msgdef("sensor_msgs/msg/Range", RANGE_DEF)
    tf_s = w.register_msgdef("tf2_msgs/msg/TFMessage", TF_DEF)
    odom_s = w.register_msgdef("nav_msgs/msg/Odometry", ODOM_DEF)
    mounts = {"sonar_left": (0.0, 0.1, math.pi / 2), "sonar_right": (0.0, -0.1, -math.pi / 2)}
    walls = {"sonar_left": 1.3, "sonar_right": -0.7}
    base = (2.0, 0.3, 0.0)
    statics = [transform(T0, "base_link", f, *m) for f, m in mounts.items()]
    w.write_message("/tf_static", tf_s, {"transforms": statics}, log_time=T0)
    zeros = [0.0] * 36
    for j in range(11):
        ns = T0 + j * 100_000_000
        odom = {
            "header": {"stamp": stamp(ns), "frame_id": "odom"},
            "child_frame_id": "base_link",
            "pose": {
                "pose": {
                    "position": {"x": base[0], "y": base[1], "z": 0.0},
                    "orientation": quat(base[2]),
                },
                "covariance": zeros,
            },
            "twist": {
                "twist": {
                    "linear": {"x": 0.0, "y": 0.0, "z": 0.0},
                    "angular": {"x": 0.0, "y": 0.0, "z": 0.0},
                },
                "covariance": zeros,
            },
        }
        w.write_message("/odom", odom_s, odom, log_time=ns, sequence=j)
        if j == 10:
            break
        for frame, m in mounts.items():
            rns = ns + 50_000_000
            x, y, b = sensor_pose(base, m)
            r = abs(walls[frame] - y)
            msg = range_msg(rns, frame, FOV, r)
            w.write_message(TOPICS[frame], range_s, msg, log_time=rns, sequence=j)
            counts["range_messages"] += 1
            first[0] = min(first[0], rns)
            expected.append(echo(rns, TOPICS[frame], x, y, b, r, FOV))
    counts["transforms"] = 2 + 11


def main():
    if len(sys.argv) != 3:
        sys.stderr.write(__doc__)
        sys.exit(2)
    scenario, out = sys.argv[1], sys.argv[2]
    expected = []
    first = [math.inf]  # the earliest Range stamp, ns: echo times count from it
    counts = dict.fromkeys(
        ["range_messages", "bad_field_of_view", "nan", "too_close", "no_return",
         "out_of_limits", "no_pose", "transforms"],
        0,
    )
    with open(out, "wb") as f:
        # Small chunks, so that the bag has several.
        w = Writer(f, chunk_size=4096, compression=CompressionType.ZSTD)
        if scenario == "corridor":
            write_corridor(w, expected, counts, first)
        elif scenario in ("robot", "loop", "unknown_frame", "negative_fov"):
            write_robot(w, scenario, expected, counts, first)
        else:
            sys.stderr.write(f"write_ros2_bag.py: unknown scenario {scenario}\n")
            sys.exit(2)
        w.finish()
    expected.sort(key=lambda e: (e["stamp_ns"], e["topic"]))
    counts["echoes"] = len(expected)
    json.dump({"echoes": expected, "counts": counts, "first_stamp_ns": first[0]}, sys.stdout)


if __name__ == "__main__":
    main()
