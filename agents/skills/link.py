"""The TCP/IP link between the vision host and the arm controller (seed 001 §3.3, Fig. 4).

The seed's host laptop sends grasp targets to the embedded controller over TCP/IP and receives
the results back. Here the controller is a :class:`ControllerServer` that listens on
``127.0.0.1`` only (never another interface) and the host talks through a :class:`LinkClient`.

Wire format: line-delimited JSON — each message is one JSON object in UTF-8 on one line,
ended by ``\n`` (compact JSON never contains a raw newline, so the line is the frame). A
line longer than ``max_bytes`` (64 KiB by default) is refused: the server discards it up to
its newline, replies with an error and keeps serving. The controller and the vision host may
run in two processes (:func:`serve_forever` is a process entry point; the tests run it so);
the ``binpick`` kind runs the controller in a thread beside the simulated cell, because both
sides act on the one pybullet world, but still talks to it only through the socket.

Requests (``id`` is an integer chosen by the client, echoed in the reply):

=========  ==========================================================================
``type``   fields
=========  ==========================================================================
ping       —
status     —
gripper    ``action``: ``"open"`` or ``"close"``
pick       ``position``: 3 numbers (m, robot frame); ``yaw``: number (rad);
           optional ``lift``: number (m, default 0.1)
=========  ==========================================================================

Replies: ``{"type": "result", "id": ..., "ok": true|false, ...handler fields}`` or
``{"type": "error", "id": ... or null, "error": "what was wrong"}``. Schema errors (unknown
type, missing or extra fields, wrong types, non-finite numbers) get an error reply; a
handler exception becomes an error reply too, and the server keeps serving. The client retries
a refused or dropped connection with exponential back-off.
"""

from __future__ import annotations

import json
import math
import socket
import threading
import time
from typing import Any, Callable

__all__ = [
    "LinkError",
    "MessageError",
    "encode_message",
    "validate_request",
    "ControllerServer",
    "LinkClient",
    "MAX_BYTES",
    "serve_forever",
]

MAX_BYTES = 64 * 1024
HOST = "127.0.0.1"


class LinkError(ConnectionError):
    """The link could not deliver a message (connection refused or dropped after retries)."""


class MessageError(ValueError):
    """A message breaks the protocol: too large, not JSON, or not of the schema."""


def encode_message(msg: dict, max_bytes: int = MAX_BYTES) -> bytes:
    """Frame ``msg`` as one line of compact UTF-8 JSON ended by a newline."""
    body = json.dumps(msg, separators=(",", ":"), allow_nan=False).encode("utf-8")
    if len(body) > max_bytes:
        raise MessageError(f"message of {len(body)} bytes exceeds the limit of {max_bytes}")
    return body + b"\n"


class _LineReader:
    """Reads newline-ended lines from a socket, at most ``max_bytes`` per line.

    ``read()`` returns the line without its newline, ``None`` at end of stream, or raises
    :class:`MessageError` for a line over the limit after discarding it up to its newline.
    """

    def __init__(self, sock: socket.socket, max_bytes: int) -> None:
        self.sock = sock
        self.max_bytes = max_bytes
        self.buf = bytearray()

    def read(self) -> bytes | None:
        oversized = 0
        while True:
            nl = self.buf.find(b"\n")
            if nl >= 0:
                line = bytes(self.buf[:nl])
                del self.buf[: nl + 1]
                if oversized or len(line) > self.max_bytes:
                    raise MessageError(f"message of {oversized + len(line)} bytes exceeds the "
                                       f"limit of {self.max_bytes}")
                return line
            if len(self.buf) > self.max_bytes:  # keep discarding until the newline
                oversized += len(self.buf)
                self.buf.clear()
            chunk = self.sock.recv(65536)
            if not chunk:
                return None
            self.buf += chunk


def _number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


_SCHEMA: dict[str, dict[str, tuple[Callable[[Any], bool], bool, str]]] = {
    "ping": {},
    "status": {},
    "gripper": {"action": (lambda v: v in ("open", "close"), True, '"open" or "close"')},
    "pick": {
        "position": (lambda v: isinstance(v, list) and len(v) == 3 and all(map(_number, v)),
                     True, "a list of 3 finite numbers (m)"),
        "yaw": (_number, True, "a finite number (rad)"),
        "lift": (lambda v: _number(v) and 0 <= v <= 0.5, False, "a number in [0, 0.5] (m)"),
    },
}


def validate_request(msg: Any) -> dict:
    """Check a decoded request against the schema; :class:`MessageError` says what is wrong."""
    if not isinstance(msg, dict):
        raise MessageError(f"a request must be a JSON object, got {type(msg).__name__}")
    kind = msg.get("type")
    if kind not in _SCHEMA:
        raise MessageError(f"unknown request type {kind!r}; allowed: {', '.join(_SCHEMA)}")
    mid = msg.get("id")
    if not isinstance(mid, int) or isinstance(mid, bool):
        raise MessageError(f"'id' must be an integer, got {mid!r}")
    fields = _SCHEMA[kind]
    extra = set(msg) - set(fields) - {"type", "id"}
    if extra:
        raise MessageError(f"unknown field(s) for {kind!r}: {', '.join(sorted(extra))}")
    for name, (check, required, allowed) in fields.items():
        if name not in msg:
            if required:
                raise MessageError(f"{kind!r} needs field {name!r}: {allowed}")
            continue
        if not check(msg[name]):
            raise MessageError(f"{kind}.{name} = {msg[name]!r} is invalid; allowed: {allowed}")
    return msg


Handler = Callable[[dict], dict]


class ControllerServer:
    """The arm controller's side of the link: serves requests on ``127.0.0.1:port`` in a
    background thread, calling ``handler(request)`` for each valid request; the handler
    returns the reply fields (``ok`` defaults to True).

    Every client connection is served in a thread of its own (at most ``max_clients`` at once;
    one more gets an error reply and is closed), so a client that stays connected, idle or
    sending junk, never holds up the others; requests still reach the handler one at a time
    (a lock), because the handler drives one arm."""

    def __init__(self, handler: Handler, port: int = 0, max_bytes: int = MAX_BYTES,
                 timeout: float = 30.0, max_clients: int = 32) -> None:
        self.handler = handler
        self.max_bytes = int(max_bytes)
        self.timeout = float(timeout)
        self.max_clients = int(max_clients)
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self._sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self._sock.bind((HOST, port))
        self._sock.listen(max(16, self.max_clients))
        self._sock.settimeout(0.2)
        self.address = self._sock.getsockname()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._handler_lock = threading.Lock()   # one request at a time reaches the handler
        self._count_lock = threading.Lock()
        self._clients: dict[socket.socket, threading.Thread] = {}
        self.served = 0
        self.errors = 0

    @property
    def port(self) -> int:
        return int(self.address[1])

    def start(self) -> "ControllerServer":
        self._thread = threading.Thread(target=self._serve, name="robosphere-controller",
                                        daemon=True)
        self._thread.start()
        return self

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5)
        with self._count_lock:
            clients = list(self._clients.items())
        for conn, thread in clients:  # wake connection threads blocked in recv
            try:
                conn.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass
            thread.join(timeout=5)
        self._sock.close()

    def __enter__(self) -> "ControllerServer":
        return self.start()

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def _count(self, field: str) -> None:
        with self._count_lock:
            setattr(self, field, getattr(self, field) + 1)

    def _serve(self) -> None:
        while not self._stop.is_set():
            try:
                conn, _ = self._sock.accept()
            except (socket.timeout, OSError):
                continue
            conn.settimeout(self.timeout)
            with self._count_lock:
                busy = len(self._clients) >= self.max_clients
                if not busy:
                    t = threading.Thread(target=self._serve_client, args=(conn,), daemon=True,
                                         name="robosphere-controller-client")
                    self._clients[conn] = t
            if busy:
                self._count("errors")
                try:
                    self._reply(conn, {"type": "error", "id": None, "error":
                                       f"too many clients (at most {self.max_clients} at once)"})
                except OSError:
                    pass
                conn.close()
                continue
            t.start()

    def _serve_client(self, conn: socket.socket) -> None:
        try:
            with conn:
                self._serve_connection(conn)
        except (OSError, socket.timeout):
            pass  # the client went away
        finally:
            with self._count_lock:
                self._clients.pop(conn, None)

    def _reply(self, conn: socket.socket, msg: dict) -> None:
        """Send ``msg``; a reply that cannot be encoded (NaN, a non-JSON value, too large)
        becomes an error reply instead of stopping the controller."""
        try:
            payload = encode_message(msg, max(self.max_bytes, MAX_BYTES))
        except (ValueError, TypeError) as e:
            self._count("errors")
            payload = encode_message({"type": "error", "id": msg.get("id"),
                                      "error": f"reply not encodable: {type(e).__name__}: {e}"})
        conn.sendall(payload)

    def _serve_connection(self, conn: socket.socket) -> None:
        reader = _LineReader(conn, self.max_bytes)
        while not self._stop.is_set():
            try:
                body = reader.read()
            except MessageError as e:
                self._count("errors")
                self._reply(conn, {"type": "error", "id": None, "error": str(e)})
                continue
            if body is None:
                return
            mid = None
            try:
                try:
                    msg = json.loads(body.decode("utf-8"))
                except (ValueError, RecursionError) as e:  # not UTF-8, not JSON, too deep,
                    raise MessageError(f"message is not UTF-8 JSON: {e}") from None  # huge int
                if isinstance(msg, dict) and isinstance(msg.get("id"), int):
                    mid = msg["id"]
                validate_request(msg)
                with self._handler_lock:
                    out = dict(self.handler(msg))
                ok = bool(out.pop("ok", True))
                reply = {"type": "result", "id": mid, "ok": ok,
                         **{k: v for k, v in out.items() if k not in ("type", "id")}}
                self._count("served")
            except MessageError as e:
                self._count("errors")
                reply = {"type": "error", "id": mid, "error": str(e)}
            except Exception as e:  # a handler fault must not stop the controller
                self._count("errors")
                reply = {"type": "error", "id": mid,
                         "error": f"controller failed: {type(e).__name__}: {e}"}
            self._reply(conn, reply)


class LinkClient:
    """The vision host's side: sends a request and waits for its reply. Connection attempts
    are retried ``retries`` times with exponential back-off from ``backoff`` s; a connection
    dropped mid-request is re-opened and the request sent again once."""

    def __init__(self, port: int, *, retries: int = 5, backoff: float = 0.05,
                 timeout: float = 30.0, max_bytes: int = MAX_BYTES) -> None:
        self.port = int(port)
        self.retries = int(retries)
        self.backoff = float(backoff)
        self.timeout = float(timeout)
        self.max_bytes = int(max_bytes)
        self._sock: socket.socket | None = None
        self._reader: _LineReader | None = None
        self._next_id = 0
        self.reconnects = 0

    def _connect(self) -> socket.socket:
        delay = self.backoff
        last: Exception | None = None
        for attempt in range(self.retries + 1):
            try:
                s = socket.create_connection((HOST, self.port), timeout=self.timeout)
                s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
                return s
            except OSError as e:
                last = e
                if attempt < self.retries:
                    time.sleep(delay)
                    delay *= 2
        raise LinkError(f"cannot reach the controller on {HOST}:{self.port} after "
                        f"{self.retries + 1} attempts: {last}")

    def close(self) -> None:
        if self._sock is not None:
            self._sock.close()
            self._sock = None
            self._reader = None

    def __enter__(self) -> "LinkClient":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def send_raw(self, payload: bytes) -> dict:
        """Send already framed bytes and read one reply (for tests of malformed input)."""
        if self._sock is None:
            self._sock = self._connect()
        self._sock.sendall(payload)
        return self._read()

    def _read(self) -> dict:
        if self._reader is None:
            self._reader = _LineReader(self._sock, max(self.max_bytes, MAX_BYTES))
        body = self._reader.read()
        if body is None:
            raise ConnectionResetError("controller closed the connection")
        return json.loads(body.decode("utf-8"))

    def request(self, type: str, **fields: Any) -> dict:
        """Send ``{"type": type, "id": next id, **fields}``; return the reply object."""
        self._next_id += 1
        msg = {"type": type, "id": self._next_id, **fields}
        payload = encode_message(msg, self.max_bytes)
        for attempt in range(2):
            try:
                if self._sock is None:
                    self._sock = self._connect()
                self._sock.sendall(payload)
                return self._read()
            except (ConnectionResetError, BrokenPipeError, ConnectionAbortedError):
                self.close()
                self.reconnects += 1
                if attempt == 1:
                    raise LinkError("the connection to the controller dropped twice") from None
        raise AssertionError("unreachable")


def _kinematic_handler(request: dict) -> dict:
    """A controller without a simulated cell: answers status/gripper and checks pick targets
    for reachability with the arm's inverse kinematics (no motion)."""
    import numpy as np

    from agents.skills.arm import top_down_ik

    kind = request["type"]
    if kind in ("ping", "status"):
        return {"state": "idle"}
    if kind == "gripper":
        return {"gripper": request["action"]}
    ik = top_down_ik(np.asarray(request["position"], float), float(request["yaw"]))
    return {"ok": bool(ik.reachable), "reason": str(getattr(ik, "reason", "") or "")}


def serve_forever(port_queue: Any = None, port: int = 0, handler: Handler | None = None) -> None:
    """Run a controller in this process until it is terminated (a process entry point).

    The bound port is put on ``port_queue`` (a ``multiprocessing`` queue) when given. Without a
    ``handler`` the controller only checks pick targets with the arm's kinematics.
    """
    server = ControllerServer(handler or _kinematic_handler, port=port).start()
    if port_queue is not None:
        port_queue.put(server.port)
    try:
        while True:
            time.sleep(0.5)
    finally:
        server.close()
