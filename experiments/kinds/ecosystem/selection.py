"""Why newborn speed changes or does not: selection and inheritance measured from a run's records.

``newborn_speed_gain`` says whether newborns got faster; these figures say why. Per seed and
arm, over the **completed lives** (every individual, founders included, whose ``death`` record
is in the log; the living at the end are left out, because their children are not all counted
yet), with trait ``z`` the ``newborn_speed`` of the birth record (m/s) and fitness ``w`` the
death record's ``children`` (lifetime reproductive success):

- ``differential``: the selection differential ``S = cov(z, w / mean(w))`` (m/s; population
  covariance), the Robertson-Price identity: the change in mean ``z`` from the parents'
  generation to the offspring's that selection alone would make; ``standardized`` is ``S /
  sd(z)`` (selection intensity in standard deviations);
- ``heritability``: the least-squares slope of a child's newborn speed on the mean of its two
  parents' (parent-offspring regression, over every birth whose parents both have a newborn
  speed; ``pairs`` of them), an estimate of the narrow-sense heritability h²;
- ``response``: the breeder's equation ``R = h² S`` (m/s per generation);
- ``fed_share``: share of the lives that gathered any energy; ``speed_intake_corr``: Pearson
  correlation of ``z`` with the energy gathered over the life; ``intake_fitness_corr``: of the
  energy gathered with ``w``;
- ``birthplace_corr``: correlation of the energy gathered with the distance from the robot's
  first logged position (the first ``positions`` record that lists it) to the nearest source,
  and ``fed_by_distance``: the fed share per distance band, in multiples of the feeding radius
  (``DISTANCE_BANDS``). In a world where locomotion decides who eats, ``z`` predicts intake and
  the birthplace matters little; where the birthplace decides, selection acts on where a robot
  was put, which is not heritable through its genome;
- ``search_fed_corr`` and ``fed_by_search_speed``: over the lives first seen beyond one
  feeding radius, with at least two logged positions, the *search speed* is the length of the
  path through the robot's logged head positions (every ``positions_every`` ticks) from the
  first one to the first one within feeding range of a source (or to the last one), over the
  simulated time between them (m/s; a lower bound: positions are sampled). The figures are its
  correlation with having eaten (0/1) and the fed share in each third of these lives ordered
  by search speed (slowest first; :func:`numpy.array_split` of the order). Does moving in
  the world decide who eats?
- ``newborn_search_corr``: correlation of the newborn speed with the search speed over those
  lives: does the newborn test measure how a robot moves in the world (after school, in the
  crowd)? Selection on world movement reaches newborn speed only as far as this is positive.

A correlation whose two sides do not both vary is None, as is the heritability with fewer
than :data:`MIN_PAIRS` pairs. :func:`selection_figures` computes them;
:func:`selection_summary` adds the mean over seeds per arm; the kind's plots write both to
``selection.json`` and draw ``selection.png``.
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import asdict, dataclass, field
from typing import Iterable

import numpy as np

__all__ = ["Selection", "selection_figures", "selection_summary", "DISTANCE_BANDS", "MIN_PAIRS"]

#: distance bands of ``fed_by_distance``, in multiples of the feeding radius: [0, 1], (1, 2],
#: (2, 4], (4, inf)
DISTANCE_BANDS = (1.0, 2.0, 4.0)
#: fewest parent-offspring pairs for a heritability estimate
MIN_PAIRS = 5


@dataclass(frozen=True)
class Selection:
    """Selection on newborn speed in one seed's arm (see the module docstring; m/s where a
    speed)."""

    seed: int
    arm: str
    lives: int
    mean_speed: float | None
    differential: float | None
    standardized: float | None
    heritability: float | None
    pairs: int
    response: float | None
    fed_share: float | None
    speed_intake_corr: float | None
    intake_fitness_corr: float | None
    birthplace_corr: float | None
    fed_by_distance: list[float | None] = field(default_factory=list)
    band_counts: list[int] = field(default_factory=list)
    search_lives: int = 0
    search_fed_corr: float | None = None
    fed_by_search_speed: list[float | None] = field(default_factory=list)
    newborn_search_corr: float | None = None
    #: (mid-parent, child) newborn speeds of the pairs, m/s (for the figure; not in the JSON)
    parent_child: list[tuple[float, float]] = field(default_factory=list, repr=False)

    def to_dict(self) -> dict:
        d = asdict(self)
        d.pop("parent_child")
        return d


def _corr(a, b) -> float | None:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if len(a) < 2 or np.ptp(a) == 0 or np.ptp(b) == 0:
        return None
    return float(np.corrcoef(a, b)[0, 1])


def _one(seed: int, arm: str, rs: list[dict]) -> Selection:
    births = {r["id"]: r for r in rs if r.get("event") == "birth"}
    deaths = {r["id"]: r for r in rs if r.get("event") == "death"}
    speed = {i: float(b["newborn_speed"]) for i, b in births.items()
             if b.get("newborn_speed") is not None}
    ids = [i for i in deaths if i in speed]
    z = np.array([speed[i] for i in ids])
    w = np.array([float(deaths[i].get("children", 0)) for i in ids])
    g = np.array([float(deaths[i].get("gathered", 0.0)) for i in ids])

    diff = stand = None
    if len(ids) >= 2 and w.mean() > 0:
        diff = float(np.mean((z - z.mean()) * (w / w.mean() - 1.0)))
        stand = diff / float(z.std()) if z.std() > 0 else None

    pc = [(float(np.mean([speed[p] for p in b["parents"]])), speed[i])
          for i, b in births.items()
          if b.get("parents") and i in speed and all(p in speed for p in b["parents"])]
    h2 = None
    if len(pc) >= MIN_PAIRS and np.ptp([m for m, _ in pc]) > 0:
        h2 = float(np.polyfit([m for m, _ in pc], [c for _, c in pc], 1)[0])
    resp = h2 * diff if h2 is not None and diff is not None else None

    arena = next((r for r in rs if r.get("event") == "arena"), None)
    track: dict[int, list[tuple[float, float, float]]] = defaultdict(list)
    for r in rs:
        if r.get("event") == "positions":
            t = float(r.get("sim_s", r.get("tick", 0)))
            for rid, x, y, *_ in r.get("robots", []):
                track[int(rid)].append((t, float(x), float(y)))
    first = {i: (tr[0][1], tr[0][2]) for i, tr in track.items()}
    bp, fed, counts = None, [], []
    search: tuple = (0, None, [], None)
    if arena is not None and arena.get("sources") and arena.get("source_radius"):
        src = np.asarray(arena["sources"], dtype=float).reshape(-1, 2)
        with_pos = [k for k, i in enumerate(ids) if i in first]
        if with_pos:
            xy = np.array([first[ids[k]] for k in with_pos])
            dist = np.linalg.norm(xy[:, None, :] - src[None, :, :], axis=2).min(axis=1)
            gk = g[with_pos]
            bp = _corr(dist, gk)
            edges = [0.0, *[m * float(arena["source_radius"]) for m in DISTANCE_BANDS], np.inf]
            for lo, hi in zip(edges[:-1], edges[1:]):
                m = (dist > lo if lo > 0 else dist >= lo) & (dist <= hi)
                counts.append(int(m.sum()))
                fed.append(float((gk[m] > 0).mean()) if m.any() else None)
            search = _search(ids, speed, g, track, src, float(arena["source_radius"]))

    return Selection(seed=seed, arm=arm, lives=len(ids),
                     mean_speed=float(z.mean()) if len(ids) else None,
                     differential=diff, standardized=stand, heritability=h2, pairs=len(pc),
                     response=resp, fed_share=float((g > 0).mean()) if len(ids) else None,
                     speed_intake_corr=_corr(z, g), intake_fitness_corr=_corr(g, w),
                     birthplace_corr=bp, fed_by_distance=fed, band_counts=counts,
                     search_lives=search[0], search_fed_corr=search[1],
                     fed_by_search_speed=search[2], newborn_search_corr=search[3],
                     parent_child=pc)


def _search(ids: list[int], speed: dict, gathered: np.ndarray, track: dict, src: np.ndarray,
            radius: float) -> tuple[int, float | None, list[float | None], float | None]:
    """(lives, search_fed_corr, fed_by_search_speed, newborn_search_corr); see the module
    docstring."""
    v, fed, z = [], [], []
    for k, i in enumerate(ids):
        t = np.asarray(track.get(i, []), dtype=float).reshape(-1, 3)
        if len(t) < 2:
            continue
        near = np.linalg.norm(t[:, None, 1:] - src[None, :, :], axis=2).min(axis=1) <= radius
        if near[0]:
            continue
        end = int(np.argmax(near)) if near.any() else len(t) - 1
        seg = t[:end + 1]
        if seg[-1, 0] <= seg[0, 0]:
            continue
        v.append(float(np.linalg.norm(np.diff(seg[:, 1:], axis=0), axis=1).sum()
                       / (seg[-1, 0] - seg[0, 0])))
        fed.append(float(gathered[k] > 0))
        z.append(speed[i])
    if not v:
        return 0, None, [], None
    order = np.argsort(v, kind="stable")
    thirds = [float(np.mean(np.asarray(fed)[part])) if len(part) else None
              for part in np.array_split(order, 3)]
    return len(v), _corr(v, fed), thirds, _corr(z, v)


def selection_figures(records: Iterable[dict]) -> list[Selection]:
    """:class:`Selection` of every (seed, arm) in ``records`` (a run's records; records
    without ``arm`` are the evolution arm), sorted by seed then arm (evolution first)."""
    groups: dict[tuple[int, str], list[dict]] = defaultdict(list)
    for r in records:
        if r.get("event") in ("birth", "death", "positions", "arena"):
            groups[(int(r.get("seed", 0)), r.get("arm", "evolution"))].append(r)
    order = {"evolution": 0, "control": 1}
    keys = sorted(groups, key=lambda k: (k[0], order.get(k[1], 2), k[1]))
    return [_one(s, a, groups[(s, a)]) for s, a in keys]


def selection_summary(figures: list[Selection]) -> dict:
    """``{"per_seed": [...], "mean": {arm: {figure: mean over seeds}}}``: the per-seed figures
    as dicts and, per arm, the mean over the seeds that have each figure (None where none
    has)."""
    keys = ("differential", "standardized", "heritability", "response", "fed_share",
            "speed_intake_corr", "intake_fitness_corr", "birthplace_corr", "search_fed_corr",
            "newborn_search_corr")
    mean: dict = {}
    for arm in dict.fromkeys(f.arm for f in figures):
        rows = [f for f in figures if f.arm == arm]
        mean[arm] = {"seeds": len(rows)}
        for k in keys:
            v = [getattr(f, k) for f in rows if getattr(f, k) is not None]
            mean[arm][k] = float(np.mean(v)) if v else None
    return {"per_seed": [f.to_dict() for f in figures], "mean": mean}
