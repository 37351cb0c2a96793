"""Running one seed of the ``ecosystem`` kind: the world's tick loop, records, checkpoints, the
control arm and the summary (see the package docstring)."""

from __future__ import annotations

import math

import numpy as np

from ecosystem import Ecosystem
from experiments.kinds.ecosystem.schema import EcosystemConfig, to_settings
from experiments.runlog import timer

__all__ = ["run", "aggregate", "speed_gain"]

ARMS = ("evolution", "control")


def speed_gain(births: list[tuple[float, float]], sim_s: float) -> float | None:
    """Last-quarter over first-quarter mean newborn speed: ``births`` are ``(sim_s, speed)``
    of the children of matings (m/s) over a run of ``sim_s`` s; None when a quarter has no
    birth or the first quarter's mean is 0."""
    first = [v for t, v in births if t < sim_s / 4]
    last = [v for t, v in births if t >= 3 * sim_s / 4]
    if not first or not last or np.mean(first) <= 0:
        return None
    return float(np.mean(last) / np.mean(first))


def _run_arm(cfg: EcosystemConfig, seed: int, log, arm: str, settings, state: dict | None,
             acc: dict, t0: float) -> Ecosystem:
    """Tick one arm's world to ``cfg.ticks``, recording as it goes; returns the world (open)."""
    tag = {"arm": arm} if cfg.control else {}
    eco = Ecosystem(settings, seed, state=state)
    if state is None:
        log.record({"event": "arena", **eco.arena_record(), **tag})
        for ev in eco.drain_events():
            log.record({**ev, **tag})
        log.record({**eco.stats(), **tag}, wall_s=timer() - t0)
        if cfg.positions_every:
            log.record({"event": "positions", **eco.positions(), **tag})
    with log.progress(cfg.ticks - eco.tick_count, f"ecosystem ({arm})") as bar:
        while eco.tick_count < cfg.ticks:
            eco.tick()
            for ev in eco.drain_events():
                if ev["event"] == "birth" and ev["parents"]:
                    acc[arm].append([ev["sim_s"], ev["newborn_speed"], ev["num_modules"]])
                log.record({**ev, **tag})
            t = eco.tick_count
            if t % cfg.record_every == 0 or t == cfg.ticks:
                log.record({**eco.stats(), **tag}, wall_s=timer() - t0)
            if cfg.positions_every and t % cfg.positions_every == 0:
                log.record({"event": "positions", **eco.positions(), **tag})
            if t % cfg.checkpoint_every == 0 and t < cfg.ticks:
                st = eco.canonicalize()
                st["_arm"], st["_acc"] = arm, acc
                log.save_checkpoint(st)
            bar.update(1)
    return eco


def run(cfg: EcosystemConfig, seed: int, log) -> dict:
    t0 = timer()
    settings = to_settings(cfg)
    state = log.load_checkpoint()
    acc = {a: [] for a in ARMS}
    arm = "evolution"
    if state is not None:
        arm = state.pop("_arm", "evolution")
        acc = state.pop("_acc", acc)
    out: dict = {}
    if arm == "evolution":
        eco = _run_arm(cfg, seed, log, "evolution", settings, state, acc, t0)
        try:
            out = _summary(eco, timer() - t0)
        finally:
            eco.close()
        state = None
    sim_s = cfg.ticks * settings.tick_dt
    out["newborn_speed_gain"] = speed_gain([(t, v) for t, v, _ in acc["evolution"]], sim_s)
    out["mean_newborn_speed"] = _mean([v for _, v, _ in acc["evolution"]])
    out["control_newborn_speed_gain"] = None
    if not cfg.control:
        return out
    if arm == "control":                   # resumed inside the control arm
        out = dict(state.pop("_evolution_summary"))
    births = out["births"]
    rate = births / sim_s if births else settings.selection.birth_rate
    control = settings.model_copy(update={"selection": settings.selection.model_copy(
        update={"mode": "random", "birth_rate": max(rate, 1e-6)})})
    summary_so_far = dict(out)

    class _Log:                            # the control arm's checkpoints carry the evolution's
        def __getattr__(self, k):
            return getattr(log, k)

        def save_checkpoint(self, st):
            st["_evolution_summary"] = summary_so_far
            log.save_checkpoint(st)

    eco = _run_arm(cfg, seed, _Log(), "control", control, state, acc, t0)
    try:
        c = _summary(eco, timer() - t0)
    finally:
        eco.close()
    out.update({f"control_{k}": v for k, v in c.items()
                if k in ("births", "deaths", "final_population", "extinct", "culled",
                         "matings", "miscarriages")})
    out["control_mean_newborn_speed"] = _mean([v for _, v, _ in acc["control"]])
    out["control_birth_rate"] = rate
    out["control_newborn_speed_gain"] = speed_gain([(t, v) for t, v, _ in acc["control"]],
                                                   sim_s)
    out["wall_s"] = timer() - t0
    out["sim_s_per_wall_s"] = 2 * sim_s / out["wall_s"]
    return out


def _mean(xs: list[float]) -> float | None:
    return float(np.mean(xs)) if xs else None


def _summary(eco: Ecosystem, wall: float) -> dict:
    c = eco.counts
    st = eco.stats()
    sim_s = eco.tick_count * eco.dt
    out = {"ticks": eco.tick_count, "sim_s": sim_s, "births": c["births"],
           "founders": c["founders"], "deaths": c["deaths"],
           "miscarriages": c["miscarriages"], "final_population": eco.population,
           "repairs": c["repairs_done"], "faults": c["faults"], "matings": c["matings"],
           "max_population": c["max_population"], "extinct": bool(eco.extinct),
           "culled": c.get("culled", 0),
           "school_gain": c["school_gain_sum"] / max(1, c["school_stages"]),
           "repair_recovery": c["recovery_sum"] / max(1, c["recovery_n"]),
           "bank_modules": st["bank_modules"], "world_modules": st["world_modules"],
           "feeding_fraction": eco.arena_record()["feeding_fraction"],
           "wall_s": wall, "sim_s_per_wall_s": sim_s / wall if wall > 0 else None}
    out.update(eco.repair_figures())
    return out


def _interval(xs: list[float]) -> dict:
    """Mean and 95 % t-interval of the per-seed values (None-free), n."""
    from scipy import stats

    x = np.asarray(xs, dtype=float)
    if len(x) == 0:
        return {"mean": None, "ci95": None, "n": 0}
    if len(x) == 1:
        return {"mean": float(x[0]), "ci95": None, "n": 1}
    half = float(stats.t.ppf(0.975, len(x) - 1) * x.std(ddof=1) / math.sqrt(len(x)))
    return {"mean": float(x.mean()), "ci95": [float(x.mean() - half), float(x.mean() + half)],
            "n": int(len(x))}


def aggregate(cfg: EcosystemConfig, per_seed: dict[int, dict]) -> dict:
    """Across seeds: each arm's newborn-speed gain and the per-seed difference evolution minus
    control, with 95 % t-intervals; ``evolution_beats_control`` is true when the difference's
    interval lies above 0, false when below, None when it contains 0 (or too few seeds)."""
    evo = [s["newborn_speed_gain"] for s in per_seed.values()
           if s.get("newborn_speed_gain") is not None]
    out = {"newborn_speed_gain": _interval(evo)}
    if not cfg.control:
        return out
    ctl = [s["control_newborn_speed_gain"] for s in per_seed.values()
           if s.get("control_newborn_speed_gain") is not None]
    diff = [s["newborn_speed_gain"] - s["control_newborn_speed_gain"] for s in per_seed.values()
            if s.get("newborn_speed_gain") is not None
            and s.get("control_newborn_speed_gain") is not None]
    d = _interval(diff)
    beats = None
    if d["ci95"] is not None:
        beats = True if d["ci95"][0] > 0 else False if d["ci95"][1] < 0 else None
    out.update(control_newborn_speed_gain=_interval(ctl), gain_difference=d,
               evolution_beats_control=beats)
    return out
