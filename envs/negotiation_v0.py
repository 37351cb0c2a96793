"""PettingZoo AEC environment ``robosphere/negotiation_v0``: robots bargain over how to split a task.

``env(**kwargs)`` is :class:`raw_env` inside PettingZoo's ``OrderEnforcingWrapper``;
``raw_env(**kwargs)`` is the bare environment. It is a thin shell over
:class:`negotiation.Session` (the alternating-offers protocol of the slides' Fig. 4,
bilateral for two robots, multilateral rounds for more) and the built-in EA
:class:`agents.Negotiator`.

**Scenario.** ``task`` (any :class:`negotiation.Task`) and ``robots`` (a list of
:class:`agents.Robot`, seat ``i`` = ``robots[i]``, seat 0 starts) are constructor arguments. The
default is the bundled 2-robot area scenario (``experiments/configs/negotiate_area_2.toml``): a
60 m x 40 m rectangle valued over a public 1800 s horizon (no deadline), a fast flying
``scout`` at (0, 0) and a slow ``crawler`` at (60, 40).

**Agents** are named ``robot_<seat>`` (PettingZoo's ``<descriptor>_<number>`` style); the
robot's own name, used on the protocol's wire, is ``infos[agent]["robot"]``. Seats listed in
``builtin_seats`` (seat indices, ``robot_<seat>`` names or robot names) are played inside the
environment by the built-in EA negotiator and are *not* agents of the environment, so a learned
policy on the remaining seats plays against them. With every seat built in, ``reset()`` runs the
whole negotiation and the environment has no agents left (use :meth:`raw_env.result`).

**Turns** follow the protocol: the request/join handshake is done at ``reset()`` (every party
joins); then the proposer of the round offers, and every other party, in seat order starting
after the proposer, accepts or rejects; when all accept the offer is the agreement, otherwise
the next seat (cyclically) proposes. One ``step()`` is one protocol message. ``infos[agent]
["phase"]`` and observation element ``n + 2`` say whether the agent is asked to propose or to
respond.

**Action** ``Box(0, 1, (n + 1,), float64)`` with ``n = task.n_params(R)``:

- ``action[:n]``, the offer, normalised over the task's offer bounds
  ``b = task.bounds(R)``: the offer parameters are ``b[:, 0] + action[:n] * (b[:, 1] - b[:, 0])``.
  With ``offer_mode="canonical"`` (default) that point then goes through ``task.canonical``
  (which, e.g., normalises an area offer's fractions to sum to 1), so every action inside the
  box is a valid offer — what an RL policy needs. With ``offer_mode="raw"`` it is sent as it is
  and the protocol validates it (fractions must sum to 1, ...). Read only when proposing.
- ``action[n]``, the accept flag: ``>= 0.5`` accepts the current offer, ``< 0.5`` rejects it.
  Read only when responding.

float64 so that :meth:`raw_env.offer_to_action` round-trips offers to ~1e-16. When the action
equals the one :meth:`raw_env.builtin_action` returned for this very turn, the built-in
negotiator's exact offer is sent (no round-off at all), so a run driven by ``builtin_action``
for every seat is the same negotiation as :func:`negotiation.negotiate` with the same seed.

**Bad actions.** An action that is not an array of numbers of shape ``(n + 1,)`` raises
``ValueError`` (it is not an action of this environment); so does a NaN/inf accept flag when
responding. An offer with NaN/inf or outside ``[0, 1]`` is *not* mapped through ``canonical``:
it is de-normalised and sent to the protocol, which refuses it (codes ``nonfinite`` /
``bounds``; in raw mode also ``constraint``), records it in ``raw_env.session.errors`` and in
``infos[agent]["last_error"]``, and the proposer's turn is used up (the next seat proposes) —
it never crashes the others. Rejected offers earn no reward and no penalty.

**Observation** ``Box(float32)`` of length ``n + 6 + 2R``, every element in its stated range:

=============  ==========================================================  =========
index          meaning                                                     range
=============  ==========================================================  =========
0 .. n-1       the last valid offer received from another seat,            [0, 1]
               normalised over ``task.bounds(R)`` (0 before any)
n              an offer has been received (0/1)                            [0, 1]
n+1            protocol round (offers made so far) / ``max_rounds``        [0, 1]
n+2            1 = asked to propose, 0 = asked to respond (or done)        [0, 1]
n+3            own utility of own part in that offer / reward of the       [-1, 1]
               whole task (clipped; 0 before any offer)
n+4            own part acceptable to this robot (battery, deadline,       [0, 1]
               payload, skills; 1 before any offer)
n+5            dim of own part / dim(T)                                    [0, 1]
n+6 .. n+5+R   one-hot seat of the offer's sender                          [0, 1]
n+6+R ..       one-hot own seat                                            [0, 1]
=============  ==========================================================  =========

The evaluation uses the agent's own private capabilities only (as the protocol requires, no
other robot's capabilities reach it). ``infos[agent]`` carries the unnormalised values:
``utility`` (value units) and ``feasible`` of its part in the last offer received (None before
any), ``round``, ``phase`` (``propose`` / ``respond`` when it is this agent's turn, ``wait``
otherwise, ``done`` at the end), ``proposer``, ``reason`` (the protocol's end reason once done, else ``""``),
``errors`` (protocol errors caused by this agent) and ``last_error``.

**Reward** (documented choice): 0 on every step except the one on which the agreement is
reached, when each agent gets ``discount ** (t - 1) * u_i`` — the utility (value units,
its time-discounted value, :func:`agents.evaluate_part`) of its part of the agreed split,
discounted by the round ``t`` of the accepted offer (Rubinstein's discounting; ``discount = 1``
turns it off). No agreement gives 0.

**End.** Agreement (or a station interrupt, :meth:`raw_env.interrupt`) terminates every
agent; the protocol's round limit (``max_rounds`` offers) truncates every agent. Aborting is
not part of the action space; the protocol's timeout is not used (wall-clock would break
seeding).

**Seeding.** ``reset(seed=s)`` gives seat ``i``'s built-in negotiator the generator
``numpy.random.default_rng(s).spawn(R)[i]``, exactly as :func:`negotiation.negotiate` does;
nothing else is random. ``reset()`` without a seed draws fresh entropy once per environment
and a new child seed per reset.

**Render**: ``render_mode="rgb_array"`` returns an ``(H, W, 3)`` uint8 frame (matplotlib Agg,
headless) of the task map with the latest offer's parts coloured by seat (area strips as
polygons, other tasks as their elements) and the robots' start points; ``"ansi"`` returns a
text summary and ``"human"`` prints it.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np
from gymnasium import spaces
from pettingzoo import AECEnv
from pettingzoo.utils import wrappers

from agents import Negotiator, NegotiatorConfig, Robot
from negotiation import AreaTask, Message, MsgType, Session, STATION, Task, allocation_report

__all__ = ["env", "raw_env", "default_scenario", "NegotiationEnv"]

OFFER_MODES = ("canonical", "raw")


def default_scenario() -> tuple[Task, list[Robot]]:
    """The bundled 2-robot area scenario (``negotiate_area_2``): task and robots."""
    task = AreaTask([[0, 0], [60, 0], [60, 40], [0, 40]], horizon_s=1800.0)
    robots = [Robot("scout", (0.0, 0.0), 2.0, 2.0, skills=frozenset({"fly"})),
              Robot("crawler", (60.0, 40.0), 1.0, 2.0, payload=5.0)]
    return task, robots


def env(**kwargs: Any) -> AECEnv:
    """The negotiation environment wrapped in PettingZoo's ``OrderEnforcingWrapper``.

    (The out-of-bounds wrappers are left out on purpose: a malformed offer is the protocol's
    business — refused and recorded — see the module docstring.)
    """
    return wrappers.OrderEnforcingWrapper(raw_env(**kwargs))


def _whole_task_reward(task: Task, R: int, seat: int, position) -> float:
    """Reward (value units) of the part that is the whole task, for seat ``seat``."""
    n = task.n_params(R)
    if task.divisible:
        full = task.canonical(np.zeros((1, n)), R, (seat, task.total()))
    elif hasattr(task, "offer_from_owners"):
        full = task.offer_from_owners(np.full(n, seat))[None]
    else:                                     # no way to build "everything to one seat"
        return max(float(task.total()), 1e-9)
    st = task.part_stats(full, R, seat, position)
    return max(float(np.asarray(st.reward)[0]), 1e-9)


class raw_env(AECEnv):
    """See the module docstring. Arguments:

    task, robots: the scenario (default :func:`default_scenario`); builtin_seats: seats played
    by the built-in negotiator; max_rounds: offers before the round limit; discount: reward
    discount per round, in (0, 1]; offer_mode: ``"canonical"`` or ``"raw"``;
    negotiator_config: settings of every built-in negotiator (EA budget, δ); render_mode:
    ``None``, ``"rgb_array"``, ``"ansi"`` or ``"human"``.
    """

    metadata = {"render_modes": ["rgb_array", "ansi", "human"], "name": "negotiation_v0",
                "is_parallelizable": False, "render_fps": 2}

    def __init__(self, task: Task | None = None, robots: Sequence[Robot] | None = None, *,
                 builtin_seats: Sequence[int | str] = (), max_rounds: int = 100,
                 discount: float = 0.99, offer_mode: str = "canonical",
                 negotiator_config: NegotiatorConfig | None = None,
                 render_mode: str | None = None) -> None:
        super().__init__()
        if task is None and robots is None:
            task, robots = default_scenario()
        elif task is None or robots is None:
            raise ValueError("give both task and robots, or neither (the default scenario)")
        if not isinstance(task, Task):
            raise TypeError(f"task must be a negotiation.Task, got {type(task).__name__}")
        robots = list(robots)
        if not all(isinstance(r, Robot) for r in robots):
            raise TypeError("robots must be agents.Robot values")
        if len(robots) < 2:
            raise ValueError(f"a negotiation needs at least 2 robots, got {len(robots)}")
        names = [r.name for r in robots]
        if len(set(names)) != len(names):
            raise ValueError(f"robot names must be distinct, got {names}")
        if isinstance(max_rounds, bool) or not isinstance(max_rounds, (int, np.integer)) or max_rounds < 1:
            raise ValueError(f"max_rounds must be an integer >= 1, got {max_rounds!r}")
        d = float(discount)
        if not (np.isfinite(d) and 0.0 < d <= 1.0):
            raise ValueError(f"discount must be in (0, 1], got {discount!r}")
        if offer_mode not in OFFER_MODES:
            raise ValueError(f"offer_mode must be one of {OFFER_MODES}, got {offer_mode!r}")
        if negotiator_config is not None and not isinstance(negotiator_config, NegotiatorConfig):
            raise TypeError("negotiator_config must be an agents.NegotiatorConfig or None")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of {self.metadata['render_modes']}, "
                             f"got {render_mode!r}")
        self.task = task
        self.robots = robots
        self.R = R = len(robots)
        task.n_params(R)                              # the task may refuse this many robots
        self.max_rounds = int(max_rounds)
        self.discount = d
        self.offer_mode = offer_mode
        self.negotiator_config = negotiator_config
        self.render_mode = render_mode
        self.builtin = self._parse_seats(builtin_seats, names)
        self.seat_agents = [f"robot_{i}" for i in range(R)]
        self.possible_agents = [self.seat_agents[i] for i in range(R) if i not in self.builtin]
        self.agent_name_mapping = {a: int(a.split("_")[1]) for a in self.possible_agents}
        self.n = n = task.n_params(R)
        self._bounds = np.asarray(task.bounds(R), dtype=float)
        self._span = self._bounds[:, 1] - self._bounds[:, 0]
        self._span = np.where(self._span > 0, self._span, 1.0)
        self._scale = [_whole_task_reward(task, R, i, r.position) for i, r in enumerate(robots)]
        self.observation_spaces = {
            a: spaces.Box(low=np.array([0.0] * (n + 3) + [-1.0] + [0.0] * (2 + 2 * R), dtype=np.float32),
                          high=np.ones(n + 6 + 2 * R, dtype=np.float32), dtype=np.float32)
            for a in self.possible_agents}
        self.action_spaces = {a: spaces.Box(0.0, 1.0, (n + 1,), dtype=np.float64)
                              for a in self.possible_agents}
        self._entropy = np.random.default_rng()
        self.session: Session | None = None

    # ------------------------------------------------------------------ spaces
    def observation_space(self, agent: str) -> spaces.Box:
        return self.observation_spaces[agent]

    def action_space(self, agent: str) -> spaces.Box:
        return self.action_spaces[agent]

    @staticmethod
    def _parse_seats(seats: Sequence[int | str], names: list[str]) -> frozenset[int]:
        if isinstance(seats, (str, int)):
            seats = [seats]
        out = set()
        for s in seats:
            if isinstance(s, (int, np.integer)) and not isinstance(s, bool):
                k = int(s)
            elif isinstance(s, str) and s in names:
                k = names.index(s)
            elif isinstance(s, str) and s.startswith("robot_") and s[6:].isdigit():
                k = int(s[6:])
            else:
                raise ValueError(f"builtin_seats entry {s!r} is not a seat index, robot_<i> or a robot "
                                 f"name {names}")
            if not 0 <= k < len(names):
                raise ValueError(f"builtin seat {s!r} is out of range: seats are 0..{len(names) - 1}")
            out.add(k)
        return frozenset(out)

    # ------------------------------------------------------------------ reset
    def reset(self, seed: int | None = None, options: dict | None = None) -> None:
        R = self.R
        if seed is None:
            seed = int(self._entropy.integers(2 ** 63))
        children = np.random.default_rng(seed).spawn(R)
        names = [r.name for r in self.robots]
        self.session = Session(self.task, names, max_rounds=self.max_rounds)
        self.negotiators = [Negotiator(r, self.task, i, R, children[i], self.negotiator_config)
                            for i, r in enumerate(self.robots)]
        self._received: list[tuple[np.ndarray, int] | None] = [None] * R
        self._own_offers = [0] * R
        self._errors = [0] * R
        self._last_error: list[str] = [""] * R
        self._latest: tuple[np.ndarray, int] | None = None   # the latest valid offer, any seat
        self._turn = 0
        self._cached: tuple[int, np.ndarray, np.ndarray | None] | None = None
        self.agents = self.possible_agents[:]
        self.rewards = {a: 0.0 for a in self.agents}
        self._cumulative_rewards = {a: 0.0 for a in self.agents}
        self.terminations = {a: False for a in self.agents}
        self.truncations = {a: False for a in self.agents}
        self.infos = {a: {} for a in self.agents}
        self.session.post(Message(MsgType.REQUEST, names[0]))
        for s in range(1, R):
            self.session.post(Message(MsgType.JOIN, names[s]))
        self._advance()
        self._after_turn()
        self.agent_selection = self._selection()

    # ------------------------------------------------------------------ turn logic
    def _expected(self) -> tuple[int, str] | None:
        """(seat, "propose" | "respond") of who speaks next, or None when done."""
        s = self.session
        if s.done:
            return None
        if s.pending:
            order = [(s.proposer + k) % self.R for k in range(1, self.R)]
            return next(j for j in order if j in s.pending), "respond"
        return s.proposer, "propose"

    def _selection(self) -> str | None:
        exp = self._expected()
        if exp is not None:
            return self.seat_agents[exp[0]]
        return self.agents[0] if self.agents else None

    def _post_offer(self, seat: int, x) -> bool:
        name = self.robots[seat].name
        self._own_offers[seat] += 1
        ok = self.session.post(Message(MsgType.OFFER, name, offer=x))
        self._turn += 1
        if ok:
            offer = self.session.offer
            self._latest = (offer.copy(), seat)
            for j in range(self.R):
                if j != seat:
                    self._received[j] = (offer.copy(), seat)
                    self.negotiators[j].observe(offer, seat)
        else:
            self._errors[seat] += 1
            self._last_error[seat] = self.session.errors[-1]["code"]
        return ok

    def _post_reply(self, seat: int, accept: bool) -> None:
        self.session.post(Message(MsgType.ACCEPT if accept else MsgType.REJECT, self.robots[seat].name))
        self._turn += 1

    def _builtin_move(self, seat: int, phase: str) -> tuple[np.ndarray | None, bool]:
        """The built-in negotiator's move for ``seat``: (offer or None, accept flag)."""
        neg = self.negotiators[seat]
        if phase == "propose":
            neg.k = self._own_offers[seat]           # keep its demand index in step with the seat
            return np.asarray(neg.propose(), dtype=float), False
        offer = self.session.offer
        return None, bool(neg.respond(offer, self.session.proposer))

    def _advance(self) -> None:
        """Play the built-in seats until a learned seat is expected or the negotiation ends."""
        while True:
            exp = self._expected()
            if exp is None or exp[0] not in self.builtin:
                return
            seat, phase = exp
            try:
                x, yes = self._builtin_move(seat, phase)
            except Exception as exc:                  # an agent failure must not crash the others
                self.session.errors.append({"round": self.session.rounds, "sender": self.robots[seat].name,
                                            "type": None, "code": "agent_error",
                                            "message": f"{type(exc).__name__}: {exc}"})
                self.session.post(Message(MsgType.ABORT, self.robots[seat].name, reason=f"agent error: {exc}"))
                return
            if phase == "propose":
                self._post_offer(seat, x)
            else:
                self._post_reply(seat, yes)

    def _after_turn(self) -> None:
        """Infos for every agent; rewards and ends once the protocol is over."""
        s = self.session
        for a in self.agents:
            self.infos[a] = self._info(self.agent_name_mapping[a])
        if not s.done:
            return
        if s.agreed:
            rep = allocation_report(self.task, self.robots, s.agreement)
            factor = self.discount ** (s.rounds - 1)
            for a in self.agents:
                self.rewards[a] = float(factor * rep[self.robots[self.agent_name_mapping[a]].name]["utility"])
        truncate = s.reason == "round_limit"
        for a in self.agents:
            self.truncations[a] = truncate
            self.terminations[a] = not truncate

    def _evaluation(self, seat: int) -> tuple[float | None, bool | None, float]:
        got = self._received[seat]
        if got is None:
            return None, None, 0.0
        u, ok, dim = self.negotiators[seat].evaluate(got[0])
        return float(u[0]), bool(ok[0]), float(dim[0])

    def _info(self, seat: int) -> dict:
        exp = self._expected()
        u, ok, _ = self._evaluation(seat)
        phase = "done" if exp is None else (exp[1] if exp[0] == seat else "wait")
        return {"robot": self.robots[seat].name, "seat": seat, "phase": phase,
                "round": self.session.rounds, "proposer": self.robots[self.session.proposer].name,
                "utility": u, "feasible": ok, "reason": self.session.reason or "",
                "errors": self._errors[seat], "last_error": self._last_error[seat]}

    # ------------------------------------------------------------------ AEC API
    def observe(self, agent: str) -> np.ndarray:
        seat = self.agent_name_mapping[agent]
        n, R = self.n, self.R
        obs = np.zeros(n + 6 + 2 * R, dtype=np.float64)
        got = self._received[seat]
        if got is not None:
            obs[:n] = np.clip((got[0] - self._bounds[:, 0]) / self._span, 0.0, 1.0)
            obs[n] = 1.0
            obs[n + 6 + got[1]] = 1.0
        obs[n + 1] = min(self.session.rounds / self.max_rounds, 1.0)
        exp = self._expected()
        obs[n + 2] = 1.0 if exp is not None and exp == (seat, "propose") else 0.0
        u, ok, dim = self._evaluation(seat)
        obs[n + 3] = 0.0 if u is None else np.clip(u / self._scale[seat], -1.0, 1.0)
        obs[n + 4] = 1.0 if ok is None or ok else 0.0
        obs[n + 5] = np.clip(dim / self.task.total(), 0.0, 1.0) if self.task.total() > 0 else 0.0
        obs[n + 6 + R + seat] = 1.0
        return obs.astype(np.float32)

    def _parse_action(self, action) -> np.ndarray:
        try:
            a = np.asarray(action, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f"negotiation_v0 action must be an array of {self.n + 1} numbers "
                             f"(offer in [0, 1]^{self.n} + accept flag), got {type(action).__name__}") from None
        if a.shape != (self.n + 1,):
            raise ValueError(f"negotiation_v0 action must have shape ({self.n + 1},): {self.n} offer "
                             f"parameters in [0, 1] and an accept flag, got shape {a.shape}")
        return a

    def action_to_offer(self, action) -> np.ndarray:
        """The offer parameters (task units) that ``action``'s offer part stands for.

        Inside ``[0, 1]^n``: de-normalised over ``task.bounds(R)`` and, in canonical mode,
        mapped through ``task.canonical``; otherwise (NaN, inf, outside) de-normalised only, so
        that the protocol refuses it."""
        p = self._parse_action(action)[: self.n]
        x = self._bounds[:, 0] + p * self._span
        if self.offer_mode == "canonical" and np.all(np.isfinite(p)) and np.all((p >= 0) & (p <= 1)):
            x = self.task.canonical(x[None], self.R)[0]
        return x

    def offer_to_action(self, offer, accept: bool = False) -> np.ndarray:
        """The action that proposes ``offer`` (task units; the accept flag as given)."""
        x = np.asarray(offer, dtype=float)
        if x.shape != (self.n,):
            raise ValueError(f"offer must have shape ({self.n},), got {x.shape}")
        return np.append((x - self._bounds[:, 0]) / self._span, 1.0 if accept else 0.0)

    def step(self, action) -> None:
        agent = self.agent_selection
        if self.terminations[agent] or self.truncations[agent]:
            self._was_dead_step(action)
            return
        seat = self.agent_name_mapping[agent]
        exp = self._expected()
        assert exp is not None and exp[0] == seat, "agent_selection out of step with the protocol"
        a = self._parse_action(action)
        phase = exp[1]
        if phase == "respond" and not np.isfinite(a[-1]):
            raise ValueError(f"accept flag (action[{self.n}]) must be a finite number "
                             f"(>= 0.5 accepts), got {a[-1]}")
        cached = self._cached if self._cached is not None and self._cached[0] == self._turn else None
        self._cumulative_rewards[agent] = 0.0
        self._clear_rewards()
        if phase == "propose":
            if cached is not None and cached[2] is not None and np.array_equal(a, cached[1]):
                x = cached[2]                         # the built-in's exact offer
            else:
                x = self.action_to_offer(a)
            self._post_offer(seat, x)
        else:
            self._post_reply(seat, bool(a[-1] >= 0.5))
        self._advance()
        self._after_turn()
        self.agent_selection = self._selection()
        self._accumulate_rewards()

    def builtin_action(self, agent: str | None = None) -> np.ndarray:
        """The action the built-in EA negotiator of ``agent``'s seat takes now (default: the
        agent to move), in this environment's action format — to train or evaluate a policy
        against (or imitate) it. Only the agent whose turn it is can be asked. Calling it on a
        proposing turn runs that seat's negotiator (its search, its k-th demand, where k is
        the number of offers the seat has made); repeated calls within one turn return the
        same action, and stepping with it sends the negotiator's exact offer."""
        agent = self.agent_selection if agent is None else agent
        if agent not in self.agent_name_mapping:
            raise ValueError(f"{agent!r} is not an agent of this environment {self.possible_agents}")
        if agent != self.agent_selection or self.terminations.get(agent) or self.truncations.get(agent):
            raise ValueError(f"{agent!r} is not the agent to move (agent_selection is {self.agent_selection!r})")
        if self._cached is not None and self._cached[0] == self._turn:
            return self._cached[1].copy()
        seat = self.agent_name_mapping[agent]
        phase = self._expected()[1]
        x, yes = self._builtin_move(seat, phase)
        if phase == "propose":
            a = np.clip(self.offer_to_action(x), 0.0, 1.0)
        else:
            a = self.offer_to_action(self.session.offer, yes)
        self._cached = (self._turn, a, x)
        return a.copy()

    def interrupt(self, reason: str = "station interrupt") -> None:
        """The command-and-control station interrupts: the negotiation ends, everyone terminates."""
        self.session.post(Message(MsgType.INTERRUPT, STATION, reason=str(reason)))
        self._after_turn()
        self.agent_selection = self._selection()

    def result(self) -> dict:
        """Outcome so far: agreed, reason, rounds, messages, offer, per-robot report
        (part, dim, utility, time_s, cost, feasible; see :func:`negotiation.allocation_report`)
        and the protocol errors."""
        s = self.session
        rep = allocation_report(self.task, self.robots, s.agreement) if s.agreed else {}
        return {"agreed": s.agreed, "reason": s.reason or "", "rounds": s.rounds, "messages": s.messages,
                "offer": None if s.agreement is None else s.agreement.copy(), "report": rep,
                "errors": list(s.errors)}

    # ------------------------------------------------------------------ render
    def _text(self) -> str:
        s = self.session
        lines = [f"negotiation_v0: {self.task.type} task, {self.R} robots, round {s.rounds}/{self.max_rounds}"
                 + (f", done ({s.reason})" if s.done else "")]
        if self._latest is not None:
            x, sender = self._latest
            dims = self.task.dims(x, self.R)[0]
            lines.append(f"latest offer by {self.robots[sender].name}: " + ", ".join(
                f"{r.name} {d:.4g} {self.task.dim_unit}" for r, d in zip(self.robots, dims)))
        exp = self._expected()
        if exp is not None:
            lines.append(f"next: {self.robots[exp[0]].name} to {exp[1]}")
        if s.errors:
            lines.append(f"protocol errors: {len(s.errors)} (last: {s.errors[-1]['code']})")
        return "\n".join(lines)

    def render(self) -> np.ndarray | str | None:
        if self.render_mode is None:
            return None
        if self.render_mode == "ansi":
            return self._text()
        if self.render_mode == "human":
            print(self._text())
            return None
        return self._frame()

    def _frame(self) -> np.ndarray:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
        import shapely

        fig = Figure(figsize=(5, 4), dpi=80)
        canvas = FigureCanvasAgg(fig)
        ax = fig.add_subplot(1, 1, 1)
        colours = [f"C{i % 10}" for i in range(self.R)]
        x = None if self._latest is None else self._latest[0]
        if isinstance(self.task, AreaTask):
            ring = np.asarray(self.task.polygon.exterior.coords)
            ax.plot(ring[:, 0], ring[:, 1], color="k", lw=1)
            if x is not None:
                for i, part in enumerate(self.task.split(x, self.R)):
                    for g in shapely.get_parts(part):
                        if g.geom_type == "Polygon" and not g.is_empty:
                            c = np.asarray(g.exterior.coords)
                            ax.fill(c[:, 0], c[:, 1], color=colours[i], alpha=0.5, lw=0)
        else:
            xy = None
            for attr in ("points", "objects", "relays"):
                if hasattr(self.task, attr):
                    xy = np.asarray(getattr(self.task, attr), dtype=float)[:, :2]
                    break
            if xy is not None:
                if x is None:
                    ax.scatter(xy[:, 0], xy[:, 1], s=8, color="0.6")
                else:
                    lab = self.task.labels(x[None], self.R)[0]
                    ax.scatter(xy[:, 0], xy[:, 1], s=10, c=[colours[k] for k in lab])
        for i, r in enumerate(self.robots):
            ax.plot(*r.position, marker="o", ms=8, color=colours[i], mec="k")
            ax.annotate(r.name, r.position, fontsize=7, xytext=(3, 3), textcoords="offset points")
        who = "" if self._latest is None else f", offer by {self.robots[self._latest[1]].name}"
        state = f" — {self.session.reason}" if self.session.done else ""
        ax.set_title(f"round {self.session.rounds}{who}{state}", fontsize=9)
        ax.set_aspect("equal", adjustable="datalim")
        canvas.draw()
        frame = np.asarray(canvas.buffer_rgba())[..., :3].copy()
        return frame

    def close(self) -> None:
        pass


#: descriptive alias of :class:`raw_env`
NegotiationEnv = raw_env
