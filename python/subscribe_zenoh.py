"""Print the states a `hand gateway` publishes, from any machine that reaches it, through the
official Zenoh package (`pip install eclipse-zenoh`):

    python subscribe_zenoh.py [ENDPOINT] [PREFIX] [FINGER] [N]

(defaults: tcp/127.0.0.1:7447 hand thumb, until Ctrl-C; with N, exit after N states). Each
state is printed as one JSON object keyed by the columns of `state.csv`. The decoding follows
docs/gateway.md byte by byte and uses nothing of hand's."""

import json
import struct
import sys
import threading

import zenoh

HEADER = struct.Struct("<4sHBBIIQ")  # magic, version, stream, count, rate, reserved, sent
STREAMS = {0: "reference", 1: "state", 2: "command", 3: "servo"}
SOURCES = {0: "simulated", 1: "estimated", 2: "measured"}


def state_columns(n):
    """The columns of a state message with n joints, each (name, struct code)."""
    fixed = [
        ("seq", "Q"), ("published_ns", "Q"), ("recorded_ns", "Q"), ("k", "Q"), ("t", "d"),
        ("source", "Q"), ("command_seq", "q"), ("origin_ns", "Q"), ("commands_lost", "Q"),
        ("command_received_ns", "Q"),
    ]
    joints = [(f"q{j}", "d") for j in range(1, n + 1)] + [(f"qd{j}", "d") for j in range(1, n + 1)]
    return fixed + joints + [("commands_rejected", "Q")]


def decode_state(payload):
    """A state message as a dict of its columns, with the header's fields."""
    magic, version, stream, count, rate, _, sent_before = HEADER.unpack_from(payload, 0)
    if magic != b"hand" or version != 1:
        raise ValueError(f"not the gateway's layout (magic {magic!r}, version {version})")
    if STREAMS.get(stream) != "state":
        raise ValueError(f"stream {stream} is not a state")
    cols = state_columns(count)
    body = struct.Struct("<" + "".join(code for _, code in cols))
    if len(payload) != HEADER.size + body.size:
        raise ValueError(f"{len(payload)} bytes, expected {HEADER.size + body.size}")
    values = dict(zip((name for name, _ in cols), body.unpack_from(payload, HEADER.size)))
    values["source"] = SOURCES.get(values["source"], "unknown")
    values["rate_hz"] = rate
    values["sent_before"] = sent_before
    return values


def main():
    endpoint = sys.argv[1] if len(sys.argv) > 1 else "tcp/127.0.0.1:7447"
    prefix = sys.argv[2] if len(sys.argv) > 2 else "hand"
    finger = sys.argv[3] if len(sys.argv) > 3 else "thumb"
    count = int(sys.argv[4]) if len(sys.argv) > 4 else None
    conf = zenoh.Config()
    conf.insert_json5("mode", '"client"')
    conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    done = threading.Event()
    seen = [0]

    def on_sample(sample):
        if done.is_set():
            return
        print(json.dumps(decode_state(sample.payload.to_bytes())), flush=True)
        seen[0] += 1
        if count is not None and seen[0] >= count:
            done.set()

    with zenoh.open(conf) as session:
        key = f"hand/{prefix}/{finger}/state"
        subscriber = session.declare_subscriber(key, on_sample)
        print(f"subscribed to {key}", file=sys.stderr, flush=True)
        try:
            done.wait()
        except KeyboardInterrupt:
            pass
        subscriber.undeclare()


if __name__ == "__main__":
    main()
