"""Logs that ROS arms write: ROS 1 bags (.bag), ROS 2 bags (a folder with metadata.yaml,
SQLite or MCAP storage) and bare MCAP files (.mcap), holding ``sensor_msgs/JointState``
messages, read with the ``rosbags`` library (PyPI; no ROS installation). Each message's
header stamp is its time (the bag's receive time where the stamp is zero); its
positions, velocities and efforts are matched to the spec's joints by name
(``joint_name``, else the link's name); joints the spec does not have are ignored.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..package import RunnerError

JOINT_STATE = ("sensor_msgs/msg/JointState", "sensor_msgs/JointState")
MAX_MESSAGES = 50_000_000


def is_bag(path: Path) -> bool:
    """A path rosbags reads: a .bag or .mcap file, or a folder with a ROS 2 bag's
    metadata.yaml."""
    return (path.is_file() and path.suffix.lower() in (".bag", ".mcap")) or \
        (path.is_dir() and (path / "metadata.yaml").is_file())


def _reader(path: Path):
    try:
        from rosbags.highlevel import AnyReader
    except ImportError:
        raise RunnerError(f"{path}: reading ROS bags and MCAP files takes the rosbags "
                          "library: pip install 'manipgen[ros]' (or pip install rosbags)"
                          ) from None
    return AnyReader([path])


def _topic(path: Path, connections, topic: str | None) -> list:
    states = [c for c in connections if c.msgtype in JOINT_STATE]
    topics = sorted({c.topic for c in states})
    if topic is None:
        if len(topics) != 1:
            raise RunnerError(f"{path}: " + (f"{len(topics)} JointState topics "
                                             f"({', '.join(topics)}): name one with --topic"
                                             if topics else
                                             "no sensor_msgs/JointState topic: "
                                             "identification needs joint states"))
        topic = topics[0]
    chosen = [c for c in states if c.topic == topic]
    if not chosen:
        other = sorted({c.topic for c in connections if c.topic == topic})
        raise RunnerError(f"{path}: --topic {topic} " + (
            f"is not sensor_msgs/JointState ({other[0]})" if other else "is not in it")
            + (f"; its JointState topics: {', '.join(topics)}" if topics else ""))
    return chosen


def from_bag(path: Path, joints: list[str], topic: str | None = None) -> tuple:
    """t, q, q_dot (or None where a message lacks velocities), tau of the spec's joints
    ``joints`` from the bag's JointState messages on ``topic`` (the only such topic when
    None). Messages that lack one of the joints (another controller's joints on the same
    topic) are skipped; none with all of them is an error that names what the bag has."""
    rows_t, rows_q, rows_v, rows_e = [], [], [], []
    seen: set[str] = set()
    velocities = True
    try:
        with _reader(path) as reader:
            for con, stamp, raw in reader.messages(
                    connections=_topic(path, reader.connections, topic)):
                msg = reader.deserialize(raw, con.msgtype)
                names = list(msg.name)
                seen.update(names)
                index = {nm: i for i, nm in enumerate(names)}
                if any(j not in index for j in joints):
                    continue
                pick = [index[j] for j in joints]
                pos, vel, eff = (np.asarray(v, float) for v in
                                 (msg.position, msg.velocity, msg.effort))
                if len(pos) != len(names) or len(eff) != len(names):
                    raise RunnerError(f"{path}: a JointState message at {stamp * 1e-9:.6g} "
                                      f"s has {len(names)} names, {len(pos)} positions and "
                                      f"{len(eff)} efforts: identification needs a position "
                                      "and an effort of every joint")
                head = msg.header.stamp
                t = head.sec + 1e-9 * head.nanosec
                rows_t.append(t if t > 0 else stamp * 1e-9)
                rows_q.append(pos[pick])
                rows_e.append(eff[pick])
                if len(vel) == len(names):
                    rows_v.append(vel[pick])
                else:
                    velocities = False
                if len(rows_t) > MAX_MESSAGES:
                    raise RunnerError(f"{path}: more than {MAX_MESSAGES} messages")
    except RunnerError:
        raise
    except Exception as exc:  # noqa: BLE001  (rosbags raises its own errors and what it
        # meets in broken bytes; each is "not a readable bag")
        raise RunnerError(f"{path}: not a readable ROS bag or MCAP file "
                          f"({type(exc).__name__}: {exc})") from None
    if not rows_t:
        absent = [j for j in joints if j not in seen]
        raise RunnerError(f"{path}: no JointState message names every joint of the spec "
                          f"(missing {', '.join(absent) or '?'}; the bag's joints: "
                          f"{', '.join(sorted(seen)) or 'none'}): set each link's "
                          "joint_name in the spec to the bag's names")
    t = np.asarray(rows_t)
    order = np.argsort(t, kind="stable")  # messages are written in receive order
    q_dot = np.vstack(rows_v)[order] if velocities else None
    return t[order], np.vstack(rows_q)[order], q_dot, np.vstack(rows_e)[order]
