"""The shared robot config schema and the Point2 field type: one check, every kind."""

import pytest
from pydantic import ValidationError

from experiments.kinds.mission import MissionConfig, MissionRobot
from experiments.kinds.negotiate import NegotiateConfig, NegotiateRobot
from experiments.kinds.team_mission.schema import TeamRobot
from experiments.robot_schema import RobotConfig, check_team


@pytest.mark.parametrize("model, extra", [(NegotiateRobot, {"speed": 1.0}), (MissionRobot, {"type": "ugv"}),
                                          (TeamRobot, {"speed": 1.0, "energy_per_m": 10.0})])
@pytest.mark.parametrize("bad", [[1.0], [1.0, 2.0, 3.0], [1.0, float("nan")], [True, 1.0]])
def test_every_kind_refuses_a_bad_position_the_same_way(model, extra, bad):
    assert issubclass(model, RobotConfig)
    with pytest.raises(ValidationError, match="position"):
        model(name="a", position=bad, **extra)
    assert model(name="a", position=[1, 2], **extra).position == [1.0, 2.0]


def test_team_checks_name_the_repeats_and_the_minimum():
    robots = [RobotConfig(name="a", position=[1, 1]), RobotConfig(name="a", position=[2, 2])]
    with pytest.raises(ValueError, match=r"robot names must be distinct.*repeated: \['a'\]"):
        check_team(robots)
    with pytest.raises(ValueError, match="a negotiation needs at least 2 robots, got 1"):
        check_team(robots[:1], minimum=2, why="a negotiation")
    with pytest.raises(ValidationError, match="distinct"):
        MissionConfig(robots=[{"name": "a", "type": "ugv", "position": [2, 2]},
                              {"name": "a", "type": "scout", "position": [3, 3]}])
    with pytest.raises(ValidationError, match="off the 20 x 20 m map"):
        MissionConfig(robots=[{"name": "a", "type": "ugv", "position": [30, 2]}])


def test_shared_fields_keep_each_kinds_bounds():
    with pytest.raises(ValidationError, match="payload"):          # agents.Robot needs a payload > 0
        NegotiateRobot(name="a", position=[0, 0], speed=1.0, payload=0.0)
    assert MissionRobot(name="a", type="ugv", position=[1, 1], payload=0.0).payload == 0.0
    with pytest.raises(ValidationError, match="speed"):            # required for a negotiator
        NegotiateRobot(name="a", position=[0, 0])
    assert NegotiateConfig().robots[0].speed == 2.0
