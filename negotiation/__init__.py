"""Negotiable tasks and the alternating-offers protocol: the task types (areas, perimeters,
foraging, target points, communication ranges, jobs) by name, the messages and ``Session`` /
``negotiate``, the omniscient planner used as a yardstick, random instances, and Rubinstein's
1-D bargain. The robots that negotiate are :class:`agents.Robot` with :class:`agents.Negotiator`.
"""
from negotiation.task import DiscreteTask, OfferError, Task  # noqa: F401
from negotiation.area import AreaTask  # noqa: F401
from negotiation.perimeter import PerimeterTask  # noqa: F401
from negotiation.foraging import ForagingTask  # noqa: F401
from negotiation.targets import TargetPointsTask  # noqa: F401
from negotiation.comm_range import CommRangeTask  # noqa: F401
from negotiation.jobs import JOB_KINDS, JobsTask  # noqa: F401
from negotiation.task_types import TASK_TYPES, make_task  # noqa: F401
from negotiation.messages import STATION, Message, MsgType, ProtocolError  # noqa: F401
from negotiation.protocol import NegotiationResult, Session, allocation_report, negotiate  # noqa: F401
from negotiation.planner import Plan, centralized_plan, min_makespan, plan_ratios  # noqa: F401
