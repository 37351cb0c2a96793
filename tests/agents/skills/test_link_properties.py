"""Property tests for the controller link: junk in, error replies out, serving goes on.

Random and truncated frames, oversized lines, deep nesting and huge numbers get error replies
(one per line), a connection cut mid-line is dropped, many clients at once are each served,
and after all of it a valid request still gets its reply.
"""

from __future__ import annotations

import json
import socket
import threading

import pytest
from hypothesis import given
from hypothesis import strategies as st

from agents.skills.link import (
    ControllerServer,
    LinkClient,
    MessageError,
    encode_message,
    validate_request,
)
from tests.property_settings import property_settings

PROPS = property_settings(ci_examples=40)
LIMIT = 2048


def _handler(msg: dict) -> dict:
    if msg["type"] == "pick":
        return {"picked": True}
    return {"state": "idle"}


@pytest.fixture(scope="module")
def server():
    with ControllerServer(_handler, max_bytes=LIMIT, timeout=10.0) as srv:
        yield srv


_json = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=6),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=6), inner,
                                                                max_size=4),
    max_leaves=10)
_requests = st.fixed_dictionaries(
    {"type": st.sampled_from(["ping", "status", "gripper", "pick", "fly"]) | st.text(max_size=4),
     "id": st.integers() | _json},
    optional={"action": _json | st.sampled_from(["open", "close"]),
              "position": _json | st.lists(st.floats(), min_size=3, max_size=3),
              "yaw": _json, "lift": _json, "extra": _json})


@PROPS
@given(msg=_json | _requests)
def test_validate_request_returns_the_request_or_names_the_problem(msg):
    try:
        out = validate_request(msg)
    except MessageError as exc:
        assert str(exc)
        return
    assert out is msg and msg["type"] in ("ping", "status", "gripper", "pick")


def _read_line(sock: socket.socket, buf: bytearray) -> dict:
    while b"\n" not in buf:
        chunk = sock.recv(65536)
        assert chunk, "the controller closed the connection"
        buf += chunk
    nl = buf.index(b"\n")
    line = bytes(buf[:nl])
    del buf[: nl + 1]
    return json.loads(line)


_frames = st.one_of(
    st.binary(max_size=300),                                    # raw junk
    st.builds(lambda m: json.dumps(m).encode(), _json | _requests),
    st.builds(lambda n: b"[" * n + b"]" * n, st.integers(1000, LIMIT // 2)),  # deep nesting
    st.builds(lambda n: b'{"type":"ping","id":' + b"9" * n + b"}", st.integers(4000, 6000)),
    st.builds(lambda n, b: bytes([b]) * n, st.integers(LIMIT + 1, 3 * LIMIT), st.integers(0, 255)),
)


@PROPS
@given(frames=st.lists(_frames, min_size=1, max_size=5))
def test_junk_frames_get_one_reply_each_and_a_valid_request_still_works(server, frames):
    lines = [ln for f in frames for ln in f.split(b"\n")]
    with socket.create_connection(server.address, timeout=10) as sock:
        sock.sendall(b"\n".join(lines) + b"\n" + encode_message({"type": "ping", "id": -7}))
        buf = bytearray()
        for _ in lines:
            reply = _read_line(sock, buf)
            assert reply["type"] in ("error", "result")
            if reply["type"] == "error":
                assert reply["error"]
        assert _read_line(sock, buf) == {"type": "result", "id": -7, "ok": True,
                                         "state": "idle"}


@PROPS
@given(head=st.binary(max_size=3 * LIMIT).filter(lambda b: b"\n" not in b))
def test_a_frame_cut_by_a_dropped_connection_does_not_stop_the_controller(server, head):
    with socket.create_connection(server.address, timeout=10) as sock:
        sock.sendall(head)  # no newline: the client goes away mid-frame
    with LinkClient(server.port, timeout=10) as c:
        assert c.request("status")["ok"] is True


def test_many_clients_at_once_are_each_served():
    n = 12
    with ControllerServer(_handler, max_bytes=LIMIT, timeout=10.0) as srv:
        barrier = threading.Barrier(n, timeout=20)
        results, failures = [], []

        def client(i):
            try:
                with LinkClient(srv.port, timeout=10) as c:
                    first = c.send_raw(b"junk %d\n" % i)
                    barrier.wait()  # every client is connected and holding its connection
                    second = c.request("pick", position=[0.1 * i, 0, 0], yaw=0.0)
                    results.append((first["type"], second["type"], second.get("picked")))
            except Exception as exc:  # reported below, with the thread's name
                failures.append(f"client {i}: {type(exc).__name__}: {exc}")

        threads = [threading.Thread(target=client, args=(i,)) for i in range(n)]
        for t in threads:
            t.start()
        for t in threads:
            t.join(timeout=30)
        assert not failures, failures
        assert sorted(results) == [("error", "result", True)] * n
        with LinkClient(srv.port) as c:
            assert c.request("ping")["ok"] is True
        assert srv.served == n + 1 and srv.errors == n


def test_a_client_over_the_limit_gets_an_error_and_the_others_are_served():
    with ControllerServer(_handler, max_clients=2, timeout=10.0) as srv:
        with LinkClient(srv.port) as a, LinkClient(srv.port) as b:
            assert a.request("ping")["ok"] and b.request("ping")["ok"]
            with LinkClient(srv.port, timeout=5) as c:
                assert c.send_raw(b"")["error"].startswith("too many clients")
            assert a.request("status")["ok"] and b.request("status")["ok"]
