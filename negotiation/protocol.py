"""The alternating-offers protocol (slides Fig. 4), bilateral and multilateral.

:class:`Session` is the protocol level as a state machine that only sees messages; it can be
driven by any agents (the built-in EA :class:`agents.Negotiator`, a learned policy in the
PettingZoo environment, a test double). :func:`negotiate` runs a whole negotiation with
built-in (or given) agents and returns a :class:`NegotiationResult`.

Flow: the starter (seat 0) sends ``request``; every other party answers ``join`` (or
``decline``, which ends the negotiation). Then the bargaining loop: the proposer sends an
``offer`` (a whole split); every other party answers ``accept`` or ``reject``; when all accept
the protocol broadcasts ``agree`` and the offer is the allocation; otherwise the next seat
(cyclically) proposes. A *round* is one offer. Anyone may ``abort`` at any moment; the
command-and-control station may ``interrupt``; a round limit and a timeout while waiting for
a message end the negotiation too. Each end has a ``reason``: agreed, declined, abort,
interrupted, round_limit, timeout.

**More than two robots — multilateral rounds.** For R > 2 the proposer offers a split of the
whole task among all R and needs every other party's acceptance; the proposer rotates. We
chose this over successive bilateral splits because (a) in a bilateral split one robot would
have to bargain on behalf of a coalition whose private costs it does not know, which breaks
the "only offers travel" rule, (b) early bilateral splits lock in and cannot be repaired
later, and (c) every offer here is a disjoint cover by construction, so the result is one
part per robot (possibly empty) whatever happens. For R = 2 it is exactly Rubinstein's
alternating offers (a reject followed by the responder's offer is its counter-offer).

**Bad messages** never crash the others: an offer of the wrong length, with NaN/inf, out of
bounds or breaking the task's constraints, a message from a party not in the negotiation, or
one out of turn is refused with a :class:`~negotiation.messages.ProtocolError`, recorded in
``errors``, and ignored; a malformed offer still uses up the proposer's turn (so a broken
agent cannot stall the loop) and the next seat proposes. An agent that raises is recorded
(``agent_error``) and treated as aborting.

**Message count** counts point-to-point deliveries: a request, offer, agree or abort goes to
the R - 1 others; a join, decline, accept or reject goes to one party.

**Driving a session step by step** (e.g. from a turn-based environment where some seats are
learned policies)::

    s = Session(task, names, max_rounds=50)
    s.post(Message(MsgType.REQUEST, names[0]))
    for n in names[1:]:
        s.post(Message(MsgType.JOIN, n))
    bots = {i: Negotiator(robot_i, task, i, R, rng_i) for the built-in seats}
    while not s.done:
        (who, allowed), *_ = s.expecting()          # whose turn, and what it may send
        i = s.seat(who)
        if MsgType.OFFER in allowed:                 # i proposes a whole split (n_params(R),)
            x = policy_offer(i) if i not in bots else bots[i].propose()
            if s.post(Message(MsgType.OFFER, who, offer=x)):
                for j, b in bots.items():           # everybody else sees the offer
                    if j != i: b.observe(s.offer, i)
        else:                                        # i answers s.offer from s.proposer
            yes = policy_accept(i) if i not in bots else bots[i].respond(s.offer, s.proposer)
            s.post(Message(MsgType.ACCEPT if yes else MsgType.REJECT, who))
    s.reason, s.agreement, s.rounds, s.messages, s.errors

A seat's own evaluation of an offer is ``Negotiator.utility_of(offer)`` (value units, -inf when
unacceptable); ``post`` returns False for refused messages (see ``errors``), a refused offer
passes the turn on. ``negotiate`` below does exactly this with built-in agents.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import numpy as np

from agents.negotiator import Negotiator, NegotiatorConfig
from agents.robot import Robot
from agents.utility import PartStats, evaluate_part
from negotiation.messages import STATION, Message, MsgType
from negotiation.task import OfferError, Task

__all__ = ["Session", "NegotiationResult", "negotiate", "allocation_report"]

_OFFER, _ACCEPT, _REJECT = MsgType.OFFER, MsgType.ACCEPT, MsgType.REJECT


class Session:
    """Protocol state for one negotiation among ``parties`` (names; seat 0 starts).

    ``post(message)`` applies a message and returns True, or records a protocol error and
    returns False. ``expecting()`` says who may speak next and with what.
    """

    def __init__(self, task: Task, parties: Sequence[str], *, max_rounds: int = 200,
                 timeout_s: float | None = None, clock: Callable[[], float] = time.monotonic) -> None:
        parties = list(parties)
        if len(parties) < 2:
            raise ValueError(f"a negotiation needs at least 2 parties, got {len(parties)}")
        if len(set(parties)) != len(parties) or any(not isinstance(p, str) or not p for p in parties):
            raise ValueError(f"party names must be distinct non-empty strings, got {parties}")
        if STATION in parties:
            raise ValueError(f"{STATION!r} is reserved for the command-and-control station")
        if int(max_rounds) < 1:
            raise ValueError(f"max_rounds must be >= 1, got {max_rounds}")
        if timeout_s is not None and not (timeout_s > 0):
            raise ValueError(f"timeout_s must be > 0 or None, got {timeout_s}")
        task.n_params(len(parties))        # the task may refuse this many parties
        self.task = task
        self._seats = {name: i for i, name in enumerate(parties)}
        self._check = _offer_checker(task, len(parties))
        self.parties = parties
        self.R = len(parties)
        self.max_rounds = int(max_rounds)
        self.timeout_s = timeout_s
        self.clock = clock
        self.phase = "idle"                 # idle -> joining -> bargaining -> done
        self.rounds = 0
        self.proposer = 0
        self.offer: np.ndarray | None = None
        self.pending: set[int] = set()
        self.accepted: set[int] = set()
        self.reason: str | None = None
        self.detail = ""
        self.agreement: np.ndarray | None = None
        self.messages = 0
        self.log: list[dict] = []
        self.errors: list[dict] = []
        self._last = clock()

    # ------------------------------------------------------------------ state
    @property
    def done(self) -> bool:
        return self.phase == "done"

    @property
    def agreed(self) -> bool:
        return self.reason == "agreed"

    def seat(self, name: str) -> int:
        return self.parties.index(name)

    def expecting(self) -> list[tuple[str, tuple[MsgType, ...]]]:
        """Who may send what now (abort is always allowed to parties, interrupt to the station)."""
        if self.phase == "idle":
            return [(self.parties[0], (MsgType.REQUEST,))]
        if self.phase == "joining":
            return [(self.parties[s], (MsgType.JOIN, MsgType.DECLINE)) for s in sorted(self.pending)]
        if self.phase == "bargaining":
            if self.pending:
                return [(self.parties[s], (MsgType.ACCEPT, MsgType.REJECT)) for s in sorted(self.pending)]
            return [(self.parties[self.proposer], (MsgType.OFFER,))]
        return []

    def _finish(self, reason: str, detail: str = "") -> None:
        self.phase = "done"
        self.reason = reason
        self.detail = detail
        self.pending = set()

    def _error(self, code: str, msg: Message | None, text: str) -> bool:
        self.errors.append({"round": self.rounds, "sender": getattr(msg, "sender", None),
                            "type": getattr(getattr(msg, "type", None), "value", None), "code": code,
                            "message": text})
        return False

    def check_timeout(self) -> bool:
        """End with reason ``timeout`` when more than ``timeout_s`` passed since the last
        accepted message; returns True if the session is (now) over."""
        if not self.done and self.timeout_s is not None and self.clock() - self._last > self.timeout_s:
            self._finish("timeout", f"no message for more than {self.timeout_s} s")
        return self.done

    # ------------------------------------------------------------------ messages
    def post(self, msg: Message) -> bool:
        """Apply ``msg``; False (and an entry in ``errors``) when the protocol refuses it."""
        if msg.__class__ is not Message and not isinstance(msg, Message):
            return self._error("bad_type", None, f"not a Message: {type(msg).__name__}")
        if self.phase == "done" or (self.timeout_s is not None and self.check_timeout()):
            return self._error("closed", msg, f"negotiation already ended ({self.reason})")
        t = msg.type
        if self.phase == "bargaining":          # the common case first: the turn's own messages
            s = self._seats.get(msg.sender)
            pending = self.pending
            if pending:
                if (t is _ACCEPT or t is _REJECT) and s in pending:
                    self.messages += 1
                    if self.timeout_s is not None:
                        self._last = self.clock()
                    self.log.append({"round": self.rounds, "type": t._value_, "sender": msg.sender})
                    pending.discard(s)
                    if t is _ACCEPT:
                        self.accepted.add(s)
                    if not pending:
                        self._replies_in()
                    return True
            elif t is _OFFER and s == self.proposer:
                return self._offer(msg, s)
        # everything else, in the order of the checks that decide a refusal's code
        if t is MsgType.INTERRUPT:
            if msg.sender != STATION:
                return self._error("unknown_sender", msg, f"only {STATION!r} may interrupt, not {msg.sender!r}")
            self._accept_msg(msg, self.R)
            self._finish("interrupted", msg.reason)
            return True
        s = self._seats.get(msg.sender)
        if s is None:
            return self._error("unknown_sender", msg, f"{msg.sender!r} is not in this negotiation {self.parties}")
        if t is MsgType.ABORT:
            self._accept_msg(msg, self.R - 1)
            self._finish("abort", f"{msg.sender}: {msg.reason}")
            return True
        if t is MsgType.AGREE:
            return self._error("out_of_turn", msg, "agree is sent by the protocol, not by parties")
        # whose turn it is, the same rule as expecting() without building its list
        phase = self.phase
        if phase == "bargaining":
            if self.pending:
                ok = (t is MsgType.ACCEPT or t is MsgType.REJECT) and s in self.pending
            else:
                ok = t is MsgType.OFFER and s == self.proposer
        elif phase == "joining":
            ok = (t is MsgType.JOIN or t is MsgType.DECLINE) and s in self.pending
        else:                                   # idle
            ok = t is MsgType.REQUEST and s == 0
        if not ok:
            allowed = dict(self.expecting())
            want = ", ".join(f"{n}: {'/'.join(t.value for t in ts)}" for n, ts in allowed.items()) or "nothing"
            return self._error("out_of_turn", msg, f"{msg.type.value} from {msg.sender} not expected (expecting {want})")
        if t is MsgType.OFFER:
            return self._offer(msg, s)
        if t is MsgType.ACCEPT or t is MsgType.REJECT:
            self._accept_msg(msg, 1)
            self.pending.discard(s)
            if t is MsgType.ACCEPT:
                self.accepted.add(s)
            if not self.pending:
                self._replies_in()
        elif t is MsgType.JOIN:
            self._accept_msg(msg, 1)
            self.pending.discard(s)
            if not self.pending:
                self.phase = "bargaining"
        elif t is MsgType.REQUEST:
            self._accept_msg(msg, self.R - 1)
            self.phase = "joining"
            self.pending = set(range(1, self.R))
        else:                                   # DECLINE
            self._accept_msg(msg, 1)
            self._finish("declined", f"{msg.sender}: {msg.reason}")
        return True

    def _accept_msg(self, msg: Message, deliveries: int) -> None:
        self.messages += deliveries
        if self.timeout_s is not None:          # the clock only matters to the timeout
            self._last = self.clock()
        self.log.append({"round": self.rounds, "type": msg.type._value_, "sender": msg.sender})

    def _replies_in(self) -> None:
        """Every reply to the offer is in: agreement if all accepted, else the next turn."""
        if len(self.accepted) == self.R - 1:
            self.agreement = self.offer.copy()
            self.messages += self.R - 1         # the agree broadcast
            self.log.append({"round": self.rounds, "type": "agree", "sender": None})
            self._finish("agreed")
        else:
            self._next_turn()

    def _next_turn(self) -> None:
        if self.rounds >= self.max_rounds:
            self._finish("round_limit", f"no agreement after {self.rounds} rounds")
            return
        self.proposer = (self.proposer + 1) % self.R
        self.accepted = set()

    def _offer(self, msg: Message, s: int) -> bool:
        if msg.offer is None:
            code, text = "missing_offer", "offer message without parameters"
        else:
            try:
                x = self._check(msg.offer)
            except OfferError as exc:
                code, text = exc.code, str(exc)
            else:
                self._accept_msg(msg, self.R - 1)
                self.rounds += 1
                self.offer = x
                self.accepted = set()
                self.pending = set(range(self.R))
                self.pending.discard(s)
                return True
        # a malformed offer uses up the proposer's turn
        self._error(code, msg, text)
        self.messages += self.R - 1
        if self.timeout_s is not None:
            self._last = self.clock()
        self.rounds += 1
        self._next_turn()
        return False


#: offers of at most this many parameters are bounds-checked with Python floats (cheaper than
#: numpy's per-call overhead on a handful of values); longer ones with numpy
_SCALAR_CHECK_MAX = 32


def _offer_checker(task: Task, R: int) -> Callable[[Any], np.ndarray]:
    """``lambda x: task.validate(x, R)`` with the per-session work done once.

    An offer the fast path accepts (right shape, finite, inside the bounds computed here once,
    then the task's own constraints checked as ``validate`` checks them) is returned as
    ``validate`` returns it (``np.asarray(x, float)``: no copy of a float array). Anything else
    goes through ``task.validate`` itself, so every refusal keeps its code and message. A task
    that overrides ``validate`` is always checked by its own method.
    """
    validate = task.validate
    if type(task).validate is not Task.validate:
        return lambda x: validate(x, R)
    n = task.n_params(R)
    b = np.array(task.bounds(R), dtype=float)
    if b.shape != (n, 2):
        return lambda x: validate(x, R)
    shape = (n,)
    lo, hi = b[:, 0].copy(), b[:, 1].copy()
    lo_l, hi_l = lo.tolist(), hi.tolist()
    finite_bounds = bool(np.all(np.isfinite(b)))
    constraints = (task._check_constraints
                   if type(task)._check_constraints is not Task._check_constraints else None)
    scalar = n <= _SCALAR_CHECK_MAX
    isfinite = math.isfinite

    def check(x) -> np.ndarray:
        try:
            raw = x if isinstance(x, np.ndarray) else np.asarray(x)
        except (TypeError, ValueError, OverflowError):
            return validate(x, R)              # raises the shape error
        if raw.dtype.kind not in "iuf":        # bools, strings, objects, huge integers
            return validate(x, R)
        a = raw.astype(float, copy=False)
        if a.shape != shape:
            return validate(a, R)
        if scalar:
            for v, l, h in zip(a.tolist(), lo_l, hi_l):
                if not (l <= v <= h) or not (finite_bounds or isfinite(v)):
                    return validate(a, R)      # NaN/inf or out of bounds: raises its error
        elif not (np.all(np.isfinite(a)) and np.all((a >= lo) & (a <= hi))):
            return validate(a, R)
        if constraints is not None:
            constraints(a, R)
        return a

    return check


@dataclass
class NegotiationResult:
    """Outcome of :func:`negotiate`.

    agreed / reason / detail; rounds (offers made); messages (deliveries); wall_s; offer (the
    agreed split's parameters, else None); allocation: robot -> its part (task description);
    dims: robot -> dim of its part; utilities (value units), times_s, feasible: robot -> value
    (observer's evaluation with the private capabilities, for reporting only); history: one
    dict per round; errors: protocol errors.

    ``history`` from :func:`negotiate` without ``on_round`` is built when first read: the
    negotiation keeps each round's offer and claims, and the records (each robot's dim and
    utility of the round's offer, from :func:`allocation_report`) are computed on first access,
    the same values as when they are built round by round (all rounds' part stats in one call
    where the task declares ``rowwise_stats``). A result nobody reads the history of does not
    pay for it.
    """

    agreed: bool
    reason: str
    detail: str
    rounds: int
    messages: int
    wall_s: float
    offer: np.ndarray | None
    allocation: dict[str, Any]
    dims: dict[str, float]
    utilities: dict[str, float]
    times_s: dict[str, float]
    feasible: dict[str, bool]
    history: list[dict] = field(default_factory=list)
    errors: list[dict] = field(default_factory=list)

    def __getattr__(self, name: str) -> Any:
        # only reached when ``history`` is not built yet (see the class docstring)
        if name == "history":
            build = self.__dict__.pop("_build_history", None)
            if build is not None:
                self.__dict__["history"] = build()
                return self.__dict__["history"]
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")


def allocation_report(task: Task, robots: Sequence[Robot], offer) -> dict[str, dict]:
    """Per robot (seat order): part description, dim, utility, time (s), cost, feasible."""
    R = len(robots)
    X = np.atleast_2d(np.asarray(offer, dtype=float))
    out = {}
    for i, r in enumerate(robots):
        st = task.part_stats(X, R, i, r.position)
        ev = evaluate_part(r, st, task.deadline_s)
        out[r.name] = {"part": task.describe_part(X[0], R, i), "dim": float(st.dim[0]),
                       "utility": float(ev.utility[0]), "time_s": float(ev.time_s[0]),
                       "cost": float(r.cost_per_s * ev.time_s[0]), "feasible": bool(ev.feasible[0])}
    return out


def negotiate(task: Task, robots: Sequence[Robot], *, rng: np.random.Generator | int = 0,
              config: NegotiatorConfig | None = None, max_rounds: int = 200,
              timeout_s: float | None = None, agents: Sequence[Any] | None = None,
              interrupt: Callable[[int], str | None] | None = None,
              clock: Callable[[], float] = time.monotonic,
              on_round: Callable[[dict], None] | None = None) -> NegotiationResult:
    """Negotiate a split of ``task`` among ``robots`` (seat i = robots[i]; seat 0 starts).

    rng: generator or seed; each agent gets its own child generator. agents: optional
    replacements, one per seat (``None`` entries use the built-in :class:`Negotiator`); an agent
    has ``join() -> bool``, ``propose() -> offer``, ``respond(offer, sender_seat) -> bool`` and
    ``observe(offer, sender_seat)``; ``propose`` or ``respond`` may return
    ``Message(MsgType.ABORT, <any name>, reason=...)`` to leave (it is sent under the seat's own
    name: agents cannot speak for others). interrupt(round) returning a reason string makes the
    command-and-control station interrupt before that round's offer. on_round(record) is called
    after each round with the per-round record (also kept in ``history``); without it the
    records are built when ``history`` is first read (the same values, see
    :class:`NegotiationResult`).
    """
    t0 = time.perf_counter()
    robots = list(robots)
    if not all(isinstance(r, Robot) for r in robots):
        raise TypeError("robots must be agents.Robot values")
    R = len(robots)
    names = [r.name for r in robots]
    session = Session(task, names, max_rounds=max_rounds, timeout_s=timeout_s, clock=clock)
    given = [agents[i] if agents is not None and i < len(agents) else None for i in range(R)]
    if isinstance(rng, np.random.Generator) or any(a is None for a in given):
        gen = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
        child = gen.spawn(R)        # (a given generator is spawned from even when all seats are given)
    seats: list[Any] = [a if a is not None else Negotiator(r, task, i, R, child[i], config)
                        for i, (r, a) in enumerate(zip(robots, given))]
    builtin = [isinstance(a, Negotiator) for a in seats]
    any_builtin = any(builtin)          # without built-in seats no round has claims (None)
    timed = timeout_s is not None       # without a timeout check_timeout() only reads done
    # the replies are the same message every time: built once per seat
    accept_msg = [Message(MsgType.ACCEPT, n) for n in names]
    reject_msg = [Message(MsgType.REJECT, n) for n in names]
    history: list[dict] = []
    rounds: list[tuple] = []            # (round, proposer, offer, claims, accepts, messages)
    post = session.post

    def fail(seat: int, exc: Exception) -> None:
        """An agent failure must not crash the others: recorded, and the agent aborts."""
        session.errors.append({"round": session.rounds, "sender": names[seat], "type": None,
                               "code": "agent_error", "message": f"{type(exc).__name__}: {exc}"})
        post(Message(MsgType.ABORT, names[seat], reason=f"agent error: {exc}"))

    def bad_reply(seat: int, what: str, value) -> None:
        """A reply that is neither a bool nor an abort: recorded, and the agent aborts."""
        session.errors.append({"round": session.rounds, "sender": names[seat], "type": None,
                               "code": "agent_error",
                               "message": f"{what} returned {type(value).__name__}, not a bool"})
        post(Message(MsgType.ABORT, names[seat], reason=f"agent error: bad {what} reply"))

    post(Message(MsgType.REQUEST, names[0]))
    for s in range(1, R):
        try:
            yes = seats[s].join()
        except Exception as exc:
            fail(s, exc)
            break
        if session.check_timeout():
            break
        if not isinstance(yes, (bool, np.bool_)):
            bad_reply(s, "join", yes)
            break
        post(Message(MsgType.JOIN if yes else MsgType.DECLINE, names[s], reason="" if yes else "declined"))
        if session.done:
            break
    while not session.done:
        s = session.proposer
        if interrupt is not None:
            why = interrupt(session.rounds)
            if why:
                post(Message(MsgType.INTERRUPT, STATION, reason=str(why)))
                break
        try:
            x = seats[s].propose()
        except Exception as exc:
            fail(s, exc)
            break
        if timed and session.check_timeout():
            break
        if isinstance(x, Message) and x.type is MsgType.ABORT:
            post(Message(MsgType.ABORT, names[s], reason=x.reason))
            break
        if not post(Message(MsgType.OFFER, names[s], offer=x)):
            continue
        offer = session.offer
        accepts = 0
        for j in range(R):
            if j == s:
                continue
            agent = seats[j]
            try:
                agent.observe(offer, s)
            except Exception as exc:
                fail(j, exc)
                break
            try:
                yes = agent.respond(offer, s)
            except Exception as exc:
                fail(j, exc)
                break
            if timed and session.check_timeout():
                break
            if yes is True or yes is False or isinstance(yes, np.bool_):
                yes = bool(yes)
            elif isinstance(yes, Message) and yes.type is MsgType.ABORT:
                post(Message(MsgType.ABORT, names[j], reason=yes.reason))
                break
            else:
                bad_reply(j, "respond", yes)
                break
            accepts += yes
            post(accept_msg[j] if yes else reject_msg[j])
            if session.done:
                break
        claims = ([seats[i].claims.get(i) if builtin[i] else None for i in range(R)]
                  if any_builtin else None)
        if on_round is not None:
            rec = _round_record(task, robots, names, session.rounds, s, offer, claims, accepts,
                                session.messages)
            history.append(rec)
            on_round(rec)
        else:
            # a copy: an agent may reuse its offer array (robots are frozen, claims are copies)
            rounds.append((session.rounds, s, offer.copy(), claims, accepts, session.messages))
    wall = time.perf_counter() - t0
    if session.agreed:
        rep = allocation_report(task, robots, session.agreement)
    else:
        rep = {}
    res = NegotiationResult(
        agreed=session.agreed, reason=session.reason or "unfinished", detail=session.detail,
        rounds=session.rounds, messages=session.messages, wall_s=wall,
        offer=None if session.agreement is None else session.agreement.copy(),
        allocation={n: rep[n]["part"] for n in rep}, dims={n: rep[n]["dim"] for n in rep},
        utilities={n: rep[n]["utility"] for n in rep}, times_s={n: rep[n]["time_s"] for n in rep},
        feasible={n: rep[n]["feasible"] for n in rep}, history=history, errors=list(session.errors))
    if rounds:                          # the records are built when res.history is first read
        del res.history
        res._build_history = lambda: _round_records(task, robots, names, rounds)
    return res


def _round_records(task: Task, robots: list[Robot], names: list[str], rounds: list[tuple]) -> list[dict]:
    """``history`` records of the kept rounds, the same values :func:`_round_record` gives one
    round at a time. Each round's part stats are computed on their own (a task's geometry may
    sum in another order over several offers) unless the task declares ``rowwise_stats`` (then
    all rounds' offers in one call); then each robot's utilities of all rounds in one
    :func:`agents.utility.evaluate_part` call, which is elementwise over candidates; parts whose
    stats do not stack (a field missing in some rounds) are valued round by round."""
    R = len(robots)
    deadline = task.deadline_s
    rowwise = getattr(task, "rowwise_stats", False)
    offers = [rec[2] for rec in rounds]
    columns: list[list] = []                    # per robot: dims of all rounds, then utilities
    for i, r in enumerate(robots):
        pos = r.position
        if rowwise:
            both = task.part_stats(np.array(offers, dtype=float), R, i, pos)
            dims = _floats(np.asarray(both.dim))
        else:
            stats = [task.part_stats(x[None], R, i, pos) for x in offers]
            dims = [float(st.dim[0]) for st in stats]
            both = _stack_stats(stats)
        if both is not None:
            utils = evaluate_part(r, both, deadline).utility.tolist()
        else:
            utils = [float(evaluate_part(r, st, deadline).utility[0]) for st in stats]
        columns.append(dims)
        columns.append(utils)
    dims_by_round = list(zip(*columns[0::2]))
    utils_by_round = list(zip(*columns[1::2]))
    out = []
    append = out.append
    for (round_, proposer, _, claims, accepts, messages), d, u in zip(rounds, dims_by_round, utils_by_round):
        append({"round": round_, "proposer": names[proposer], "dims": dict(zip(names, d)),
                "utilities": dict(zip(names, u)), "claims": _claim_dims(task, names, claims),
                "accepts": accepts, "messages": messages})
    return out


def _floats(a: np.ndarray) -> list[float]:
    """``[float(v) for v in a]`` of a 1-D array (``tolist`` where that gives the same floats)."""
    return a.tolist() if a.dtype == np.float64 else [float(v) for v in a]


_STAT_FIELDS = tuple(f.name for f in dataclasses.fields(PartStats))


def _stack_stats(stats: list[PartStats]) -> PartStats | None:
    """One PartStats of the single-candidate ``stats`` stacked in order, or None when their
    fields differ in kind (an array in one, None in another; other skill names) or length."""
    kw: dict[str, Any] = {}
    try:
        for name in _STAT_FIELDS:
            vals = [getattr(st, name) for st in stats]
            v0 = vals[0]
            if v0 is None:
                for v in vals:
                    if v is not None:
                        return None
                kw[name] = None
            elif isinstance(v0, dict):
                if not v0:
                    for v in vals:
                        if v or not isinstance(v, dict):
                            return None
                    kw[name] = {}
                    continue
                keys = list(v0)
                if any(not isinstance(v, dict) or list(v) != keys for v in vals):
                    return None
                kw[name] = {key: _stack_column([v[key] for v in vals]) for key in keys}
                if any(c is None for c in kw[name].values()):
                    return None
            else:
                kw[name] = _stack_column(vals)
                if kw[name] is None:
                    return None
    except (TypeError, ValueError):
        return None
    return PartStats(**kw)


def _stack_column(vals: list) -> np.ndarray | None:
    v0 = vals[0]
    if type(v0) is np.ndarray:                  # the usual case: (1,) arrays of one dtype
        dt = v0.dtype
        for v in vals:
            if type(v) is not np.ndarray or v.shape != (1,) or v.dtype != dt:
                break
        else:
            return np.concatenate(vals)
    arrays = [np.asarray(v) for v in vals]
    if any(a.shape != (1,) for a in arrays) or len({a.dtype for a in arrays}) != 1:
        return None
    return np.concatenate(arrays)


def _claim_dims(task: Task, names: list[str], claims: list[np.ndarray | None] | None) -> dict:
    """Each seat's claim's dim (None for a seat without one); ``claims`` None: no seat has one."""
    if claims is None:
        return dict.fromkeys(names)
    R = len(names)
    return {n: (float(task.dims(c, R)[0, i]) if c is not None else None)
            for i, (n, c) in enumerate(zip(names, claims))}


def _round_record(task: Task, robots: list[Robot], names: list[str], round_: int, proposer: int,
                  offer: np.ndarray, claims: list[np.ndarray | None], accepts: int,
                  messages: int) -> dict:
    """One ``history`` record: the round's offer as each robot values it (allocation_report's
    dim and utility) and each built-in seat's own last claim (dim), with the acceptances and the
    message count."""
    R = len(robots)
    X = np.atleast_2d(np.asarray(offer, dtype=float))
    dims, utilities = {}, {}
    for i, r in enumerate(robots):
        st = task.part_stats(X, R, i, r.position)
        dims[r.name] = float(st.dim[0])
        utilities[r.name] = float(evaluate_part(r, st, task.deadline_s).utility[0])
    return {"round": round_, "proposer": names[proposer], "dims": dims, "utilities": utilities,
            "claims": _claim_dims(task, names, claims), "accepts": accepts, "messages": messages}
