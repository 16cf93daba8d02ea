"""The people of a simulation behind the ``Pedestrians`` protocol: the replay."""

import numpy as np
import pytest

from planner.sim import scenes
from planner.sim.pedestrians import Pedestrians, ReplayPedestrians


@pytest.fixture(scope="module")
def crowd():
    return scenes.sidewalk(seed=0).crowd


def test_replay_is_the_recording(crowd):
    peds = ReplayPedestrians(crowd)
    assert isinstance(peds, Pedestrians)
    peds.reset(20.0)
    for k in range(40):
        ids, poses, vel = peds.state()
        index, want_poses, want_vel = crowd.state(20.0 + 0.1 * k)
        np.testing.assert_array_equal(ids, crowd.ids[index])
        np.testing.assert_array_equal(poses, want_poses)
        np.testing.assert_array_equal(vel, want_vel)
        peds.step(0.1, np.zeros(2), np.zeros(2))  # the robot is ignored
    with pytest.raises(ValueError, match="^dt must be finite"):
        peds.step(np.nan, None, None)


def test_max_present_is_the_most_at_once(crowd):
    peds = ReplayPedestrians(crowd)
    for t0, t1 in ((0.0, 5.0), (20.0, 40.0), (10.0, 10.0), (0.0, crowd.t_last)):
        counts = [len(crowd.state(0.1 * k)[0]) for k in range(crowd.tick(t0), crowd.tick(t1) + 1)]
        assert peds.max_present(t0, t1) == max(counts)
    assert peds.max_present(crowd.t_last + 10.0, crowd.t_last + 20.0) == 0
