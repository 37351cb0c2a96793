"""Property tests: no offer or message, however malformed, crashes a negotiation.

Offers on the wire are validated by the task (``Task.validate``): random arrays of any shape
and dtype, NaN, infinities, huge integers, strings, ragged lists — each is either a valid
offer (finite, in bounds, of the right length) or refused with an ``OfferError`` whose code
says why. A :class:`Session` fed random messages never raises: a refused message returns
False and leaves one entry with a documented code in ``errors``.
"""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from agents import Robot
from negotiation import STATION, Message, MsgType, ProtocolError, Session, make_task, negotiate
from negotiation.task import OfferError
from tests.negotiation.helpers import ScriptedAgent
from tests.property_settings import property_settings

PROPS = property_settings()

TASKS = {
    "area": make_task("area", polygon=[[0, 0], [30, 0], [30, 20], [0, 20]]),
    "foraging": make_task("foraging", objects=[[1, 2, 5.0], [10, 3, 2.0], [4, 9, 1.0]]),
    "target_points": make_task("target_points", points=[[0, 0], [5, 5], [9, 1], [3, 7]]),
    "perimeter": make_task("perimeter", curve=[[0, 0], [20, 0], [20, 10], [0, 10]]),
    "comm_range": make_task("comm_range", relays=[[0, 0, 1, 6], [5, 0, 1, 6]]),
}
OFFER_CODES = {"shape", "nonfinite", "bounds", "constraint"}
SESSION_CODES = {"unknown_sender", "out_of_turn", "bad_type", "bad_sender", "missing_offer",
                 "closed"} | OFFER_CODES

_numbers = st.one_of(st.floats(), st.floats(min_value=-1, max_value=5), st.integers(),
                     st.integers(min_value=0, max_value=4),
                     st.integers(min_value=-(2**1100), max_value=2**1100))  # beyond float range
_junk = st.one_of(st.none(), st.text(max_size=3), st.booleans(), st.complex_numbers(),
                  st.dictionaries(st.text(max_size=2), _numbers, max_size=2))
_arrays = st.one_of(
    hnp.arrays(dtype=st.sampled_from([np.float64, np.float32, np.int64, np.int8, np.bool_,
                                      np.complex128, np.dtype("U3"), np.dtype("M8[s]")]),
               shape=hnp.array_shapes(min_dims=0, max_dims=3, min_side=0, max_side=7)),
    hnp.arrays(dtype=np.float64, shape=st.integers(0, 12),
               elements=st.floats(allow_nan=True, allow_infinity=True)),
)


def _offers(n: int):
    """Near-valid and wild offers for a task with ``n`` parameters."""
    return st.one_of(
        st.lists(_numbers, min_size=n, max_size=n),          # right length, any numbers
        st.lists(_numbers | _junk, min_size=0, max_size=n + 2),
        st.lists(st.lists(_numbers, max_size=3), max_size=n),  # nested, maybe ragged
        _arrays,
        _junk,
    )


@PROPS
@given(task_type=st.sampled_from(sorted(TASKS)), R=st.integers(2, 4), data=st.data())
def test_an_offer_is_valid_or_refused_with_a_code(task_type, R, data):
    task = TASKS[task_type]
    n = task.n_params(R)
    x = data.draw(_offers(n), label="offer")
    try:
        a = task.validate(x, R)
    except OfferError as exc:
        assert exc.code in OFFER_CODES and str(exc)
        return
    b = task.bounds(R)
    assert a.dtype == float and a.shape == (n,) and np.all(np.isfinite(a))
    assert np.all(a >= b[:, 0]) and np.all(a <= b[:, 1])


_names = st.sampled_from(["a", "b", "c", STATION, "", "mallory"]) | st.text(max_size=3) \
    | st.integers() | st.none()
_types = st.sampled_from(list(MsgType)) | st.sampled_from([m.value for m in MsgType]) \
    | st.text(max_size=6) | st.integers() | st.none()


@st.composite
def _messages(draw, n):
    """A random message, often one the session is waiting for (so the flow moves on)."""
    kind = draw(_types)
    sender = draw(_names)
    offer = draw(st.none() | _offers(n))
    try:
        return Message(kind, sender, offer=offer, reason=draw(st.text(max_size=4)))
    except ProtocolError as exc:
        assert exc.code in ("bad_type", "bad_sender")
        return draw(st.just(exc) | st.sampled_from([object(), None, "offer"]))


@PROPS
@given(task_type=st.sampled_from(sorted(TASKS)), R=st.integers(2, 3), data=st.data())
def test_a_session_fed_random_messages_never_raises(task_type, R, data):
    task = TASKS[task_type]
    names = ["a", "b", "c"][:R]
    s = Session(task, names, max_rounds=6)
    n = task.n_params(R)
    for _ in range(data.draw(st.integers(1, 30), label="length")):
        if data.draw(st.booleans(), label="follow the flow"):
            expected = s.expecting()
            if expected:
                who, allowed = data.draw(st.sampled_from(expected), label="turn")
                msg = Message(data.draw(st.sampled_from(allowed)), who,
                              offer=data.draw(_offers(n), label="offer"))
            else:
                msg = data.draw(_messages(n), label="message")
        else:
            msg = data.draw(_messages(n), label="message")
        before = len(s.errors)
        ok = s.post(msg)
        assert ok in (True, False)
        if not ok:
            assert len(s.errors) == before + 1 and s.errors[-1]["code"] in SESSION_CODES
        if s.done:
            assert s.reason in ("agreed", "declined", "abort", "interrupted", "round_limit")
    assert s.rounds <= 6
    if s.agreed:
        task.validate(s.agreement, R)  # what was agreed is a valid offer


class _Vandal(ScriptedAgent):
    """An agent that joins, then proposes whatever hypothesis gives it and accepts nothing."""

    def __init__(self, offers):
        self.offers = iter(offers)

    def propose(self):
        return next(self.offers, [0.0])


@PROPS
@given(data=st.data())
def test_negotiate_with_an_agent_sending_junk_offers_ends_cleanly(data):
    task = TASKS["target_points"]
    robots = [Robot("a", (0, 0), speed=1.0, sensor_width=1.0),
              Robot("b", (9, 9), speed=1.5, sensor_width=1.0)]
    junk = data.draw(st.lists(_offers(task.n_params(2)), min_size=1, max_size=6), label="offers")
    res = negotiate(task, robots, agents=[None, _Vandal(junk)], max_rounds=8, rng=0)
    assert res.reason in ("agreed", "round_limit", "abort")
    assert all(e["code"] in SESSION_CODES | {"agent_error"} for e in res.errors)
    if res.agreed:
        task.validate(res.offer, 2)


def test_offers_of_non_real_values_are_refused_not_coerced():
    task = TASKS["area"]
    n = task.n_params(2)
    for x, code in [([10**400] * n, "bounds"), ([0.5 + 0j] * n, "shape"), (["0.5"] * n, "shape"),
                    ([True] * n, "shape"), (np.zeros(n, dtype="M8[s]"), "shape")]:
        try:
            task.validate(x, 2)
        except OfferError as exc:
            assert exc.code == code, (x, exc)
        else:
            raise AssertionError(f"{x!r} was taken as an offer")
