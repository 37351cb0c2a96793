"""Typed messages of the negotiation protocol (slides Fig. 4) and protocol errors.

Only these travel between agents: a message carries its type, the sender's name, the round
and, for offers, a parameter array — never a robot's capabilities.

Message types: ``request`` (starter asks the team to negotiate), ``join`` / ``decline``
(accept / refuse to participate), ``offer`` (a split, see :mod:`negotiation.task`), ``accept``
/ ``reject`` (a reply to the current offer; in the bilateral case a reject followed by the
responder's offer is the slides' counter-offer), ``abort`` (a party leaves unilaterally),
``interrupt`` (from the command-and-control station, sender :data:`STATION`), and ``agree``
(the closing broadcast, sent by the protocol itself).
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

import numpy as np

__all__ = ["MsgType", "Message", "ProtocolError", "STATION"]

#: sender name of the command-and-control station
STATION = "station"


class MsgType(str, Enum):
    REQUEST = "request"
    JOIN = "join"
    DECLINE = "decline"
    OFFER = "offer"
    ACCEPT = "accept"
    REJECT = "reject"
    ABORT = "abort"
    INTERRUPT = "interrupt"
    AGREE = "agree"


@dataclass(frozen=True)
class Message:
    """One protocol message. ``offer`` only for OFFER; ``reason`` for ABORT/INTERRUPT/DECLINE."""

    type: MsgType
    sender: str
    offer: np.ndarray | None = None
    reason: str = ""

    def __post_init__(self) -> None:
        if self.type.__class__ is not MsgType:         # a member already is its own type
            try:
                t = MsgType(self.type)
            except ValueError:
                raise ProtocolError("bad_type", f"unknown message type {self.type!r}; allowed: "
                                    f"{[m.value for m in MsgType]}") from None
            object.__setattr__(self, "type", t)
        if self.sender.__class__ is not str and not isinstance(self.sender, str):
            raise ProtocolError("bad_sender", f"message sender must be a name (str), got {self.sender!r}")


class ProtocolError(ValueError):
    """A message the protocol refused. ``code``: unknown_sender, out_of_turn, bad_type,
    bad_sender, missing_offer, shape, nonfinite, bounds, constraint, agent_error, closed."""

    def __init__(self, code: str, message: str) -> None:
        super().__init__(message)
        self.code = code
