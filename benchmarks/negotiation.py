"""Negotiation throughput: robosphere's alternating-offers protocol against NegMAS's SAOMechanism.

The same 1-D bargain on every row: two time-based *linear* conceders (demand ``1 - t/(T-1)``
of the good in their ``t``-th round, NegMAS's ``offering_curve="linear"``) split one good under a
50-offer deadline. Rows:

- ``protocol`` — robosphere's general alternating-offers protocol,
  :class:`negotiation.Session` (typed messages, request/join handshake, validation of every
  offer, turn checks, message counting), over the 1-D good below, driven by
  :class:`negotiation.bargain1d.TimeConcederStrategy` deciders. This is the headline ratio.
- ``negotiate`` — the whole :func:`negotiation.negotiate` runner (the same Session plus agent
  calls with error handling, the agreed allocation's report with each robot's utility, and each
  round's offer and claims kept for the history) with conceder agents. The per-round history
  records are built when ``result.history`` is first read, which this row does not do.
- ``negotiate_history`` — the same call, then ``result.history`` read: the timing includes
  building every round's record (each robot's dim and utility of the round's offer). The 1-D
  good declares :attr:`negotiation.Task.rowwise_stats` (its part stats are elementwise), so the
  records value all rounds' offers in one ``part_stats`` call per robot; the library's
  geometric tasks (sums over elements by matmul) are valued round by round.
- ``bargain1d`` — the lead's dedicated 1-D loop :func:`negotiation.bargain1d.play` (no messages,
  no validation): an upper bound for a Python alternating-offers loop.
- ``negmas`` — NegMAS ``SAOMechanism`` with two ``TimeBasedConcedingNegotiator`` (linear
  curve, ``one_offer_per_step=True`` so that a step is one offer, as a robosphere round is)
  on one issue with 101 values (the first mover's share in percent) and linear utilities,
  ``SAOMechanism``'s other options at their defaults (``extra_callbacks=True``). The
  ``ratios_vs_negmas`` block is against this row (the configuration earlier runs used).
- ``negmas_no_callbacks`` — the same with ``extra_callbacks=False`` (the conceders use no
  per-step callbacks; same outcome, NegMAS about a third faster):
  ``ratios_vs_negmas_no_callbacks`` is against this row.

A second table, not a ratio (the work differs): the EA negotiators (:class:`agents.Negotiator`,
the search of every real negotiation) on the bundled 2-robot area task
(``experiments/configs/negotiate_area_2.toml``, seed 0, its EA settings), negotiations per CPU
second through ``negotiate()`` — so the cost of the search beside the protocol is visible.

Rounds are offers made, counted by each side (NegMAS: its offer trace). Reported:
negotiations and rounds per CPU second of this process (and per wall second; the VM these run
on is shared, so CPU time is the stable clock), and the ratios to NegMAS (aim: >= 10x rounds/s), and the wall time of
the bundled 5-robot area negotiation (``experiments/configs/negotiate_area_5.toml``, seed 0).

**The 1-D good** (:class:`DivisibleGood1D`): the library's tasks are all geometric, so this
benchmark carries a small honest adapter — a :class:`negotiation.Task` whose offer is one
real, the first mover's share ``x`` in [0, 1] (the second mover gets ``1 - x``), dim = share,
reward = share (no travel, no sweep: utility = share), elements = 100 equal slices of the good
for overlaps. It only exists to put the general protocol on the classic bargain.

Run: ``python benchmarks/negotiation.py [--quick]`` (NegMAS comes with the ``bench`` extra).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from agents import Robot  # noqa: E402
from agents.utility import PartStats  # noqa: E402
from benchmarks._common import rate, write_results  # noqa: E402
from negotiation import Message, MsgType, Session, Task, negotiate  # noqa: E402
from negotiation.bargain1d import TimeConcederStrategy, play  # noqa: E402

HORIZON = 50
NAMES = ("first", "second")


_SIGN = np.array([1.0, -1.0])
_OFFSET = np.array([0.0, 1.0])


class DivisibleGood1D(Task):
    """One divisible good of size 1 between two parties; offer = ``[first mover's share]``."""

    type = "good1d"
    divisible = True
    dim_unit = "share"
    rowwise_stats = True            # part_stats is elementwise over offers (see Task.rowwise_stats)

    def __init__(self, n_elements: int = 100) -> None:
        super().__init__()
        self._points = (np.arange(n_elements) + 0.5) / n_elements
        self._weights = np.full(n_elements, 1.0 / n_elements)

    def n_params(self, R: int) -> int:
        if R != 2:
            raise ValueError(f"the 1-D good is split between exactly 2 parties, got {R}")
        return 1

    def bounds(self, R: int) -> np.ndarray:
        self.n_params(R)
        return np.array([[0.0, 1.0]])

    def canonical(self, raw, R: int, pin=None, shares=None) -> np.ndarray:
        X = np.clip(np.atleast_2d(np.asarray(raw, dtype=float)), 0.0, 1.0).copy()
        if pin is not None:
            i, d = pin
            X[:, 0] = d if i == 0 else 1.0 - d
        return X

    def total(self) -> float:
        return 1.0

    def dims(self, X, R: int) -> np.ndarray:
        return np.atleast_2d(X)[:, :1] * _SIGN + _OFFSET         # [x, 1 - x]

    @property
    def element_weights(self) -> np.ndarray:
        return self._weights

    def labels(self, X, R: int) -> np.ndarray:
        x = np.atleast_2d(X)[:, :1]
        return (self._points[None, :] >= x).astype(np.int64)

    def part_stats(self, X, R: int, i: int, position) -> PartStats:
        d = self.dims(X, R)[:, i]
        zero = np.zeros(len(d))
        return PartStats(dim=d, reward=d, travel_m=zero, path_m=zero, sweep_m2=zero)

    def describe_part(self, x, R: int, i: int) -> dict:
        return {"share": _share_of(np.ravel(x), i)}


GOOD = DivisibleGood1D()


def _share_of(offer, seat: int) -> float:
    return float(offer[0]) if seat == 0 else 1.0 - float(offer[0])


def robosphere_protocol() -> tuple[int, float | None]:
    """One bargain through :class:`negotiation.Session`; (rounds, first mover's share or None)."""
    players = (TimeConcederStrategy(HORIZON, 1.0), TimeConcederStrategy(HORIZON, 1.0))
    s = Session(GOOD, NAMES, max_rounds=HORIZON)
    s.post(Message(MsgType.REQUEST, NAMES[0]))
    s.post(Message(MsgType.JOIN, NAMES[1]))
    while not s.done:
        p = s.proposer
        r = 1 - p
        demand = players[p].propose(s.rounds + 1)
        s.post(Message(MsgType.OFFER, NAMES[p], offer=np.array([demand if p == 0 else 1.0 - demand])))
        yes = players[r].respond(_share_of(s.offer, r), s.rounds)
        s.post(Message(MsgType.ACCEPT if yes else MsgType.REJECT, NAMES[r]))
    return s.rounds, (float(s.agreement[0]) if s.agreed else None)


class ConcederAgent:
    """A time-based conceder as a :func:`negotiation.negotiate` agent for one seat."""

    def __init__(self, seat: int) -> None:
        self.seat = seat
        self.strategy = TimeConcederStrategy(HORIZON, 1.0)
        self.round = 0

    def join(self) -> bool:
        return True

    def observe(self, offer, sender: int) -> None:
        self.round += 1

    def propose(self) -> np.ndarray:
        self.round += 1
        d = self.strategy.propose(self.round)
        return np.array([d if self.seat == 0 else 1.0 - d])

    def respond(self, offer, sender: int) -> bool:
        return self.strategy.respond(_share_of(offer, self.seat), self.round)


ROBOTS = [Robot(NAMES[0], (0.0, 0.0), 1.0), Robot(NAMES[1], (0.0, 0.0), 1.0)]


def robosphere_negotiate() -> tuple[int, float | None]:
    """One bargain through the whole :func:`negotiation.negotiate` runner."""
    res = negotiate(GOOD, ROBOTS, agents=[ConcederAgent(0), ConcederAgent(1)], max_rounds=HORIZON)
    return res.rounds, (float(res.offer[0]) if res.agreed else None)


def robosphere_negotiate_history() -> tuple[int, float | None]:
    """The same, and its per-round history read (so the records are built)."""
    res = negotiate(GOOD, ROBOTS, agents=[ConcederAgent(0), ConcederAgent(1)], max_rounds=HORIZON)
    if len(res.history) != res.rounds:
        raise RuntimeError("negotiate() history has not one record per round")
    return res.rounds, (float(res.offer[0]) if res.agreed else None)


def robosphere_bargain1d() -> tuple[int, float | None]:
    players = (TimeConcederStrategy(HORIZON, 1.0), TimeConcederStrategy(HORIZON, 1.0))
    out = play(players, (1.0, 1.0), horizon=HORIZON)
    return out.rounds, (out.shares[0] if out.agreed else None)


def negmas_bargain_factory(**options):
    """One NegMAS bargain as a function; ``options`` go to ``SAOMechanism``."""
    from negmas import SAOMechanism, TimeBasedConcedingNegotiator, make_issue
    from negmas.preferences import LinearAdditiveUtilityFunction as LUFun
    from negmas.preferences.value_fun import AffineFun, IdentityFun

    issues = [make_issue(name="share", values=101)]

    def run(trace: bool = False):
        session = SAOMechanism(issues=issues, n_steps=HORIZON, time_limit=None, one_offer_per_step=True,
                               **options)
        first = LUFun(values=[IdentityFun()], outcome_space=session.outcome_space, reserved_value=0.0)
        second = LUFun(values=[AffineFun(-1.0, 100.0)], outcome_space=session.outcome_space,
                       reserved_value=0.0)
        session.add(TimeBasedConcedingNegotiator(name="first", offering_curve="linear"), ufun=first)
        session.add(TimeBasedConcedingNegotiator(name="second", offering_curve="linear"), ufun=second)
        state = session.run()
        if not trace:
            return None
        share = None if state.agreement is None else state.agreement[0] / 100.0
        return len(session.extended_trace), share

    return run


def ea_area_factory(config: str = "negotiate_area_2", seed: int = 0):
    """(one EA negotiation as a function, its settings) on a bundled ``negotiate`` config, built
    the way the ``negotiate`` kind builds it; None when the experiments package is missing."""
    try:
        from experiments.config import find_config, parse_toml, validate
        src = find_config(config)
    except Exception:
        return None
    _, cfg = validate(parse_toml(src.text, src.name), src.name)
    task_spec, robot_specs = cfg.instance(seed)
    task = task_spec.build()
    robots = [r.build() for r in robot_specs]
    ncfg = cfg.negotiator_config()

    def run() -> tuple[int, bool]:
        res = negotiate(task, robots, rng=np.random.default_rng(seed), config=ncfg,
                        max_rounds=cfg.max_rounds, timeout_s=cfg.timeout_s)
        return res.rounds, res.agreed

    info = {"config": config, "seed": seed, "task": task.type, "robots": len(robots),
            "delta": cfg.delta, "pop_size": cfg.pop_size, "generations": cfg.generations,
            "max_rounds": cfg.max_rounds}
    return run, info


def five_robot_area() -> dict | None:
    try:
        from experiments.config import find_config, parse_toml, validate
        from experiments.runlog import SeedLog
    except ImportError:
        return None
    try:
        src = find_config("negotiate_area_5")
    except Exception:
        return None
    kind, cfg = validate(parse_toml(src.text, src.name), src.name)
    start, cpu0 = time.perf_counter(), time.process_time()
    figures = kind.run(cfg, 0, SeedLog(None, 0, show_progress=False))
    return {"config": "negotiate_area_5", "seed": 0, "wall_s": time.perf_counter() - start,
            "cpu_s": time.process_time() - cpu0,
            "wall_negotiation_s": figures.get("wall_negotiation_s"), "rounds": figures.get("rounds"),
            "messages": figures.get("messages"), "agreed": figures.get("agreed"),
            "makespan_ratio": figures.get("makespan_ratio"), "cost_ratio": figures.get("cost_ratio")}


def _rates(fn, min_time: float, min_reps: int = 3) -> tuple[float, float, int]:
    """(calls per wall second, calls per CPU second of this process, calls) of ``fn`` over at
    least ``min_time`` CPU seconds. On a shared, loaded VM the CPU-second rate is the stable
    one (the work is single-threaded, so on an idle machine the two agree)."""
    fn()                                                    # warm-up
    reps, w0, c0 = 0, time.perf_counter(), time.process_time()
    while True:
        fn()
        reps += 1
        cpu = time.process_time() - c0
        if cpu >= min_time and reps >= min_reps:
            return reps / (time.perf_counter() - w0), reps / cpu, reps


def _best_rates(fns: dict, window: float, repeats: int) -> dict[str, tuple[float, float, int]]:
    """Rates of each function, best of ``repeats`` interleaved windows of ``window / repeats``
    CPU seconds (interleaving spreads the load of a shared machine over all rows alike)."""
    best: dict[str, tuple[float, float, int]] = {k: (0.0, 0.0, 0) for k in fns}
    for _ in range(repeats):
        for k, fn in fns.items():
            wall, cpu, reps = _rates(fn, window / repeats)
            if cpu > best[k][1]:
                best[k] = (wall, cpu, reps)
    return best


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="shorter timing windows")
    args = ap.parse_args(argv)
    window, repeats = (0.6, 3) if args.quick else (4.0, 5)

    results: dict = {"bargain": {"horizon": HORIZON, "strategies": "two linear time-based conceders"},
                     "timing": f"per CPU second of this process (wall-clock rates alongside), best of "
                               f"{repeats} interleaved windows of {window / repeats:.2f} CPU s per row"}
    rows = {"protocol": robosphere_protocol, "negotiate": robosphere_negotiate,
            "negotiate_history": robosphere_negotiate_history, "bargain1d": robosphere_bargain1d}
    fns = dict(rows)
    outcomes = {name: fn() for name, fn in rows.items()}
    if len(set(outcomes.values())) != 1:        # the rows must be playing the same bargain
        raise RuntimeError(f"robosphere rows disagree on the bargain's outcome: {outcomes}")
    peers = {"negmas": {}, "negmas_no_callbacks": {"extra_callbacks": False}}
    try:
        negmas_runs = {name: negmas_bargain_factory(**opts) for name, opts in peers.items()}
    except ImportError:
        print("NegMAS is not installed (pip install 'robosphere[bench]'); robosphere only")
        negmas_runs = {}
    for name, run in negmas_runs.items():
        outcomes[name] = run(trace=True)
        fns[name] = run
    best = _best_rates(fns, window, repeats)
    for name, (wall, nps, reps) in best.items():
        rounds, share = outcomes[name]
        key = name if name in peers else f"robosphere_{name}"
        results[key] = {"negotiations_per_s": nps, "rounds": rounds, "rounds_per_s": nps * rounds,
                        "negotiations_per_wall_s": wall, "first_mover_share": share,
                        "repetitions": reps}
        if name in peers:
            results[key]["options"] = {"n_steps": HORIZON, "time_limit": None, "one_offer_per_step": True,
                                       **peers[name]}
    for peer in negmas_runs:
        theirs = results[peer]
        block = "ratios_vs_negmas" if peer == "negmas" else f"ratios_vs_{peer}"
        results[block] = {
            name: {"rounds_per_s": results[f"robosphere_{name}"]["rounds_per_s"] / theirs["rounds_per_s"],
                   "negotiations_per_s": results[f"robosphere_{name}"]["negotiations_per_s"]
                   / theirs["negotiations_per_s"]}
            for name in rows}
    if "ratios_vs_negmas" in results:
        results["ratio_rounds_per_s"] = results["ratios_vs_negmas"]["protocol"]["rounds_per_s"]
    ea = ea_area_factory()
    if ea is not None:
        ea_run, info = ea
        rounds, agreed = ea_run()
        wall, nps, reps = _rates(ea_run, window)
        results["ea_area_2_robots"] = {**info, "negotiations_per_s": nps, "rounds": rounds,
                                       "rounds_per_s": nps * rounds, "negotiations_per_wall_s": wall,
                                       "agreed": agreed, "repetitions": reps}
    area = five_robot_area()
    if area is not None:
        results["area_5_robots"] = area

    print(f"1-D bargain, two linear time-based conceders, deadline {HORIZON} offers (rates per CPU second)")
    for name in [*rows, *peers]:
        key = name if name in peers else f"robosphere_{name}"
        if key not in results:
            continue
        r = results[key]
        label = {"negmas": "NegMAS SAOMechanism", "negmas_no_callbacks": "NegMAS, no callbacks"}.get(
            name, f"robosphere {name}")
        share = "none" if r["first_mover_share"] is None else f"{r['first_mover_share']:.3f}"
        ratio = ""
        for block, tag in (("ratios_vs_negmas", "NegMAS"), ("ratios_vs_negmas_no_callbacks", "no-callbacks")):
            if block in results and name in results[block]:
                q = results[block][name]
                ratio += f"  {q['rounds_per_s']:.1f}x rounds/s vs {tag}"
        print(f"  {label:28s} {r['negotiations_per_s']:9.0f} negotiations/s {r['rounds_per_s']:10.0f} rounds/s "
              f"({r['rounds']} rounds, first mover {share}){ratio}")
    if "ea_area_2_robots" in results:
        e = results["ea_area_2_robots"]
        print(f"EA negotiators, 2-robot area ({e['config']}, seed {e['seed']}, pop {e['pop_size']} x "
              f"{e['generations']} generations): {e['negotiations_per_s']:.2f} negotiations/s, "
              f"{e['rounds_per_s']:.1f} rounds/s ({e['rounds']} rounds, agreed={e['agreed']})")
    if area is not None:
        print(f"5-robot area negotiation (negotiate_area_5, seed 0): {area['wall_s']:.2f} s wall "
              f"({area['cpu_s']:.2f} s CPU), "
              f"{area['rounds']} rounds, agreed={area['agreed']}, makespan ratio {area['makespan_ratio']}")
    else:
        print("5-robot area negotiation: bundled config negotiate_area_5 not found; skipped")
    print(f"written {write_results('negotiation', results)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
