#!/usr/bin/env python3
"""An independent reader of `bumble export mcap` files: PyPI `mcap` (1.6.0) and
`mcap-ros2-support` (0.6.0), the libraries Foxglove's own tooling is built on.

Usage: check_mcap.py FILE.mcap EXPECT_JSON

It decodes every ROS 2 (CDR) message with the schema stored in the file, parses every JSON
message, and compares with EXPECT_JSON (from the trace's journal, computed by the Rust test):
  {"counts": {topic: n}, "poses": [[t_ms, x, y, yaw], ...], "image_formats": ["png", ...]}
Prints one line `MCAP_REPORT {json}` and exits 0 when everything matched, 1 when not.
"""

import json
import math
import sys

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory


def yaw_of(q) -> float:
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def main() -> int:
    path, expect = sys.argv[1], json.loads(sys.argv[2])
    problems = []
    counts = {}
    poses_tf, poses_ps, formats = [], [], []
    decoders = {}
    factory = DecoderFactory()
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        if summary is None:
            problems.append("no summary section")
        for schema, channel, message in reader.iter_messages(log_time_order=True):
            topic = channel.topic
            counts[topic] = counts.get(topic, 0) + 1
            if channel.message_encoding == "cdr":
                if schema is None or schema.encoding != "ros2msg":
                    problems.append(f"{topic}: cdr message without a ros2msg schema")
                    continue
                if channel.id not in decoders:
                    decoders[channel.id] = factory.decoder_for("cdr", schema)
                try:
                    m = decoders[channel.id](message.data)
                except Exception as e:  # noqa: BLE001 - report any decoding failure
                    problems.append(f"{topic}: cannot decode message {message.sequence}: {e}")
                    continue
                stamp = getattr(getattr(m, "header", None), "stamp", None)
                if stamp is not None and stamp.sec * 10**9 + stamp.nanosec != message.log_time:
                    problems.append(f"{topic}: header stamp != log time at {message.log_time}")
                t_ms = message.log_time // 1_000_000
                if schema.name == "sensor_msgs/msg/CompressedImage":
                    data = bytes(m.data)
                    magic_ok = (m.format == "png" and data[:8] == b"\x89PNG\r\n\x1a\n") or (
                        m.format == "jpeg" and data[:2] == b"\xff\xd8")
                    if not magic_ok:
                        problems.append(f"{topic}: {m.format} image {message.sequence} is not {m.format}")
                    if topic == "/camera/color/image_raw/compressed":
                        formats.append(m.format)
                elif schema.name == "tf2_msgs/msg/TFMessage":
                    for t in m.transforms:
                        if (t.header.frame_id, t.child_frame_id) != ("map", "base_link"):
                            problems.append(f"/tf: unexpected {t.header.frame_id} -> {t.child_frame_id}")
                        tr = t.transform.translation
                        poses_tf.append([t_ms, tr.x, tr.y, yaw_of(t.transform.rotation)])
                elif schema.name == "geometry_msgs/msg/PoseStamped":
                    if m.header.frame_id != "map":
                        problems.append(f"{topic}: frame {m.header.frame_id}")
                    p = m.pose.position
                    poses_ps.append([t_ms, p.x, p.y, yaw_of(m.pose.orientation)])
                else:
                    problems.append(f"{topic}: unexpected schema {schema.name}")
            elif channel.message_encoding == "json":
                if schema is None or schema.encoding != "jsonschema":
                    problems.append(f"{topic}: json message without a jsonschema schema")
                try:
                    v = json.loads(message.data)
                except ValueError as e:
                    problems.append(f"{topic}: not JSON: {e}")
                    continue
                if v.get("t_ms", -1) * 1_000_000 != message.log_time and v.get("t_ms") is not None \
                        and topic != "/bumble/journal":
                    problems.append(f"{topic}: t_ms {v.get('t_ms')} != log time {message.log_time}")
            else:
                problems.append(f"{topic}: unknown message encoding {channel.message_encoding}")
        metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}

    if counts != expect["counts"]:
        problems.append(f"counts {counts} != expected {expect['counts']}")
    for name, got in (("tf", poses_tf), ("pose", poses_ps)):
        want = expect["poses"]
        if len(got) != len(want):
            problems.append(f"{name}: {len(got)} poses, expected {len(want)}")
            continue
        for g, w in zip(got, want):
            if g[0] != w[0] or any(abs(a - b) > 1e-9 for a, b in zip(g[1:3], w[1:3])) \
                    or abs(math.remainder(g[3] - w[3], 2 * math.pi)) > 1e-9:
                problems.append(f"{name}: pose {g} != {w}")
                break
    if formats != expect["image_formats"]:
        problems.append(f"image formats {formats} != {expect['image_formats']}")
    if "bumble.trial" not in metadata:
        problems.append("no bumble.trial metadata")

    report = {"ok": not problems, "problems": problems[:20], "counts": counts,
              "metadata_keys": sorted(metadata.get("bumble.trial", {}).keys())}
    print("MCAP_REPORT " + json.dumps(report), flush=True)
    return 0 if report["ok"] else 1


if __name__ == "__main__":
    sys.exit(main())
