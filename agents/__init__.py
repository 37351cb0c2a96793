"""The negotiation-side robot: its private capabilities (``Robot``), a team's measured
capabilities (``Capabilities``), the utility of a sub-task (``evaluate_part``), the built-in
negotiator, and the skills registry with the skills' measured figures."""
from agents.robot import Robot  # noqa: F401
from agents.utility import Evaluation, PartStats, evaluate_part  # noqa: F401
from agents.negotiator import Negotiator, NegotiatorConfig  # noqa: F401
from agents.skill_registry import SKILLS, SkillFigure, SkillSpec, register_skill, resolve_figure, figure_from_run  # noqa: F401,E501
from agents.capabilities import Capabilities, Locomotion, Sensing, capabilities_from_config  # noqa: F401
