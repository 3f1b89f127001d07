"""Framing, CRC, messages and the streaming parser (pure, no I/O)."""

import math
import pathlib
import random
import struct

import pytest

from symrl_pendulum_driver import protocol as p

README = pathlib.Path(__file__).resolve().parents[1] / "README.md"

# The README's test vectors: what a firmware author checks an implementation against.
VECTORS = [
    ("HELLO v1, seq 0", p.MsgType.HELLO, 0, p.Hello().pack(), "a5 5a 01 fe 01 00 00 01 db dd"),
    (
        "CONFIG 50 ms / 100 ms / [-5, 5] V, seq 1",
        p.MsgType.CONFIG,
        1,
        p.Config(50000, 100000, -5.0, 5.0).pack(),
        "a5 5a 10 ef 02 01 00 50 c3 00 00 a0 86 01 00 00 00 a0 c0 00 00 a0 40 86 b7",
    ),
    ("START, seq 2", p.MsgType.START, 2, b"", "a5 5a 00 ff 03 02 00 9d 65"),
    ("SETPOINT 2.5 V latched, seq 3", p.MsgType.SETPOINT, 3, p.Setpoint(2.5).pack(), "a5 5a 05 fa 05 03 00 00 00 20 40 00 8e c3"),
    (
        "SETPOINT 0 V immediate, seq 4",
        p.MsgType.SETPOINT,
        4,
        p.Setpoint(0.0, p.SetpointMode.IMMEDIATE).pack(),
        "a5 5a 05 fa 05 04 00 00 00 00 00 01 e1 41",
    ),
    ("ACK of START seq 2, OK, seq 1", p.MsgType.ACK, 1, p.Ack(p.MsgType.START, 0, 2).pack(), "a5 5a 04 fb 83 01 00 03 00 02 00 da d4"),
    (
        "TELEMETRY sample 5, t 250000 us, count -1000, 2.0 V, LIMIT, setpoint seq 3, seq 7",
        p.MsgType.TELEMETRY,
        7,
        p.Telemetry(5, 250000, -1000, 2.0, p.Flags.LIMIT, 3, 0).pack(),
        "a5 5a 18 e7 90 07 00 05 00 00 00 90 d0 03 00 18 fc ff ff 00 00 00 40 02 00 03 00 00 00 00 00 fe 3e",
    ),
    (
        "HELLO_ACK v1, fw 1, 2000 counts, 5 V, symrl-emulator, seq 0",
        p.MsgType.HELLO_ACK,
        0,
        p.HelloAck(1, 1, 2000, 5.0, "symrl-emulator").pack(),
        "a5 5a 1c e3 81 00 00 01 00 01 00 d0 07 00 00 00 00 a0 40 73 79 6d 72 6c 2d 65 6d 75 6c 61 74 6f 72 00 00 ef 3f",
    ),
]


def bitwise_crc(data: bytes) -> int:
    """The README's bitwise C version, line for line: the oracle a firmware author has."""
    crc = 0xFFFF
    for byte in data:
        crc ^= byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) & 0xFFFF if crc & 0x8000 else (crc << 1) & 0xFFFF
    return crc


def test_crc_check_value_and_independent_oracle():
    assert p.crc16_ccitt(b"123456789") == 0x29B1  # the catalogue check value of CRC-16/CCITT-FALSE
    assert p.crc16_ccitt(b"") == 0xFFFF
    rng = random.Random(1)
    for _ in range(200):
        data = bytes(rng.randrange(256) for _ in range(rng.randrange(80)))
        assert p.crc16_ccitt(data) == bitwise_crc(data)


@pytest.mark.parametrize("name,msg_type,seq,payload,expected", VECTORS, ids=[v[0] for v in VECTORS])
def test_vectors_encode_decode_and_appear_in_readme(name, msg_type, seq, payload, expected):
    frame = p.encode_frame(msg_type, seq, payload)
    assert frame.hex(" ") == expected
    (parsed,) = p.FrameParser().feed(frame)
    assert (parsed.type, parsed.seq, parsed.payload) == (msg_type, seq, payload)
    assert expected in README.read_text(), f"README lacks the test vector for {name}"


def test_messages_round_trip():
    msgs = [
        (p.MsgType.HELLO, p.Hello(1)),
        (p.MsgType.HELLO_ACK, p.HelloAck(1, 7, 4096, 12.0, "rig-A")),
        (p.MsgType.CONFIG, p.Config(20000, 60000, -3.0, 4.0)),
        (p.MsgType.SETPOINT, p.Setpoint(-1.5, p.SetpointMode.IMMEDIATE)),
        (p.MsgType.ACK, p.Ack(p.MsgType.CLEAR_ESTOP, p.Result.ESTOP_ENGAGED, 65535)),
        (p.MsgType.TELEMETRY, p.Telemetry(2**32 - 1, 2**32 - 1, -(2**31), -5.0, 0x1F, 0xFFFF, 65535)),
    ]
    for msg_type, msg in msgs:
        frame = p.Frame(msg_type, 0, msg.pack())
        assert p.decode(frame) == msg
    for empty in p.EMPTY_TYPES:
        assert p.decode(p.Frame(empty, 0, b"")) is None


def test_decode_names_what_is_wrong():
    with pytest.raises(p.ProtocolError, match="SETPOINT payload must be 5 bytes, got 4"):
        p.decode(p.Frame(p.MsgType.SETPOINT, 0, b"\0\0\0\0"))
    with pytest.raises(p.ProtocolError, match="unknown message type 0x42"):
        p.decode(p.Frame(0x42, 0, b""))
    with pytest.raises(p.ProtocolError, match="STOP payload must be 0 bytes"):
        p.decode(p.Frame(p.MsgType.STOP, 0, b"x"))


def test_encode_refuses_bad_arguments():
    with pytest.raises(ValueError, match="MAX_PAYLOAD"):
        p.encode_frame(p.MsgType.HELLO, 0, bytes(p.MAX_PAYLOAD + 1))
    with pytest.raises(ValueError, match="sequence"):
        p.encode_frame(p.MsgType.HELLO, 70000, b"")


def _frames(n, seed=0):
    rng = random.Random(seed)
    out = []
    for k in range(n):
        tel = p.Telemetry(k, 50000 * k, rng.randrange(-5000, 5000), rng.uniform(-5, 5), 0, k % 65535, 0)
        out.append(p.encode_frame(p.MsgType.TELEMETRY, k, tel.pack()))
    return out


def test_parser_byte_by_byte_and_in_one_chunk():
    frames = _frames(20)
    parser = p.FrameParser()
    got = []
    for byte in b"".join(frames):
        got += parser.feed(bytes([byte]))
    assert [f.seq for f in got] == list(range(20))
    assert parser.stats.garbage_bytes == 0 and parser.stats.crc_errors == 0
    assert [f.seq for f in p.FrameParser().feed(b"".join(frames))] == list(range(20))


def test_parser_counts_garbage_and_crc_errors_and_recovers():
    good = _frames(3)
    corrupted = bytearray(good[1])
    corrupted[12] ^= 0x01  # one bit in the payload
    parser = p.FrameParser()
    got = parser.feed(b"\x00\x11\x22" + good[0] + bytes(corrupted) + good[2] + b"\xa5")
    assert [f.seq for f in got] == [0, 2]
    assert parser.stats.crc_errors == 1
    # 3 leading bytes, then every byte of the corrupted frame is skipped one by one.
    assert parser.stats.garbage_bytes == 3 + len(corrupted)
    assert parser.pending == 1  # the trailing 0xA5 may start a frame


def test_parser_false_start_in_noise_does_not_swallow_a_good_frame():
    good = _frames(1)[0]
    # A start-of-frame with a valid-looking length in the noise, claiming 40 bytes.
    noise = p.SOF + bytes([40, 40 ^ 0xFF]) + b"\x90\x00"
    parser = p.FrameParser()
    got = parser.feed(noise + good)
    # The false start waits for 49 bytes; only the CRC check can reject it.
    got += parser.feed(_frames(2)[1])
    assert [f.seq for f in got] == [0, 1]
    assert parser.stats.crc_errors == 1


def test_parser_rejects_bad_length_check_at_once():
    good = _frames(1)[0]
    parser = p.FrameParser()
    got = parser.feed(p.SOF + bytes([10, 0x00]) + good)  # LEN^FF wrong: no wait at all
    assert [f.seq for f in got] == [0]
    assert parser.stats.length_errors == 1


def test_parser_truncated_frame_then_good_frames():
    a, b, c = _frames(3)
    parser = p.FrameParser()
    got = parser.feed(a[: len(a) // 2]) + parser.feed(b) + parser.feed(c)
    assert [f.seq for f in got] == [1, 2]
    assert parser.stats.crc_errors == 1


def test_parser_fuzz_never_raises_and_finds_intact_frames():
    rng = random.Random(7)
    frames = _frames(300, seed=3)
    stream = bytearray()
    for f in frames:
        if rng.random() < 0.3:
            stream += bytes(rng.randrange(256) for _ in range(rng.randrange(1, 40)))
        stream += f
    parser = p.FrameParser()
    got = []
    i = 0
    while i < len(stream):
        n = rng.randrange(1, 64)
        got += parser.feed(bytes(stream[i : i + n]))
        i += n
    # Garbage can in principle fake a frame only with a 2-byte SOF, a length check
    # and a CRC all right; every real frame must be found.
    assert {f.seq for f in got} >= set(range(300))
    # Pure noise: no exception, nearly everything counted as garbage.
    noise = bytes(rng.randrange(256) for _ in range(20000))
    parser = p.FrameParser()
    assert parser.feed(noise) == []
    assert parser.stats.garbage_bytes + parser.pending == len(noise)


def test_seq_tracker_counts_gaps_across_wrap_and_resyncs():
    t = p.SeqTracker()
    for seq in (65533, 65534, 65535, 0, 3, 4):
        t.observe(seq)
    assert t.lost == 2  # 1 and 2
    assert t.observe(0) == 0 and t.out_of_order == 1  # sender restarted
    assert t.observe(1) == 0 and t.lost == 2
    c = p.SeqCounter(65535)
    assert [c.next(), c.next()] == [65535, 0]


def test_layout_offsets_match_the_spec():
    frame = p.encode_frame(p.MsgType.SETPOINT, 0x1234, p.Setpoint(1.0).pack())
    assert frame[:2] == b"\xa5\x5a"
    assert frame[2] == 5 and frame[3] == 5 ^ 0xFF and frame[4] == p.MsgType.SETPOINT
    assert struct.unpack_from("<H", frame, 5)[0] == 0x1234
    assert struct.unpack_from("<f", frame, 7)[0] == 1.0
    assert struct.unpack_from("<H", frame, len(frame) - 2)[0] == p.crc16_ccitt(frame[2:-2])
    assert math.isclose(p.Telemetry.FORMAT.size, 24)
