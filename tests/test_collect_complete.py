"""No lost samples: a recording stopped right after its protocol ends holds every sample, every time.

collect() runs plant_sim (lockstep), the excitation node and a recorder as
processes and stops them the moment the excitation is done (the order a demo
or a user's script uses). Once in about 14 recordings that used to lose the
bag's tail without an error; the plant now exits only when the recorder has
acknowledged every sample, and learn checks each episode against the protocol.
"""

import logging
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from symrl_learning.core.narx import split_episodes
from symrl_learning.io.bags import read_custom_data, read_measurements
from symrl_learning.pipeline.collect import collect
from symrl_learning.pipeline.data import check_episodes

RUNS = 30
AT_ONCE = 3  # recordings running together (each in a namespace of its own): a busier machine, a shorter test
PROTOCOL = """format: symrl.protocol/1
name: short_arm
plant: arm
seed: 3
segments:
  - {type: random_every_step, steps: 150}
  - {type: free_runs, steps: 40, u: 0.0, initial_states: [[0.5, 0.0], [2.0, 0.0]]}
"""


def test_every_recording_holds_every_sample(ros_domain, tmp_path):
    proto = tmp_path / "short.yaml"
    proto.write_text(PROTOCOL)
    want = [151, 41, 41]

    def record(i):
        ns = f"/rec{i % AT_ONCE}"
        physics = ["m=0.066"] if i == 0 else []  # one heavier arm: plant_sim takes collect's physics
        bag = collect(tmp_path / f"run{i}", "arm", proto, "short_arm", seed=i, namespace=ns, physics=physics)
        meas = read_measurements(bag, f"{ns}/measurement")
        custom = read_custom_data(bag)
        assert custom["episode_samples"] == "151,41,41"
        eps = split_episodes(meas.step, meas.y, meas.u_applied, str(bag))
        complete = check_episodes(bag, eps, custom["episode_samples"])
        # The last episode ends at its last step: nothing after it was lost.
        return i, complete, [len(e.y) for e in eps], int(meas.step[-1]), eps[-1].y

    with ThreadPoolExecutor(AT_ONCE) as pool:
        # Recordings i, i + 3, ... share a namespace, so they run one after another.
        lanes = [pool.submit(lambda lane: [record(i) for i in range(lane, RUNS, AT_ONCE)], lane)
                 for lane in range(AT_ONCE)]
        results = [r for lane in lanes for r in lane.result()]
    assert len(results) == RUNS
    bad = [r[:4] for r in results if r[1] is not True or r[3] != want[-1] - 1]
    assert bad == [], bad
    # The last free run (u = 0 from 2.0 rad) is the same on every nominal arm, and not on the heavier one.
    free = {i: y for i, *_, y in results}
    for i in range(2, RUNS):
        np.testing.assert_array_equal(free[i], free[1])
    assert np.max(np.abs(free[0] - free[1])) > 1e-3


def test_learn_names_a_recording_that_lost_its_tail(tmp_path, caplog):
    from symrl_learning.core.narx import Episode

    short = [Episode(np.zeros((n, 1)), np.zeros(n - 1), "b", 0) for n in (1, 151, 41, 17)]
    with caplog.at_level(logging.WARNING, logger="symrl_learning"):
        assert check_episodes("bag0", short, "151,41,41") is False
    assert "bag0: incomplete recording: 209 of 233 samples (episode 2 has 17 samples, the protocol gave 41)" in \
        caplog.text
    whole = [Episode(np.zeros((n, 1)), np.zeros(n - 1), "b", 0) for n in (1, 151, 41, 41)]
    assert check_episodes("bag0", whole, "151,41,41") is True  # the plant's own step 0 first is not the protocol's
    assert check_episodes("bag0", whole, None) is None
