"""The one pybullet connection helper ``modules.bullet``: quiet, closed explicitly, safe at exit."""

import os
import subprocess
import sys
from pathlib import Path

import pybullet as pb
import pytest

from modules.bullet import DirectClient, connect_direct

ROOT = Path(__file__).resolve().parents[2]
NOISE = ("argv[0]=", "TypeError", "Exception ignored", "Traceback")


def run_python(code: str) -> str:
    """stdout + stderr of ``python -c code`` run from the repository root."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    res = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True,
                         text=True, timeout=120)
    assert res.returncode == 0, res.stdout + res.stderr
    return res.stdout + res.stderr


def assert_quiet(output: str) -> None:
    found = [n for n in NOISE if n in output]
    assert not found, f"{found} in the output:\n{output}"


def test_a_client_binds_pybullet_to_its_id_and_closes_once():
    with DirectClient() as c:
        assert c.id >= 0 and not c.closed
        body = c.createMultiBody(0, c.createCollisionShape(pb.GEOM_SPHERE, radius=0.1))
        assert c.getNumBodies() == 1
        assert pb.getNumBodies(physicsClientId=c.id) == 1 and body == 0
    assert c.closed and c.id == -1
    c.close()                                   # a second close is a no-op
    with pytest.raises(pb.error):
        c.stepSimulation()                      # not connected any more


def test_disconnect_through_the_client_is_close():
    c = DirectClient()
    cid = c.id
    c.disconnect()
    assert c.closed
    with pytest.raises(pb.error):
        pb.stepSimulation(physicsClientId=cid)


def test_connect_direct_returns_a_new_client_id():
    a, b = connect_direct(), connect_direct()
    try:
        assert a != b and a >= 0 and b >= 0
    finally:
        pb.disconnect(physicsClientId=a)
        pb.disconnect(physicsClientId=b)


def test_connecting_prints_nothing_and_exit_reports_nothing_closed_or_not():
    out = run_python(
        "from modules.bullet import DirectClient\n"
        "from modules import World, build, quadruped\n"
        "w = World(); build(quadruped(), w); w.step(10); w.close()\n"
        "kept = World(); build(quadruped(), kept)\n"          # never closed: exit cleans up
        "c = DirectClient(); c.stepSimulation()\n"             # never closed either
        "loop = DirectClient(); loop.me = loop\n"              # in a reference cycle
        "print('done')\n")
    assert "done" in out
    assert_quiet(out)
