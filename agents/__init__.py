"""The negotiation-side robot: its private capabilities (``Robot``, the one record), a team's
robots built from measured capabilities (``robot_from_capabilities``), the utility of a sub-task (``evaluate_part``), the built-in
negotiator, and the skills registry with the skills' measured figures."""
from agents.robot import TERRAINS, Robot, terrain_skill  # noqa: F401
from agents.utility import Evaluation, PartStats, evaluate_part  # noqa: F401
from agents.negotiator import Negotiator, NegotiatorConfig  # noqa: F401
from agents.skill_registry import SKILLS, SkillFigure, SkillSpec, register_skill, resolve_figure, figure_from_run  # noqa: F401,E501
from agents.capabilities import (capabilities_from_config, capabilities_record, robot_from_capabilities,  # noqa: F401
                                 skill_blind)
