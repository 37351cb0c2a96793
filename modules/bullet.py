"""One way to open a pybullet client: headless (DIRECT), quiet, and closed explicitly.

Every pybullet connection in robosphere goes through :class:`DirectClient` (``modules`` is the
lowest layer that uses pybullet; ``agents`` does not use it, and ``ecosystem``, ``envs``,
``experiments`` and ``benchmarks`` import it from here).

- **Quiet.** pybullet's C side prints ``argv[0]=`` on connect whenever an ``options`` string is
  passed to ``pybullet.connect`` (``pybullet_utils.bullet_client.BulletClient`` always passes
  one, ``""``); :func:`connect_direct` passes none, so nothing is printed on connect.
- **Closed explicitly.** :meth:`DirectClient.close` (or leaving a ``with`` block) disconnects;
  closing twice is a no-op. ``__del__`` closes a client that was forgotten, and never raises or
  prints, also during interpreter shutdown: it holds its own references to
  ``pybullet.disconnect`` and catches everything (``BulletClient.__del__`` looks up module
  globals and the pybullet error class at that moment, which is where exit-time
  ``TypeError``/``Exception ignored`` reports come from).
- **Bound calls.** ``client.stepSimulation()``, ``client.loadURDF(...)``: any pybullet function
  called with ``physicsClientId`` set to this client, as with ``BulletClient`` (the bound
  function is cached per name, so the call costs one ``functools.partial`` call).
  ``client.id`` is the integer id for code that calls ``pybullet`` with
  ``physicsClientId=`` itself.
"""

from __future__ import annotations

import functools
import inspect
import os
from typing import Any

import pybullet as pb

__all__ = ["DirectClient", "connect_direct"]


def connect_direct() -> int:
    """Open a new headless pybullet physics server in this process and return its client id.

    Raises RuntimeError when pybullet refuses (it returns -1)."""
    client = pb.connect(pb.DIRECT)        # no ``options``: pybullet prints argv[0]= for those
    if client < 0:
        raise RuntimeError("pybullet could not open a DIRECT client")
    return int(client)


class DirectClient:
    """A pybullet DIRECT client: pybullet's functions bound to it, closed by :meth:`close`.

    Use as a context manager or call :meth:`close`. ``id``: the pybullet client id (-1 once
    closed); ``closed``: whether :meth:`close` has run. Calling a pybullet function after
    :meth:`close` raises ``pybullet.error`` (not connected).
    """

    def __init__(self) -> None:
        self._pid = os.getpid()
        self._disconnect = pb.disconnect    # kept here: no global look-ups at shutdown
        self.id = -1
        self.id = connect_direct()
        self._bound: dict[str, Any] = {}

    @property
    def closed(self) -> bool:
        return self.id < 0

    def __getattr__(self, name: str) -> Any:
        if name.startswith("_"):
            raise AttributeError(name)
        attr = getattr(pb, name)
        if inspect.isbuiltin(attr):
            if name == "disconnect":
                return self.close
            attr = functools.partial(attr, physicsClientId=self.id)
            if self.id >= 0:
                self.__dict__["_bound"][name] = attr
                # later look-ups find the bound function without __getattr__
                self.__dict__[name] = attr
        return attr

    def close(self) -> None:
        """Disconnect (idempotent; a fork's child never disconnects its parent's client)."""
        client, self.id = self.id, -1
        if client >= 0:
            for name in self._bound:
                self.__dict__.pop(name, None)
            self._bound.clear()
            if self._pid == os.getpid():
                self._disconnect(physicsClientId=client)

    def __enter__(self) -> "DirectClient":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:
        try:
            client = self.__dict__.get("id", -1)
            self.__dict__["id"] = -1
            if client >= 0 and self.__dict__.get("_pid") == os.getpid():
                self.__dict__["_disconnect"](physicsClientId=client)
        except BaseException:               # shutdown: never report, the process is ending
            pass

    def __repr__(self) -> str:
        return f"DirectClient(id={self.id})" if self.id >= 0 else "DirectClient(closed)"
