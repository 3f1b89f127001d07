"""bag_io without a ROS graph: the bag format, three independent readers, errors.

Messages are serialized by rclpy (the same CDR bytes a subscription receives);
the readers under test use only what is embedded in the bag.
"""

import json
import math
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
import yaml
from ament_index_python.packages import get_package_share_directory
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rclpy.serialization import serialize_message
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import Reader
from symrl_msgs.msg import Command, Measurement

from symrl_learning.io import bags as bag_io
from symrl_learning.io.bags import BagError, BagWriter

MEAS_QOS = bag_io.make_qos(depth=10, reliability="reliable", durability="volatile")
CMD_QOS = bag_io.make_qos(history="keep_last", depth=1, liveliness=1)


def measurement(k, y, names=("y1", "y2"), u=0.25):
    msg = Measurement(step=k, names=list(names), y=[float(v) for v in y], u_applied=u)
    msg.header.stamp.sec, msg.header.stamp.nanosec = 100 + k, 2_000_000 * k
    return msg


def command(k, u):
    msg = Command(step=k, u=u, action_index=k % 3 - 1, source="excitation" if k % 2 else "policy")
    msg.header.stamp.sec, msg.header.stamp.nanosec = 200 + k, 7
    return msg


def installed_hash(msgtype):
    pkg, _, name = msgtype.split("/")
    path = Path(get_package_share_directory(pkg), "msg", name + ".json")
    hashes = json.loads(path.read_text())["type_hashes"]
    return next(h["hash_string"] for h in hashes if h["type_name"] == msgtype)


@pytest.fixture
def sample_bag(tmp_path):
    """A bag of 50 measurements (one NaN) and 20 commands; returns path, what was written."""
    rng = np.random.default_rng(0)
    ys = rng.normal(size=(50, 2))
    ys[7, 1] = math.nan
    meas = [serialize_message(measurement(k, ys[k])) for k in range(50)]
    cmds = [serialize_message(command(k, float(k) / 4)) for k in range(20)]
    path = tmp_path / "sample"
    with BagWriter(path, {"plant": "hopper", "protocol": "hopper_paper"}) as bag:
        bag.add_topic("/measurement", "symrl_msgs/msg/Measurement", offered_qos=[MEAS_QOS])
        bag.add_topic("/command", "symrl_msgs/Command", offered_qos=[CMD_QOS])
        for k in range(50):
            bag.write("/measurement", 1_000_000_000 + 2_000_000 * k, meas[k])
            if k < 20:
                bag.write("/command", 1_000_000_001 + 2_000_000 * k, cmds[k])
        bag.flush()  # a chunk mid-bag must not disturb any reader
    return path, ys, meas, cmds


def test_message_definition_follows_rosbag2_and_hashes_like_ros():
    text = bag_io.message_definition("symrl_msgs/Measurement")
    own = Path(get_package_share_directory("symrl_msgs"), "msg", "Measurement.msg").read_text()
    assert text.startswith(own)
    sep = "\n" + "=" * 80 + "\n"
    parts = text.split(sep)
    assert [p.splitlines()[0] for p in parts[1:]] == [
        "MSG: std_msgs/Header",
        "MSG: builtin_interfaces/Time",
    ]
    for msgtype in ("symrl_msgs/msg/Measurement", "symrl_msgs/msg/Command"):
        got = bag_io.type_hash(msgtype, bag_io.message_definition(msgtype))
        assert got == installed_hash(msgtype)


def test_rosbags_reader_and_metadata(sample_bag):
    path, _, meas, cmds = sample_bag
    info = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["version"] == 9 and info["storage_identifier"] == "mcap"
    assert info["message_count"] == 70
    assert info["custom_data"] == {"plant": "hopper", "protocol": "hopper_paper"}
    topics = {t["topic_metadata"]["name"]: t for t in info["topics_with_message_count"]}
    assert topics["/command"]["topic_metadata"]["offered_qos_profiles"][0]["depth"] == 1
    assert topics["/measurement"]["message_count"] == 50
    with Reader(path) as reader:
        conns = {c.topic: c for c in reader.connections}
        for topic, msgtype in (
            ("/measurement", bag_io.MEASUREMENT_TYPE),
            ("/command", bag_io.COMMAND_TYPE),
        ):
            conn = conns[topic]
            assert conn.msgtype == msgtype
            assert conn.msgdef.data == bag_io.message_definition(msgtype)
            assert conn.digest == installed_hash(msgtype)
            assert conn.ext.serialization_format == "cdr"
        assert conns["/measurement"].ext.offered_qos_profiles == [MEAS_QOS]
        assert conns["/command"].ext.offered_qos_profiles == [CMD_QOS]
        raw = [bytes(d) for c, _, d in reader.messages(connections=[conns["/measurement"]])]
        assert raw == meas  # stored byte for byte
        raw = [bytes(d) for c, _, d in reader.messages(connections=[conns["/command"]])]
        assert raw == cmds


def test_anyreader_decodes_from_the_embedded_schema(sample_bag):
    path, ys, _, _ = sample_bag
    with AnyReader([path]) as reader:
        decoded = [reader.deserialize(d, c.msgtype) for c, _, d in reader.messages()]
    meas = [m for m in decoded if hasattr(m, "y")]
    np.testing.assert_array_equal([m.y for m in meas], ys)
    assert [m.step for m in meas] == list(range(50))
    assert sum(1 for m in decoded if hasattr(m, "source")) == 20


def test_plain_mcap_reader_with_mcap_ros2(sample_bag):
    path, ys, _, _ = sample_bag
    with open(path / "sample.mcap", "rb") as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        assert {s.name: s.encoding for s in summary.schemas.values()} == {
            bag_io.MEASUREMENT_TYPE: "ros2msg",
            bag_io.COMMAND_TYPE: "ros2msg",
        }
        for channel in summary.channels.values():
            assert channel.message_encoding == "cdr"
            qos = yaml.safe_load(channel.metadata["offered_qos_profiles"])
            assert qos[0]["reliability"] == "reliable" and qos[0]["history"] == "keep_last"
        got = {"/measurement": [], "/command": []}
        for _, channel, message, msg in reader.iter_decoded_messages():
            got[channel.topic].append((message.log_time, msg))
        (meta,) = list(reader.iter_metadata())
    assert meta.name == "rosbag2"
    inner = yaml.safe_load(meta.metadata["serialized_metadata"])
    assert inner["custom_data"]["plant"] == "hopper"
    np.testing.assert_array_equal([list(m.y) for _, m in got["/measurement"]], ys)
    assert [t for t, _ in got["/measurement"]] == [1_000_000_000 + 2_000_000 * k for k in range(50)]
    assert [m.source for _, m in got["/command"]][:2] == ["policy", "excitation"]


def test_read_measurements_and_commands(sample_bag):
    path, ys, _, _ = sample_bag
    m = bag_io.read_measurements(path)
    assert m.names == ("y1", "y2") and len(m) == 50 and m.topic == "/measurement"
    assert m.step.dtype == np.uint64 and np.array_equal(m.step, np.arange(50))
    np.testing.assert_array_equal(m.y, ys)  # the NaN is kept, not an error
    assert math.isnan(m.y[7, 1])
    np.testing.assert_array_equal(m.u_applied, np.full(50, 0.25))
    np.testing.assert_allclose(m.stamp, 100 + np.arange(50) * 1.002, rtol=0, atol=1e-9)
    np.testing.assert_allclose(m.t_recv, 1.0 + 0.002 * np.arange(50), rtol=0, atol=1e-9)

    c = bag_io.read_commands(path, "command")  # a relative name means /command
    assert c.step.dtype == np.uint64 and np.array_equal(c.step, np.arange(20))
    np.testing.assert_array_equal(c.u, np.arange(20) / 4)
    assert c.action_index.dtype == np.int32 and list(c.action_index[:3]) == [-1, 0, 1]
    assert c.source[:2] == ("policy", "excitation") and len(c.source) == 20
    np.testing.assert_allclose(c.stamp, 200 + np.arange(20) + 7e-9, atol=1e-9)


def test_custom_data_round_trip(sample_bag, tmp_path):
    path, *_ = sample_bag
    assert bag_io.read_custom_data(path) == {"plant": "hopper", "protocol": "hopper_paper"}
    with BagWriter(tmp_path / "plain") as bag:
        bag.add_topic("/measurement", bag_io.MEASUREMENT_TYPE)
    assert bag_io.read_custom_data(tmp_path / "plain") == {}
    empty = bag_io.read_measurements(tmp_path / "plain")  # a topic with no messages
    assert len(empty) == 0 and empty.y.shape == (0, 0) and empty.names == ()
    with pytest.raises(BagError, match="string"):
        BagWriter(tmp_path / "bad", {"seed": 3})


def test_refuses_to_overwrite(tmp_path, sample_bag):
    path, *_ = sample_bag
    before = sorted(p.name for p in path.iterdir())
    with pytest.raises(BagError, match=f"{path}.*exists"):
        BagWriter(path)
    assert sorted(p.name for p in path.iterdir()) == before
    (tmp_path / "a_file").write_text("keep me")
    with pytest.raises(BagError, match="exists"):
        BagWriter(tmp_path / "a_file")
    assert (tmp_path / "a_file").read_text() == "keep me"


def test_unwritable_path(tmp_path):
    (tmp_path / "plain_file").write_text("")
    target = tmp_path / "plain_file" / "bag"
    with pytest.raises(BagError, match=f"{target}.*not a directory") as err:
        BagWriter(target)
    assert isinstance(err.value, OSError) and isinstance(err.value, ValueError)
    with pytest.raises(BagError, match="/proc/symrl_bag"):  # read-only, even for root
        BagWriter("/proc/symrl_bag")


FULL_DISK_CHILD = textwrap.dedent(
    """
    import resource, signal, sys
    from rclpy.serialization import serialize_message
    from symrl_msgs.msg import Measurement
    from symrl_learning.io.bags import BagError, BagWriter
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)   # EFBIG instead of a kill
    resource.setrlimit(resource.RLIMIT_FSIZE, (300_000, 300_000))
    data = serialize_message(Measurement(step=1, names=["y"] * 100, y=[0.5] * 1000))
    bag = BagWriter(sys.argv[1])
    bag.add_topic("/measurement", "symrl_msgs/msg/Measurement")
    try:
        for k in range(1000):
            bag.write("/measurement", k, data)
        bag.close()
    except BagError as err:
        print(err)
        sys.exit(3)
    """
)


def test_full_disk_is_a_clear_error(tmp_path):
    """A file-size limit stands in for a full disk: the same OSError path."""
    target = tmp_path / "full"
    proc = subprocess.run(
        [sys.executable, "-c", FULL_DISK_CHILD, str(target)],
        capture_output=True, text=True, timeout=60, env=os.environ.copy(),
    )
    assert proc.returncode == 3, proc.stderr
    assert str(target) in proc.stdout and "File too large" in proc.stdout
    with pytest.raises(BagError, match="incomplete"):  # never looks finished
        bag_io.read_measurements(target)


def test_read_errors_name_bag_and_topic(tmp_path, sample_bag):
    path, *_ = sample_bag
    with pytest.raises(BagError, match=f"bag {tmp_path / 'nope'}: does not exist"):
        bag_io.read_measurements(tmp_path / "nope")
    with pytest.raises(BagError, match=f"bag {path}: no topic /meas; it has: /command .*/measurement"):
        bag_io.read_measurements(path, "/meas")
    wrong_type = f"bag {path}: topic /measurement has type .*Measurement, expected .*Command"
    with pytest.raises(BagError, match=wrong_type):
        bag_io.read_commands(path, "/measurement")
    (tmp_path / "half").mkdir()
    with pytest.raises(BagError, match="half: no metadata.yaml"):
        bag_io.read_measurements(tmp_path / "half")

    mixed = tmp_path / "mixed"
    with BagWriter(mixed) as bag:
        bag.add_topic("/measurement", bag_io.MEASUREMENT_TYPE)
        bag.write("/measurement", 1, serialize_message(measurement(0, [1.0, 2.0])))
        bag.write("/measurement", 2, serialize_message(measurement(1, [1.0], names=("alpha",))))
    mixed_names = r"mixed: topic /measurement: message 1 \(step 1\) has names \['alpha'\]"
    with pytest.raises(BagError, match=mixed_names):
        bag_io.read_measurements(mixed)


def test_writer_misuse(tmp_path):
    with BagWriter(tmp_path / "b") as bag:
        with pytest.raises(BagError, match="never added"):
            bag.write("/x", 0, b"")
        bag.add_topic("/x", bag_io.COMMAND_TYPE)
        with pytest.raises(BagError, match="added already"):
            bag.add_topic("/x", bag_io.COMMAND_TYPE)
        with pytest.raises(BagError, match="no_pkg"):
            bag.add_topic("/y", "no_pkg/msg/Nothing")
    with pytest.raises(BagError, match="after the bag was closed"):
        bag.write("/x", 0, b"")
