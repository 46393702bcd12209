"""The sample layouts of hand's streams as ctypes structures, for the official `iceoryx2`
Python package (0.10). Layouts, units and sentinels: docs/messages.md (checked against the
Rust types by shared/tests/messages.rs; python/test_layouts.py checks these against it).

Services are `<prefix>/<finger>/<stream>`; open them (never create them: the set owns them):

    import iceoryx2 as iox2, hand_msgs as hm
    node = iox2.NodeBuilder.new().create(iox2.ServiceType.Ipc)
    svc = hm.open_stream(node, "hand", "thumb", "state")
"""

import ctypes

LAYOUT_VERSION = 3
MAX_JOINTS = 4
MAX_PREVIEW = 128
MAX_CHANNELS = 24
#: `StateSample.command_seq` of the initial state (and of a state sent again).
NO_COMMAND = 2**64 - 1

_f64 = ctypes.c_double
_u64 = ctypes.c_uint64
_u32 = ctypes.c_uint32


def _named(name):
    """Give a structure the iceoryx2 type name of its Rust twin."""

    def wrap(cls):
        cls.type_name = staticmethod(lambda: f"hand::v{LAYOUT_VERSION}::{name}")
        return cls

    return wrap


@_named("Stamp")
class Stamp(ctypes.Structure):
    """The user header of every sample."""

    _fields_ = [("seq", _u64), ("published_ns", _u64)]


@_named("RefPoint")
class RefPoint(ctypes.Structure):
    _fields_ = [("q", _f64 * MAX_JOINTS), ("qd", _f64 * MAX_JOINTS), ("qdd", _f64 * MAX_JOINTS)]


@_named("ReferenceSample")
class ReferenceSample(ctypes.Structure):
    _fields_ = [
        ("k", _u64),
        ("t", _f64),
        ("joints", _u32),
        ("points", _u32),
        ("scheduled_ns", _u64),
        ("deadline_misses", _u64),
        ("last_k", _u64),
        ("spacing", _f64),
        ("tf", _f64),
        ("z_final", RefPoint),
        ("preview", RefPoint * MAX_PREVIEW),
    ]


@_named("StateSample")
class StateSample(ctypes.Structure):
    _fields_ = [
        ("k", _u64),
        ("t", _f64),
        ("joints", _u32),
        ("source", _u32),
        ("q", _f64 * MAX_JOINTS),
        ("qd", _f64 * MAX_JOINTS),
        ("command_seq", _u64),
        ("origin_ns", _u64),
        ("commands_lost", _u64),
        ("command_received_ns", _u64),
        ("commands_rejected", _u64),
    ]


@_named("CommandSample")
class CommandSample(ctypes.Structure):
    _fields_ = [
        ("k", _u64),
        ("t", _f64),
        ("joints", _u32),
        ("flags", _u32),
        ("tau", _f64 * MAX_JOINTS),
        ("reference_seq", _u64),
        ("state_seq", _u64),
        ("origin_ns", _u64),
        ("received_ns", _u64),
        ("abscissa", _f64),
        ("residual", _f64),
        ("solve_ns", _u64),
        ("cold_start", _u32),
        ("newton_iterations", _u32),
        ("deadline_misses", _u64),
        ("references_lost", _u64),
        ("states_lost", _u64),
        ("references_rejected", _u64),
        ("states_rejected", _u64),
    ]


@_named("ServoSample")
class ServoSample(ctypes.Structure):
    _fields_ = [
        ("frame", _u64),
        ("k", _u64),
        ("channels", _u32),
        ("output", _u32),
        ("channel", _u32 * MAX_CHANNELS),
        ("pulse_us", _f64 * MAX_CHANNELS),
        ("excess_us", _f64 * MAX_CHANNELS),
        ("write_started_ns", _u64),
        ("write_done_ns", _u64),
        ("serial_failures", _u64),
    ]


#: The payload type of each stream.
STREAMS = {
    "reference": ReferenceSample,
    "state": StateSample,
    "command": CommandSample,
    "servo": ServoSample,
}


def open_stream(node, prefix, finger, stream):
    """Open (never create) the publish-subscribe service of a stream of a running set."""
    import iceoryx2 as iox2

    name = iox2.ServiceName.new(f"{prefix}/{finger}/{stream}")
    return (
        node.service_builder(name)
        .publish_subscribe(STREAMS[stream])
        .user_header(Stamp)
        .open()
    )


def open_events(node, prefix, finger, stream):
    """Open the event service paired with a stream (its publisher notifies after each sample)."""
    import iceoryx2 as iox2

    return node.service_builder(iox2.ServiceName.new(f"{prefix}/{finger}/{stream}")).event().open()
