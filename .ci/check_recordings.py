#!/usr/bin/env python3
"""Reads geomimic's recordings with the PyPI `mcap` reader (an implementation independent of the
Rust crate geomimic writes with) and checks that it sees what `geomimic inspect` reports.

    python3 .ci/check_recordings.py GEOMIMIC_BINARY FILE_OR_DIR...

For every MCAP file: the reader opens it, finds the summary, and agrees with `geomimic inspect
--json` on the profile, the schemas, the channels with their message counts and first and last
log times, the metadata records and the attachments. Every message is decoded as JSON (and its
schema as a JSON Schema); log times never go backwards on a channel; poses have finite positions
and unit quaternions, joint states as many positions as names. One line per file, then
`N passed, N failed`; the exit status is 1 when any file fails.
"""
import json
import math
import subprocess
import sys
from pathlib import Path

from mcap.reader import make_reader


def files(args):
    for a in args:
        p = Path(a)
        if p.is_dir():
            yield from sorted(p.rglob("*.mcap"))
        else:
            yield p


def check_message(schema_name, msg):
    if schema_name in ("foxglove.PoseInFrame",):
        pose = msg["pose"]
        pos = [pose["position"][k] for k in "xyz"]
        q = [pose["orientation"][k] for k in "xyzw"]
        if not all(math.isfinite(v) for v in pos + q):
            raise ValueError(f"non-finite pose {pose}")
        n = math.sqrt(sum(v * v for v in q))
        if abs(n - 1.0) > 1e-9:
            raise ValueError(f"quaternion of norm {n}")
    elif schema_name == "foxglove.FrameTransform":
        q = [msg["rotation"][k] for k in "xyzw"]
        n = math.sqrt(sum(v * v for v in q))
        if abs(n - 1.0) > 1e-9:
            raise ValueError(f"transform quaternion of norm {n}")
    elif schema_name == "geomimic.ReplayState":
        if not (0.0 <= msg["phase"] <= 1.0):
            raise ValueError(f"phase {msg['phase']} outside [0, 1]")
        if not isinstance(msg["stage"], int) or not isinstance(msg["system"], str):
            raise ValueError(f"stage/system {msg['stage']!r} {msg['system']!r}")
        if msg["cost"] is not None and not math.isfinite(msg["cost"]):
            raise ValueError("non-finite cost")
        if len(msg["force"]) != 6 or not all(math.isfinite(v) for v in msg["force"]):
            raise ValueError(f"force {msg['force']}")
    elif "JointState" in schema_name:
        if len(msg["position"]) != len(msg["name"]):
            raise ValueError(f"{len(msg['name'])} names, {len(msg['position'])} positions")
        if not all(math.isfinite(v) for v in msg["position"]):
            raise ValueError("non-finite joint position")


TRIAL_KEYS = {"analysis", "strategy", "trial", "seed", "start_pose", "world_T_object", "success",
              "failed_criterion", "position_error_m", "orientation_error_deg"}
RUN_TOPICS = {"/robot/joint_states", "/robot/ee_pose", "/tf", "/replay/command", "/replay/state"}


def check_trial(meta, topics):
    """A replay run: DESIGN's geomimic.trial keys and the topics of a robot run."""
    missing = TRIAL_KEYS - set(meta)
    if missing:
        raise ValueError(f"geomimic.trial lacks {sorted(missing)}")
    for k in ("start_pose", "world_T_object"):
        v = json.loads(meta[k])
        if len(v) != 7 or abs(math.sqrt(sum(x * x for x in v[3:])) - 1.0) > 1e-9:
            raise ValueError(f"{k} is not x,y,z,qw,qx,qy,qz: {v}")
    if meta["success"] not in ("true", "false"):
        raise ValueError(f"success {meta['success']!r}")
    if meta["failed_criterion"] not in ("", "1", "2", "3", "4"):
        raise ValueError(f"failed_criterion {meta['failed_criterion']!r}")
    if (meta["success"] == "true") != (meta["failed_criterion"] == ""):
        raise ValueError("success and failed_criterion disagree")
    for k in ("position_error_m", "orientation_error_deg"):
        if not math.isfinite(float(meta[k])):
            raise ValueError(f"{k} {meta[k]}")
    if not RUN_TOPICS <= topics:
        raise ValueError(f"replay run lacks {sorted(RUN_TOPICS - topics)}")


def check(binary, path):
    out = subprocess.run([binary, "inspect", str(path), "--json"], capture_output=True, text=True)
    if out.returncode != 0:
        raise ValueError(f"geomimic inspect failed: {out.stderr.strip()}")
    ours = json.loads(out.stdout)[0]
    with open(path, "rb") as f:
        reader = make_reader(f)
        header = reader.get_header()
        summary = reader.get_summary()
        if summary is None:
            raise ValueError("no summary section")
        if header.profile != (ours["profile"] or ""):
            raise ValueError(f"profile {header.profile!r} != {ours['profile']!r}")
        schemas = {s.id: s for s in summary.schemas.values()}
        for s in ours["schemas"]:
            theirs = schemas[s["id"]]
            if (theirs.name, theirs.encoding, len(theirs.data)) != (
                s["name"], s["encoding"], s["data_len"]
            ):
                raise ValueError(f"schema {s['id']} differs")
            if theirs.encoding == "jsonschema":
                json.loads(theirs.data)
        counts, first, last = {}, {}, {}
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            cid = channel.id
            if cid in last and message.log_time < last[cid]:
                raise ValueError(f"{channel.topic}: log time goes backwards at {message.log_time}")
            counts[cid] = counts.get(cid, 0) + 1
            first.setdefault(cid, message.log_time)
            last[cid] = message.log_time
            if channel.message_encoding == "json":
                try:
                    check_message(schema.name if schema else "", json.loads(message.data))
                except (ValueError, KeyError) as e:
                    raise ValueError(f"{channel.topic} message {counts[cid]}: {e}") from e
        channels = summary.channels
        if len(channels) != len(ours["channels"]):
            raise ValueError(f"{len(channels)} channels, geomimic sees {len(ours['channels'])}")
        for c in ours["channels"]:
            theirs = channels[c["id"]]
            got = (theirs.topic, theirs.message_encoding, counts.get(c["id"], 0),
                   first.get(c["id"]), last.get(c["id"]))
            want = (c["topic"], c["message_encoding"], c["message_count"],
                    c["first_log_time"], c["last_log_time"])
            if got != want:
                raise ValueError(f"channel {c['id']}: mcap reads {got}, geomimic {want}")
        stats = summary.statistics
        if stats.message_count != ours["message_count"]:
            raise ValueError(f"statistics: {stats.message_count} messages, geomimic {ours['message_count']}")
        f.seek(0)
        metadata = sorted((m.name, dict(sorted(m.metadata.items()))) for m in make_reader(f).iter_metadata())
        want = sorted((m["name"], dict(sorted(m["metadata"].items()))) for m in ours["metadata"])
        if metadata != want:
            raise ValueError(f"metadata: mcap reads {metadata}, geomimic {want}")
        trial = dict(metadata).get("geomimic.trial")
        if trial is not None:
            check_trial(trial, {c["topic"] for c in ours["channels"]})
        f.seek(0)
        attachments = sorted((a.name, a.media_type, len(a.data)) for a in make_reader(f).iter_attachments())
        want = sorted((a["name"], a["media_type"], a["size"]) for a in ours["attachments"])
        if attachments != want:
            raise ValueError(f"attachments: mcap reads {attachments}, geomimic {want}")
    return sum(counts.values())


def main():
    if len(sys.argv) < 3:
        print(__doc__, file=sys.stderr)
        return 2
    binary = sys.argv[1]
    passed = failed = 0
    for path in files(sys.argv[2:]):
        try:
            n = check(binary, path)
            print(f"ok   {path} ({n} messages)")
            passed += 1
        except Exception as e:  # any failure of the reader is a failed check
            print(f"FAIL {path}: {type(e).__name__}: {e}")
            failed += 1
    if passed + failed == 0:
        print("no MCAP files found")
        return 1
    print(f"mcap-reader: {passed} passed, {failed} failed")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
