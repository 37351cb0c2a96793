"""The alternating-offers protocol (Fig. 4): flow, ends with reasons, bad messages refused."""

import numpy as np
import pytest

from agents import Negotiator, NegotiatorConfig, Robot
from evolution import EAConfig
from negotiation import (STATION, AreaTask, Message, MsgType, ProtocolError, Session,
                         TargetPointsTask, negotiate)
from tests.negotiation.helpers import ScriptedAgent

RECT = [[0, 0], [40, 0], [40, 20], [0, 20]]
FAST = NegotiatorConfig(ea=EAConfig(pop_size=10, generations=4))


def team(n=2):
    spots = [(0, 0), (40, 20), (40, 0), (0, 20), (20, -5)]
    return [Robot(f"r{i}", spots[i], speed=1.0 + 0.5 * i, sensor_width=2.0) for i in range(n)]


def good_offer():
    return np.array([0.0, 0.5, 0.5, 0.0, 1.0])


def joined_session(task=None, **kw):
    s = Session(task or AreaTask(RECT, deadline_s=300), ["a", "b"], **kw)
    assert s.post(Message(MsgType.REQUEST, "a"))
    assert s.post(Message(MsgType.JOIN, "b"))
    assert s.phase == "bargaining"
    return s


def test_bilateral_flow_to_agreement_and_message_count():
    s = joined_session()
    assert s.expecting() == [("a", (MsgType.OFFER,))]
    assert s.post(Message(MsgType.OFFER, "a", offer=good_offer()))
    assert s.post(Message(MsgType.REJECT, "b"))
    assert s.proposer == 1 and s.rounds == 1
    assert s.post(Message(MsgType.OFFER, "b", offer=good_offer()))
    assert s.post(Message(MsgType.ACCEPT, "a"))
    assert s.done and s.agreed and s.reason == "agreed" and s.rounds == 2
    np.testing.assert_array_equal(s.agreement, good_offer())
    # request 1 + join 1 + (offer 1 + reply 1) * 2 + agree 1
    assert s.messages == 7


@pytest.mark.parametrize("offer, code", [
    (np.array([0.0, 0.5, 0.5, 0.0]), "shape"),
    (np.array([0.0, 0.5, 0.5, 0.0, 1.0, 3.0]), "shape"),
    (np.array([0.0, np.nan, 0.5, 0.0, 1.0]), "nonfinite"),
    (np.array([0.0, 0.5, 0.5, np.inf, 1.0]), "nonfinite"),
    (np.array([-1.0, 0.5, 0.5, 0.0, 1.0]), "bounds"),
    (np.array([0.0, 1.5, -0.5, 0.0, 1.0]), "bounds"),
    (np.array([0.0, 0.2, 0.2, 0.0, 1.0]), "constraint"),
    (None, "missing_offer"),
])
def test_malformed_offer_recorded_and_turn_passes(offer, code):
    s = joined_session()
    assert not s.post(Message(MsgType.OFFER, "a", offer=offer))
    assert s.errors[-1]["code"] == code and s.errors[-1]["sender"] == "a"
    assert not s.done and s.offer is None
    assert s.expecting() == [("b", (MsgType.OFFER,))]     # a's turn was used up
    assert s.post(Message(MsgType.OFFER, "b", offer=good_offer()))
    assert s.post(Message(MsgType.ACCEPT, "a"))
    assert s.agreed


def test_unknown_sender_and_out_of_turn_are_refused():
    s = joined_session()
    assert not s.post(Message(MsgType.OFFER, "mallory", offer=good_offer()))
    assert s.errors[-1]["code"] == "unknown_sender"
    assert not s.post(Message(MsgType.OFFER, "b", offer=good_offer()))
    assert s.errors[-1]["code"] == "out_of_turn"
    assert not s.post(Message(MsgType.ACCEPT, "b"))
    assert s.errors[-1]["code"] == "out_of_turn"
    assert not s.post(Message(MsgType.INTERRUPT, "b"))
    assert s.errors[-1]["code"] == "unknown_sender"
    assert not s.post(Message(MsgType.AGREE, "a"))
    assert not s.done and s.rounds == 0
    assert s.post(Message(MsgType.OFFER, "a", offer=good_offer()))


def test_bad_message_type_raises_protocol_error():
    with pytest.raises(ProtocolError, match="unknown message type"):
        Message("bribe", "a")
    with pytest.raises(ProtocolError):
        Message(MsgType.OFFER, 7)


def test_abort_interrupt_decline_end_with_reasons():
    s = joined_session()
    assert s.post(Message(MsgType.ABORT, "b", reason="low battery"))
    assert s.done and s.reason == "abort" and "low battery" in s.detail
    assert not s.post(Message(MsgType.OFFER, "a", offer=good_offer()))
    assert s.errors[-1]["code"] == "out_of_turn" or s.errors[-1]["code"] == "closed"
    s = joined_session()
    assert s.post(Message(MsgType.INTERRUPT, STATION, reason="mission cancelled"))
    assert s.reason == "interrupted"
    s = Session(AreaTask(RECT), ["a", "b", "c"])
    s.post(Message(MsgType.REQUEST, "a"))
    s.post(Message(MsgType.JOIN, "b"))
    s.post(Message(MsgType.DECLINE, "c", reason="busy"))
    assert s.reason == "declined" and "c" in s.detail


def test_timeout_while_waiting_for_a_message():
    now = [0.0]
    s = joined_session(timeout_s=5.0, clock=lambda: now[0])
    now[0] = 4.0
    assert s.post(Message(MsgType.OFFER, "a", offer=good_offer()))
    now[0] = 9.5
    assert not s.post(Message(MsgType.ACCEPT, "b"))
    assert s.reason == "timeout"


def test_round_limit():
    s = joined_session(max_rounds=2)
    for who, other in (("a", "b"), ("b", "a")):
        s.post(Message(MsgType.OFFER, who, offer=good_offer()))
        s.post(Message(MsgType.REJECT, other))
    assert s.done and s.reason == "round_limit" and s.rounds == 2


def test_session_rejects_bad_setup():
    with pytest.raises(ValueError, match="at least 2"):
        Session(AreaTask(RECT), ["a"])
    with pytest.raises(ValueError, match="distinct"):
        Session(AreaTask(RECT), ["a", "a"])
    with pytest.raises(ValueError, match="reserved"):
        Session(AreaTask(RECT), ["a", STATION])


class BadAgent(ScriptedAgent):
    """Proposes a fixed malformed offer, then behaves."""

    def __init__(self, bad, then):
        self.bad, self.then, self.calls = bad, then, 0

    def observe(self, offer, sender):
        self.then.observe(offer, sender)

    def respond(self, offer, sender):
        return self.then.respond(offer, sender)

    def propose(self):
        self.calls += 1
        return self.bad if self.calls == 1 else self.then.propose()


@pytest.mark.parametrize("bad, code", [
    (np.zeros(3), "shape"), (np.full(5, np.nan), "nonfinite"),
    (np.array([0.0, 0.5, 0.5, 0.0, 9.0]), "bounds"), ("not numbers", "shape"),
])
def test_negotiation_survives_a_broken_agent(bad, code):
    task = AreaTask(RECT, deadline_s=300)
    robots = team(2)
    good = Negotiator(robots[0], task, 0, 2, np.random.default_rng(0), FAST)
    res = negotiate(task, robots, rng=1, config=FAST, agents=[BadAgent(bad, good), None])
    assert res.errors[0]["code"] == code and res.errors[0]["sender"] == "r0"
    assert res.agreed                                      # the others carried on


def test_agent_exception_is_recorded_as_abort():
    class Crash(BadAgent):
        def propose(self):
            raise RuntimeError("sensor fault")

    task = AreaTask(RECT, deadline_s=300)
    res = negotiate(task, team(2), agents=[Crash(None, None), None], config=FAST)
    assert not res.agreed and res.reason == "abort"
    assert res.errors[0]["code"] == "agent_error" and "sensor fault" in res.errors[0]["message"]


@pytest.mark.parametrize("reply", [np.array([True, False]), "no", 1])
def test_a_reply_that_is_not_a_bool_is_an_agent_error_not_an_answer(reply):
    class Sloppy(BadAgent):
        def respond(self, offer, sender):
            return reply

    task = AreaTask(RECT, deadline_s=300)
    robots = team(2)
    good = Negotiator(robots[1], task, 1, 2, np.random.default_rng(0), FAST)
    res = negotiate(task, robots, config=FAST, agents=[None, Sloppy(None, good)])
    assert not res.agreed and res.reason == "abort"
    assert res.errors[0]["code"] == "agent_error" and "not a bool" in res.errors[0]["message"]


def test_builtin_negotiator_never_accepts_a_loss_making_part():
    import dataclasses

    task = AreaTask([[0, 0], [60, 0], [60, 40], [0, 40]])
    far = dataclasses.replace(team(2)[0], position=(500.0, 500.0), cost_per_s=1.0)  # travel eats the reward
    agent = Negotiator(far, task, 0, 2, np.random.default_rng(0), dataclasses.replace(FAST, delta=0.5))
    agent.k = 6                                            # far down its concession path
    assert agent.desired_utility() < 0                     # its next demand is itself a loss
    rng = np.random.default_rng(1)
    offers = [task.canonical(rng.random(task.bounds(2).shape[0]), 2) for _ in range(50)]
    losses = [x for x in offers if -np.inf < agent.utility_of(x) < 0]
    assert losses and not any(agent.respond(x, 1) for x in losses)


def test_interrupt_from_station_and_round_limit_in_negotiate():
    task = AreaTask(RECT, deadline_s=300)
    res = negotiate(task, team(2), config=FAST, interrupt=lambda r: "recalled" if r == 2 else None)
    assert res.reason == "interrupted" and res.rounds == 2 and not res.agreed and res.allocation == {}
    res = negotiate(task, team(3), config=FAST, max_rounds=1)
    assert res.reason == "round_limit" and res.rounds == 1


def test_only_offers_travel_between_agents():
    """Agents receive parameter arrays and seat numbers, never another robot's capabilities."""
    seen = []

    class Spy(Negotiator):
        def observe(self, offer, sender):
            seen.append((type(offer), type(sender)))
            super().observe(offer, sender)

        def respond(self, offer, sender):
            seen.append((type(offer), type(sender)))
            return super().respond(offer, sender)

    task = TargetPointsTask([[0, 0], [10, 0], [0, 10], [10, 10]], value_per_point=50.0)
    robots = team(3)
    spies = [Spy(r, task, i, 3, np.random.default_rng(i), FAST) for i, r in enumerate(robots)]
    res = negotiate(task, robots, agents=spies)
    assert res.agreed
    assert seen and all(t is np.ndarray and s is int for t, s in seen)
    for sp in spies:   # what an agent holds about the others is their offers only
        assert all(isinstance(v, np.ndarray) for v in sp.claims.values())
        assert not any(isinstance(v, Robot) for v in vars(sp).values() if v is not sp.robot)


def test_session_driven_step_by_step_with_one_scripted_seat():
    """The documented stepping loop: seat 1 is a scripted 'policy', seat 0 the built-in agent."""
    task = AreaTask(RECT, deadline_s=300)
    robots = team(2)
    names = [r.name for r in robots]
    s = Session(task, names, max_rounds=40)
    s.post(Message(MsgType.REQUEST, names[0]))
    s.post(Message(MsgType.JOIN, names[1]))
    bot = Negotiator(robots[0], task, 0, 2, np.random.default_rng(0), FAST)
    policy_offer = np.array([0.0, 0.3, 0.7, 0.0, 1.0])      # always: 30 % for seat 0
    while not s.done:
        (who, allowed), *_ = s.expecting()
        i = s.seat(who)
        if MsgType.OFFER in allowed:
            x = bot.propose() if i == 0 else policy_offer
            if s.post(Message(MsgType.OFFER, who, offer=x)) and i == 1:
                bot.observe(s.offer, 1)
        else:
            yes = bot.respond(s.offer, s.proposer) if i == 0 else s.offer[2] >= 0.5
            s.post(Message(MsgType.ACCEPT if yes else MsgType.REJECT, who))
    assert s.agreed and not s.errors
    x = task.validate(s.agreement, 2)
    assert x[2] >= 0.5 or bot.utility_of(x) >= bot.desired_utility() - 1e-6 * bot._u_scale


def test_slow_agent_ends_negotiate_with_timeout():
    ticks = [0.0]

    def clock():                     # every reading is 2 s later: agents are too slow
        ticks[0] += 2.0
        return ticks[0]

    res = negotiate(AreaTask(RECT, deadline_s=300), team(2), config=FAST, timeout_s=1.0, clock=clock)
    assert res.reason == "timeout" and not res.agreed


def test_an_agent_may_abort_unilaterally_under_its_own_name():
    task = AreaTask(RECT, deadline_s=300)
    robots = team(3)

    class Quitter(Negotiator):
        def respond(self, offer, sender):
            return Message(MsgType.ABORT, "r0", reason="battery low")   # forged name is ignored

    q = Quitter(robots[2], task, 2, 3, np.random.default_rng(0), FAST)
    res = negotiate(task, robots, config=FAST, agents=[None, None, q])
    assert res.reason == "abort" and res.detail.startswith("r2") and "battery low" in res.detail
    assert res.rounds == 1 and not res.agreed


@pytest.mark.parametrize("n_points", [5, 40])          # offers checked as floats, and by numpy
def test_session_refuses_each_bad_offer_with_the_tasks_own_code_and_message(n_points):
    pts = np.column_stack([np.arange(n_points, dtype=float), np.zeros(n_points)])
    task = TargetPointsTask(pts)
    good = np.full(n_points, 0.5)
    bad = {"shape": good[:-1], "nonfinite": np.r_[good[:-1], np.inf], "bounds": np.r_[good[:-1], 2.5],
           "words": "not numbers"}
    for name, offer in bad.items():
        s = joined_session(task)
        with pytest.raises(Exception) as want:
            task.validate(offer, 2)
        assert not s.post(Message(MsgType.OFFER, "a", offer=offer))
        assert (s.errors[-1]["code"], s.errors[-1]["message"]) == (want.value.code, str(want.value)), name
    s = joined_session(task)
    assert s.post(Message(MsgType.OFFER, "a", offer=good)) and s.offer is good
