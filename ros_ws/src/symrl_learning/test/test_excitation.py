"""Protocol files and the excitation node against a real plant_sim."""

import math
import textwrap
from pathlib import Path

import numpy as np
import pytest
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from symrl_msgs.msg import Command, Measurement

from symrl_learning.io.excitation_protocol import ExcitationProtocolError, load_protocol, parse_protocol
from symrl_learning.io.yamlfile import load_yaml_text
from symrl_learning.nodes.excitation import Excitation
from symrl_plants.heuristics import hopper_heuristic
from symrl_plants.plant_sim import PlantSim
from symrl_plants.specs import make_plant

CONFIG = Path(__file__).resolve().parents[1] / "config"


def test_paper_protocols_have_the_papers_sizes(tmp_path):
    from pathlib import Path

    import symrl_learning

    config = Path(symrl_learning.__file__).resolve().parents[1] / "config"
    if not config.is_dir():  # installed layout
        from ament_index_python.packages import get_package_share_directory

        config = Path(get_package_share_directory("symrl_learning")) / "config"
    arm = load_protocol(config / "protocol_arm.yaml")
    assert [e.steps for e in arm.episodes] == [600, 600] + [50] * 14
    starts = [e.reset[0] for e in arm.episodes[2:]]
    assert starts == pytest.approx([i * math.pi / 8 for i in range(1, 16) if i != 8])
    held = np.array(arm.episodes[1].inputs)
    assert np.all(held.reshape(30, 20) == held.reshape(30, 20)[:, :1])  # held 20 steps
    assert set(arm.episodes[0].inputs) <= set(range(-5, 6))
    # The short one (learning while controlling from nothing): the same three parts, 396 samples.
    short = load_protocol(config / "protocol_arm_short.yaml")
    assert [e.steps for e in short.episodes] == [99, 99] + [13] * 14
    assert sum(e.steps + 1 for e in short.episodes) == 396
    assert [e.reset for e in short.episodes[2:]] == [e.reset for e in arm.episodes[2:]]
    hopper = load_protocol(config / "protocol_hopper.yaml")
    assert [e.kind for e in hopper.episodes] == ["random_every_step", "random_held", "heuristic"]
    assert hopper.total_steps == 15000
    pendulum = load_protocol(config / "protocol_pendulum.yaml")
    assert pendulum.total_steps == 600 and pendulum.episodes[0].reset is None
    # The seed decides the inputs.
    assert load_protocol(config / "protocol_arm.yaml", seed=2).episodes[0].inputs != arm.episodes[0].inputs
    assert load_protocol(config / "protocol_arm.yaml").episodes[0].inputs == arm.episodes[0].inputs


@pytest.mark.parametrize(
    "doc,message",
    [
        ({"format": "nope"}, "field 'format'"),
        ({"format": "symrl.protocol/1", "name": "x", "plant": "arm", "actions": [0], "segments": []}, "segments"),
        (
            {"format": "symrl.protocol/1", "name": "x", "plant": "arm", "actions": [0],
             "segments": [{"type": "random_held", "steps": 10}]},
            "segments[0]: missing field 'hold'",
        ),
        (
            {"format": "symrl.protocol/1", "name": "x", "plant": "arm", "actions": [0],
             "segments": [{"type": "heuristic", "name": "magic", "steps": 3}]},
            "unknown heuristic 'magic'",
        ),
        (
            {"format": "symrl.protocol/1", "name": "x", "plant": "arm", "actions": [0],
             "segments": [{"type": "random_every_step", "steps": -3}]},
            "segments[0].steps: must be a positive integer",
        ),
        (
            {"format": "symrl.protocol/1", "name": "x", "plant": "arm", "actions": [0, "nan"],
             "segments": [{"type": "random_every_step", "steps": 3}]},
            "actions",
        ),
    ],
)
def test_bad_protocols_are_refused_naming_the_field(doc, message):
    with pytest.raises(ExcitationProtocolError, match=message.replace("[", r"\[").replace("]", r"\]")):
        parse_protocol(doc, "p.yaml")


def play(plant, protocol):
    """Each episode of a protocol on the pure plant: its states, row k the state at step k."""
    runs = []
    for ep in protocol.episodes:
        x = plant.check_state(plant.default_state if ep.reset in (None, "default") else ep.reset)
        history, states = [plant.output(x)], [x]
        for k in range(ep.steps):
            x = plant.step(x, plant.saturate(ep.input_for(k, plant.output_names, history)))
            history.append(plant.output(x))
            states.append(x)
        runs.append(np.array(states))
    return runs


@pytest.mark.parametrize("seed", [1, 2, 3, 4])
def test_centring_keeps_the_cart_on_its_track_while_random_forces_pump_the_pole(seed):
    protocol = load_protocol(CONFIG / "protocol_cartpole.yaml", seed)
    plant = make_plant("cartpole")
    runs = play(plant, protocol)
    states = np.concatenate(runs)
    assert len(states) == 1048 and np.abs(states[:, 0]).max() < 1.4  # never near the stops at 1.5 m
    assert np.ptp(states[:, 2]) > 2.0  # the pole swung, not just wobbled
    # Without the centring the same forces walk the cart into a stop.
    bare = load_yaml_text((CONFIG / "protocol_cartpole.yaml").read_text())
    for seg in bare["segments"]:
        seg.pop("centre", None)
    walked = np.concatenate(play(plant, parse_protocol(bare, "p.yaml", seed))[:2])
    assert np.abs(walked[:, 0]).max() == plant.track


def test_centring_is_pd_feedback_clipped_to_the_values():
    doc = {"format": "symrl.protocol/1", "name": "c", "plant": "cartpole", "segments": [
        {"type": "random_every_step", "steps": 3, "values": [-2.0, 2.0], "centre": {"output": "x", "gain": 10.0,
                                                                                  "damping": 1.0}}]}
    ep = parse_protocol(doc, "p.yaml").episodes[0]
    names = ("x", "theta")
    u0 = ep.inputs[0]
    assert ep.input_for(0, names, [np.array([0.0, 0.0])]) == u0  # at the centre, at rest: the drawn input
    # x = 0.01, moving at 0.01 / Ts = 0.2 m/s: the drawn input - 10 * 0.01 - 1.0 * 0.2.
    assert ep.input_for(1, names, [np.array([0.0, 0.0]), np.array([0.01, 0.0])]) == pytest.approx(
        ep.inputs[1] - 0.1 - 0.2)
    # x = 0.5, moving at 10 m/s: -5 - 10 beyond any drawn input, clipped to the values' range.
    assert ep.input_for(1, names, [np.array([0.0, 0.0]), np.array([0.5, 0.0])]) == -2.0
    with pytest.raises(ExcitationProtocolError, match="acts on output 'y'"):
        bad = dict(doc, segments=[dict(doc["segments"][0], centre={"output": "y", "gain": 1.0})])
        parse_protocol(bad, "p.yaml").episodes[0].input_for(0, names, [np.zeros(2)])


def test_a_random_segment_runs_once_from_each_of_its_initial_states():
    states = [[0.0, 0.0, 3.0, 0.0], [0.1, 0.0, 3.2, 0.5]]
    doc = {"format": "symrl.protocol/1", "name": "c", "plant": "cartpole", "segments": [
        {"type": "random_every_step", "steps": 5, "values": [-1, 1], "initial_states": states},
        {"type": "random_held", "steps": 6, "hold": 3, "initial_states": states[:1]}]}
    eps = parse_protocol(doc, "p.yaml", seed=3).episodes
    assert [ep.reset for ep in eps] == [tuple(states[0]), tuple(states[1]), tuple(states[0])]
    assert [ep.steps for ep in eps] == [5, 5, 6] and eps[0].inputs != eps[1].inputs  # fresh draws per run
    assert eps[2].inputs[:3] == (eps[2].inputs[0],) * 3
    doc["segments"][0]["reset"] = "default"
    with pytest.raises(ExcitationProtocolError, match="segments.0.: give reset or initial_states, not both"):
        parse_protocol(doc, "p.yaml")
    doc["segments"][0].pop("reset")
    doc["segments"][0]["initial_states"] = []
    with pytest.raises(ExcitationProtocolError, match="initial_states: must be a non-empty list"):
        parse_protocol(doc, "p.yaml")


@pytest.mark.parametrize("centre,message", [
    ({"output": "x", "gain": -1.0}, "gain and damping must be >= 0"),
    ({"output": "x", "gian": 1.0}, "unknown field(s) ['gian']"),
    ("x", "must be a mapping with 'output'"),
])
def test_bad_centring_is_refused_naming_the_field(centre, message):
    doc = {"format": "symrl.protocol/1", "name": "c", "plant": "cartpole",
           "segments": [{"type": "random_held", "steps": 3, "hold": 1, "centre": centre}]}
    with pytest.raises(ExcitationProtocolError) as err:
        parse_protocol(doc, "p.yaml")
    assert "segments[0].centre" in str(err.value) and message in str(err.value)
    doc["segments"] = [{"type": "free_runs", "steps": 3, "initial_states": [[0, 0, 0, 0]],
                        "centre": {"output": "x", "gain": 1.0}}]
    with pytest.raises(ExcitationProtocolError, match="a free run has a constant input"):
        parse_protocol(doc, "p.yaml")


def test_unreadable_protocol_names_the_file(tmp_path):
    with pytest.raises(ExcitationProtocolError, match="missing.yaml"):
        load_protocol(tmp_path / "missing.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("format: [unclosed")
    with pytest.raises(ExcitationProtocolError, match="not valid YAML"):
        load_protocol(bad)


class Listener(Node):
    def __init__(self, context):
        super().__init__("listener", context=context)
        self.meas, self.cmds = [], []
        self.create_subscription(Measurement, "measurement", self.meas.append, 1000)
        self.create_subscription(Command, "command", self.cmds.append, 1000)


def node_with(cls, context, **params):
    return cls(context=context, parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])


def run_graph(context, spin_until, nodes, excitation, timeout):
    executor = SingleThreadedExecutor(context=context)
    for n in nodes + [excitation]:
        executor.add_node(n)
    done = spin_until(executor, lambda: excitation.exit_code is not None, timeout)
    for _ in range(20):
        executor.spin_once(timeout_sec=0.01)
    executor.shutdown()
    return done


def episodes_of(measurements):
    """Split a measurement stream at step resets."""
    out = []
    for m in measurements:
        if m.step == 0 or not out:
            out.append([])
        out[-1].append(m)
    return out


def test_excitation_drives_lockstep_sim_exactly(rclpy_context, spin_until, tmp_path):
    proto = tmp_path / "p.yaml"
    proto.write_text(textwrap.dedent("""
        format: symrl.protocol/1
        name: small
        plant: hopper
        seed: 5
        actions: [-200, -100, 0, 100, 200]
        segments:
          - {type: random_every_step, steps: 40}
          - {type: random_held, steps: 30, hold: 7, reset: [1.0, 0.0, 0.0, 0.0]}
          - {type: heuristic, name: hopper_eq13, steps: 60}
    """))
    protocol = load_protocol(proto)
    sim = node_with(PlantSim, rclpy_context, plant="hopper", mode="lockstep", wait_for_subscribers=2)
    listener = Listener(rclpy_context)
    exc = node_with(Excitation, rclpy_context, protocol=str(proto), mode="lockstep")
    assert run_graph(rclpy_context, spin_until, [sim, listener], exc, 30.0)
    assert exc.exit_code == 0
    eps = episodes_of(listener.meas)
    # The plant's own first step 0 (published when the graph matched), then one per episode.
    eps = [e for e in eps if len(e) > 1]
    assert [len(e) for e in eps] == [41, 31, 61]
    hopper = make_plant("hopper")
    for ep, spec, x0 in zip(eps, protocol.episodes, [hopper.default_state, [1.0, 0, 0, 0], hopper.default_state]):
        if spec.inputs is not None:
            u = np.array(spec.inputs)
        else:  # replay eq. (13) on the measured outputs
            y1 = [m.y[0] for m in ep]
            u = np.array([hopper_heuristic(y1[k], y1[max(k - 1, 0)]) for k in range(spec.steps)])
        expected = hopper.simulate(x0, u)[:, [0, 2]]
        np.testing.assert_array_equal(np.array([m.y for m in ep]), expected)
        np.testing.assert_array_equal([m.u_applied for m in ep[1:]], u)
    assert {c.source for c in listener.cmds} == {"excitation"}
    assert all(c.action_index == [-200, -100, 0, 100, 200].index(c.u) for c in listener.cmds)


def test_excitation_reports_a_silent_plant(rclpy_context, spin_until, tmp_path):
    proto = tmp_path / "p.yaml"
    proto.write_text(
        "format: symrl.protocol/1\nname: s\nplant: arm\nactions: [0]\n"
        "segments: [{type: random_every_step, steps: 5}]\n"
    )
    exc = node_with(Excitation, rclpy_context, protocol=str(proto), timeout=0.5)
    assert run_graph(rclpy_context, spin_until, [], exc, 10.0)
    assert exc.exit_code == 1
