"""Print the joint states a `hand gateway --ros2` publishes, as a ROS 2 node on another machine
would receive them, through Eclipse Cyclone DDS's Python package (`pip install cyclonedds`; no
ROS 2 installation needed):

    python subscribe_ros2.py [DOMAIN] [PREFIX] [FINGER] [WHICH] [N] [SECONDS]

(defaults: 0 hand thumb actual, until Ctrl-C; with N, exit after N messages, with SECONDS after
that long; an empty argument keeps its default). WHICH is `actual` (the state: q, q̇) or `desired` (the reference: z, ż). Each message
is printed as one JSON object: the period `k` (from `header.frame_id`, "k=<k>"), the stamp in
nanoseconds, the joint names, positions (rad), velocities (rad/s) and efforts (N·m). The types
are `sensor_msgs/msg/JointState` as ROS 2 defines them, written here, not taken from hand.

Cyclone DDS reads its configuration from CYCLONEDDS_URI: for a network without multicast, name
the gateway's host as a peer (or name this host in the gateway's ROS_STATIC_PEERS, with
`<Discovery><ParticipantIndex>auto</ParticipantIndex></Discovery>` so that this node listens on
the well-known ports a static peer sends to); docs/gateway.md has both."""

import json
import sys
import time
from dataclasses import dataclass

from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import float64, int32, sequence, uint32
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic


@dataclass
class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: int32
    nanosec: uint32


@dataclass
class Header(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    stamp: Time
    frame_id: str


@dataclass
class JointState(IdlStruct, typename="sensor_msgs::msg::dds_::JointState_"):
    header: Header
    name: sequence[str]
    position: sequence[float64]
    velocity: sequence[float64]
    effort: sequence[float64]


def main():
    args = sys.argv[1:]
    domain = int(args[0]) if len(args) > 0 else 0
    prefix = args[1] if len(args) > 1 else "hand"
    finger = args[2] if len(args) > 2 else "thumb"
    which = args[3] if len(args) > 3 else "actual"
    count = int(args[4]) if len(args) > 4 and args[4] else None
    seconds = float(args[5]) if len(args) > 5 and args[5] else None
    participant = DomainParticipant(domain)
    # ROS 2 topic /hand/<prefix>/<finger>/joint_states/<which> is DDS topic rt/… .
    topic = Topic(participant, f"rt/hand/{prefix}/{finger}/joint_states/{which}", JointState)
    reader = DataReader(participant, topic, qos=Qos(Policy.Reliability.Reliable(1_000_000_000)))
    print(f"subscribed to /hand/{prefix}/{finger}/joint_states/{which} on domain {domain}",
          file=sys.stderr, flush=True)
    start, n, matched = time.monotonic(), 0, False
    while (count is None or n < count) and (seconds is None or time.monotonic() - start < seconds):
        if not matched and reader.get_matched_publications():
            matched = True
            print(f"matched the publisher after {time.monotonic() - start:.1f} s",
                  file=sys.stderr, flush=True)
        for s in reader.take(100):
            if not isinstance(s, JointState):
                continue  # the writer left (an invalid sample carries no data)
            n += 1
            k = s.header.frame_id.removeprefix("k=")
            print(json.dumps({
                "k": int(k), "stamp_ns": s.header.stamp.sec * 1_000_000_000 + s.header.stamp.nanosec,
                "name": list(s.name), "position": list(s.position),
                "velocity": list(s.velocity), "effort": list(s.effort),
            }), flush=True)
        time.sleep(0.005)
    print(f"received {n}", file=sys.stderr, flush=True)


if __name__ == "__main__":
    main()
