"""A team mission's jobs executed in the task world: survey, inspect, pick and carry.

The same :class:`~envs.task_world.team.Team` that runs the ``mission`` kind's coverage and
transport moves the robots here; this module turns each robot's ordered job list into legs and
decides, through the team's leg hooks, when a job may start, what a skill use yields and when a
job is over. For robot ``i`` a job becomes

- ``go`` to the job's site, then a ``gate`` leg: the robot waits there until every job its job
  comes ``after`` is done (``wait``); a prerequisite that failed, or that nobody holds any more,
  makes it skip the job (``prerequisite not done``). At the gate the robot also finds out whether
  it can do the job at all (``can_do``: the skill, the terrain, the footprint, the payload — only
  a skill-blind allocation sends a robot to a job it cannot do);
- *survey*: boustrophedon lanes over the job's region with the robot's footprint, then mopping
  up (the mission kind's coverage legs), built when the gate opens from where the robot stands;
- *inspect*: the site is a view point ``view_m`` from the target on the robot's side; at the
  gate it turns to face the target, then ``skill`` legs: each attempt calls the skill at that
  moment — :data:`SkillCall` ``(robot, job, world, rng)`` gets the world as it is (the robot's
  actual pose) and returns a :class:`SkillOutcome` whose ``time_s`` the robot then spends
  standing still; ``uses`` successes finish the job; after ``reposition_after`` failures in a
  row it drives to another view point 60 degrees round the target (a view EvoPose keeps
  failing on — a near-symmetric aspect, corners hidden — is not improved by retrying it); the
  robot gives a use up (the job fails)
  after as many failed attempts in a row as its own measured success rate ``p`` makes unlikely
  for a working skill: :func:`attempts_before_giving_up` (the least n with (1 − p)^n ≤ 0.1 %,
  capped at ``max_attempts``); an exception inside the skill is a failed attempt with the
  exception's text as reason, never a crash of the mission;
- *pick*: the same skill legs beside the bin (one success per object; the robot stands off the
  bin by its radius plus an object's, so it never parks on the objects another robot carries);
- *carry*: when the gate opens the job's objects (``JobSpec.objects``, indices into the world's
  objects, inactive until then: they are in the bin or not yet found) become grippable and the
  robot fetches them one at a time to their zone around ``to`` (the mission kind's transport
  legs, delivering at the zone's side nearest the pick-up point, so that robots parked in the
  zone do not keep the next one out); the job is done when they are all delivered.

A ``done`` leg closes every job. The executor records one row per job and robot (``rows``), a
timeline per robot of segments labelled ``travel``, ``work`` (sweeping, carrying), ``skill``,
``wait`` and ``idle`` (``timeline``), and per skill the calls, successes and time spent
(``skill_stats``).

Units: m, s. Deterministic for a seed: skill calls draw from the executor's generator in the
order the robots (by index) start their attempts.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np
from shapely.geometry import Point
from shapely.ops import nearest_points

from envs.task_world.mission_objects import OBJECT_RADIUS
from envs.task_world.team import Leg, Team
from envs.task_world.world import TaskWorld

__all__ = ["JobSpec", "SkillOutcome", "SkillCall", "JobExecutor", "LEG_LABELS", "attempts_before_giving_up",
           "GIVE_UP_RISK"]

#: a robot gives a skill use up once a run of failures this unlikely for its measured rate occurred
GIVE_UP_RISK = 1e-3


def attempts_before_giving_up(success_rate: float, cap: int, risk: float = GIVE_UP_RISK) -> int:
    """Failed attempts in a row after which a robot whose skill succeeds with ``success_rate``
    gives the use up: the least n with (1 − p)^n ≤ ``risk``, between 1 and ``cap``."""
    p = float(success_rate)
    if not 0.0 <= p <= 1.0:
        raise ValueError(f"success_rate must be in [0, 1], got {success_rate!r}")
    if p >= 1.0:
        return 1
    if p <= 0.0:
        return int(cap)
    return int(min(max(np.ceil(np.log(risk) / np.log(1.0 - p) - 1e-12), 1), cap))

#: leg kind -> timeline label
LEG_LABELS = {"go": "travel", "lane": "work", "mop": "work", "pick": "work", "carry": "work", "help": "work",
              "gate": "wait", "skill": "skill", "done": "wait"}


@dataclass(frozen=True)
class SkillOutcome:
    """One skill attempt: whether it succeeded, the simulated seconds it took, why it failed
    (empty when it succeeded) and what the skill reports (errors, chosen grasp...)."""

    ok: bool
    time_s: float
    reason: str = ""
    detail: dict = field(default_factory=dict)


#: (robot index, job, world, rng) -> outcome of one attempt, computed from the world as it is now
SkillCall = Callable[[int, "JobSpec", TaskWorld, np.random.Generator], SkillOutcome]


@dataclass
class JobSpec:
    """One job as the executor runs it (m): ``kind`` survey | inspect | pick | carry; ``at`` the
    site (carry: pick-up point), ``to`` a carry's destination; ``uses``: successful skill uses
    (inspect: pose estimates; pick: objects); ``skill``: the registered skill it uses (None for
    survey and carry); ``after``: job names that must be done first; ``region``: a survey's
    area (shapely); ``objects``: a carry's world objects; ``target``: an inspect target's
    description for its skill call (model, height, attitude); ``view_m``: inspect stand-off;
    ``reposition_after``: failed inspect attempts in a row after which the robot moves to
    another view point (60 degrees round the target) before it tries again."""

    name: str
    kind: str
    at: np.ndarray
    to: np.ndarray | None = None
    uses: int = 1
    skill: str | None = None
    after: tuple[str, ...] = ()
    region: object = None
    objects: tuple[int, ...] = ()
    target: dict = field(default_factory=dict)
    view_m: float = 3.0
    reposition_after: int = 4


class JobExecutor:
    """Job queues of a team in a task world (see the module docstring).

    ``can_do(i, job)`` returns why robot i cannot do the job (None when it can): the truth about
    the robot, found out when it gets there. ``skill_calls``: skill name -> :data:`SkillCall`.
    ``success_rate(i, skill)``: robot i's own measured rate, for its gives-up rule (None: give
    up after ``max_attempts``).
    """

    def __init__(self, world: TaskWorld, team: Team, jobs: list[JobSpec], *,
                 can_do: Callable[[int, JobSpec], str | None], skill_calls: dict[str, SkillCall],
                 rng: np.random.Generator, max_attempts: int = 10, round_: int = 0,
                 success_rate: Callable[[int, str], float] | None = None) -> None:
        if int(max_attempts) < 1:
            raise ValueError(f"max_attempts must be >= 1, got {max_attempts!r}")
        self.world, self.team = world, team
        self.jobs = {j.name: j for j in jobs}
        self.can_do = can_do
        self.skill_calls = dict(skill_calls)
        self.rng = rng
        self.max_attempts = int(max_attempts)
        self.success_rate = success_rate
        self.round = round_
        self.status: dict[str, str] = {}          # name -> done | failed
        self.done_at: dict[str, float] = {}
        self.reasons: dict[str, str] = {}
        self.holder: dict[str, int] = {}          # job -> robot that holds it in its queue
        self.rows: list[dict] = []
        self.timeline: list[list[list]] = [[] for _ in range(world.n)]
        self.skill_stats: dict[str, dict] = {}
        self.attempts: list[dict] = []
        self._open: dict[tuple[int, str], dict] = {}
        self._last_end = np.zeros(world.n)
        for j in jobs:
            for k in j.objects:
                world.obj_active[k] = False
        team.hooks.update(gate=self._gate, skill=self._skill, done=self._done)

    # ------------------------------------------------------------------ plans
    def assign(self, i: int, names: list[str]) -> None:
        """Append robot i's jobs, in work order, to its queue."""
        w = self.world
        st = self.team.state[i]
        cur = w.pos[i].copy() if not st.legs else self._end_of(st.legs[-1], w.pos[i])
        if not st.legs:
            self._last_end[i] = w.time
        for n in names:
            job = self.jobs[n]
            site = self._site(i, job, cur)
            face = np.asarray(job.at, float) if job.kind == "inspect" else None
            legs = [Leg("go", target=site, job=n), Leg("gate", target=face, job=n)]
            if job.kind in ("inspect", "pick"):
                legs.append(Leg("skill", target=face, job=n))
            legs.append(Leg("done", job=n))
            self.team.extend(i, legs)
            self.holder[n] = i
            cur = np.asarray(job.to, float) if job.kind == "carry" else site

    @staticmethod
    def _end_of(leg: Leg, default):
        return leg.end if leg.kind == "lane" else (leg.target if leg.target is not None else default)

    def _site(self, i: int, job: JobSpec, cur: np.ndarray, turn: float = 0.0) -> np.ndarray:
        at = np.asarray(job.at, float)
        if job.kind == "survey" and job.region is not None:
            if job.region.contains(Point(cur)):
                return cur.copy()
            return np.asarray(nearest_points(job.region, Point(cur))[0].coords[0], float)
        # inspect: a view point view_m from the target; pick and carry: beside the bin or the
        # pile, so that the robot does not stand on what it or another robot must reach; on the
        # side the robot comes from (or the first direction, turning by 30 degrees, that is free)
        stand = job.view_m if job.kind == "inspect" else float(self.world.radius[i]) + OBJECT_RADIUS + 0.35
        d = cur - at
        a0 = (float(np.arctan2(d[1], d[0])) if np.linalg.norm(d) > 1e-9 else 0.0) + turn
        pl = self.team.planners[i]
        for k in range(12):
            a = a0 + (1 if k % 2 else -1) * ((k + 1) // 2) * np.pi / 6
            p = at + stand * np.array([np.cos(a), np.sin(a)])
            if pl.free[pl.cell_of(p)] and not self.world.spec.in_obstacle(p, pl.clearance)[0]:
                return p
        return at + stand * np.array([np.cos(a0), np.sin(a0)])

    # ------------------------------------------------------------------ job state
    def _held_elsewhere(self, name: str) -> bool:
        """True while some live robot still has job ``name`` in its queue."""
        for i, st in enumerate(self.team.state):
            if self.world.alive[i] and any(l.job == name for l in st.legs):
                return True
        return False

    def _drop(self, i: int, name: str) -> None:
        st = self.team.state[i]
        st.legs = [l for l in st.legs if l.job != name]
        st.route = None
        st.replans = 0

    def _row(self, i: int, job: JobSpec, ok: bool, reason: str, start: float, arrive: float, d: dict) -> None:
        t = self.world.time
        row = {"type": "job", "round": self.round, "robot": self.world.names[i], "job": job.name,
               "kind": job.kind, "depart_s": round(float(self._last_end[i]), 6), "arrive_s": round(arrive, 6),
               "start_s": round(start, 6), "end_s": round(t, 6), "wait_s": round(start - arrive, 6),
               "attempts": int(d.get("attempts", 0)), "successes": int(d.get("succ", 0)),
               "views": int(d.get("views", 0)), "ok": bool(ok),
               "reason": reason}
        self.rows.append(row)
        self._last_end[i] = t

    def _fail(self, i: int, job: JobSpec, reason: str, start: float | None = None) -> None:
        d = self._open.pop((i, job.name), {})
        arrive = d.get("arrive", self.world.time)
        self.status[job.name] = "failed"
        self.reasons[job.name] = reason
        self._row(i, job, False, reason, start if start is not None else d.get("start", self.world.time), arrive, d)
        self._drop(i, job.name)

    # ------------------------------------------------------------------ hooks
    def _gate(self, i: int, leg: Leg) -> bool:
        w = self.world
        job = self.jobs[leg.job]
        d = self._open.setdefault((i, job.name), {"arrive": w.time})
        if "checked" not in d:
            d["checked"] = True
            why = self.can_do(i, job)
            if why is not None:
                self._fail(i, job, why, start=w.time)
                return True
        if leg.target is not None and not self._facing(i, leg.target):
            return False
        missing = [p for p in job.after if self.status.get(p) != "done"]
        blocked = [p for p in missing if self.status.get(p) == "failed" or not self._held_elsewhere(p)]
        if blocked:
            self._fail(i, job, "prerequisite not done: " + ", ".join(blocked), start=w.time)
            return True
        if missing:
            return False
        d["start"] = w.time
        st = self.team.state[i]
        extra: list[Leg] = []
        if job.kind == "survey" and job.region is not None:
            extra = self.team.coverage_legs(i, job.region) if job.region.area > w.grid.cell ** 2 else []
        elif job.kind == "carry":
            objs = [k for k in job.objects if not w.delivered[k]]
            for k in objs:
                w.obj_active[k] = True
            extra = self.team.transport_legs(i, objs)
            for x in extra:
                if x.kind == "carry":             # deliver at the zone's near side, not its centre
                    x0, y0, x1, y1 = w.obj_zone[x.obj]
                    m = min(0.4, (x1 - x0) / 2, (y1 - y0) / 2)
                    x.target = np.clip(job.at, [x0 + m, y0 + m], [x1 - m, y1 - m]).astype(float)
        for x in extra:
            x.job = job.name
        st.legs[1:1] = extra
        return True

    def _facing(self, i: int, target, tol_deg: float = 5.0) -> bool:
        w = self.world
        d = np.asarray(target, float) - w.pos[i]
        err = (np.arctan2(d[1], d[0]) - w.heading[i] + np.pi) % (2 * np.pi) - np.pi
        return abs(err) <= np.radians(tol_deg)

    def _skill(self, i: int, leg: Leg) -> bool:
        w = self.world
        job = self.jobs[leg.job]
        d = self._open.setdefault((i, job.name), {"arrive": w.time, "start": w.time})
        d.setdefault("succ", 0)
        d.setdefault("attempts", 0)
        d.setdefault("row_fails", 0)
        if "until" in d:
            if w.time + 1e-9 < d["until"]:
                return False
            out: SkillOutcome = d.pop("outcome")
            del d["until"]
            stats = self.skill_stats.setdefault(job.skill, {"calls": 0, "successes": 0, "time_s": 0.0})
            stats["calls"] += 1
            stats["successes"] += int(out.ok)
            stats["time_s"] += out.time_s
            self.attempts.append({"type": "skill_call", "round": self.round, "robot": w.names[i], "job": job.name,
                                  "skill": job.skill, "t": round(w.time - out.time_s, 6), "ok": out.ok,
                                  "time_s": out.time_s, "reason": out.reason,
                                  **{k: v for k, v in out.detail.items() if isinstance(v, (int, float, str, bool))}})
            if out.ok:
                d["succ"] += 1
                d["row_fails"] = 0
            else:
                d["row_fails"] += 1
                d["last_reason"] = out.reason
            if d["succ"] >= job.uses:
                return True
            limit = self.max_attempts
            if self.success_rate is not None:
                limit = attempts_before_giving_up(self.success_rate(i, job.skill), self.max_attempts)
            if d["row_fails"] >= limit:
                self._fail(i, job, f"{job.skill} failed {limit} attempts in a row"
                           + (f" (last: {d['last_reason']})" if d.get("last_reason") else ""), start=d.get("start"))
                return True
            if job.kind == "inspect" and not out.ok and d["row_fails"] % max(job.reposition_after, 1) == 0:
                d["views"] = d.get("views", 0) + 1
                p = self._site(i, job, w.pos[i], turn=np.pi / 3)
                self.team.state[i].legs.insert(0, Leg("go", target=p, job=job.name))
                self.team.state[i].route = None
                return False
        if leg.target is not None and not self._facing(i, leg.target):
            return False
        d["attempts"] += 1
        call = self.skill_calls.get(job.skill)
        if call is None:
            out = SkillOutcome(False, 0.0, f"no skill call for {job.skill!r}")
        else:
            try:
                out = call(i, job, w, self.rng)
                if not isinstance(out, SkillOutcome) or not (np.isfinite(out.time_s) and out.time_s >= 0):
                    raise ValueError(f"skill call returned {out!r}, not a SkillOutcome with time_s >= 0")
            except Exception as e:          # a skill that raises is a failed attempt, not a crash
                out = SkillOutcome(False, 0.0, f"{type(e).__name__}: {e}")
        d["until"] = w.time + out.time_s
        d["outcome"] = out
        return False

    def _done(self, i: int, leg: Leg) -> bool:
        w = self.world
        job = self.jobs[leg.job]
        d = self._open.pop((i, job.name), {"arrive": w.time, "start": w.time})
        ok, reason = True, ""
        if job.kind == "carry":
            left = [k for k in job.objects if not w.delivered[k]]
            if left:
                ok, reason = False, f"{len(left)} of {len(job.objects)} objects not delivered"
        self.status[job.name] = "done" if ok else "failed"
        if ok:
            self.done_at[job.name] = w.time
        else:
            self.reasons[job.name] = reason
        self._row(i, job, ok, reason, d.get("start", w.time), d.get("arrive", w.time), d)
        return True

    # ------------------------------------------------------------------ stepping
    def busy(self) -> bool:
        return bool(self.team.busy().any())

    def step(self) -> None:
        """Step the team and the world once and extend each robot's timeline."""
        w = self.world
        t0 = w.time
        labels = []
        for i, st in enumerate(self.team.state):
            if not w.alive[i] or not st.legs:
                labels.append(("idle", ""))
            else:
                leg = st.legs[0]
                labels.append((LEG_LABELS.get(leg.kind, "work"), leg.job))
        self.team.step()
        t1 = w.time
        for i, (lab, job) in enumerate(labels):
            seg = self.timeline[i]
            if seg and seg[-1][0] == lab and seg[-1][1] == job and abs(seg[-1][3] - t0) < 1e-9:
                seg[-1][3] = t1
            else:
                seg.append([lab, job, t0, t1])
