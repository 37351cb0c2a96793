"""Running one seed of the ``ecosystem`` kind: the world's tick loop, records, checkpoints and
the summary (see the package docstring)."""

from __future__ import annotations

from ecosystem import Ecosystem
from experiments.kinds.ecosystem.schema import EcosystemConfig, to_settings
from experiments.runlog import timer

__all__ = ["run"]


def run(cfg: EcosystemConfig, seed: int, log) -> dict:
    t0 = timer()
    settings = to_settings(cfg)
    state = log.load_checkpoint()
    eco = Ecosystem(settings, seed, state=state)
    try:
        if state is None:
            for ev in eco.drain_events():
                log.record(ev)
            log.record(eco.stats(), wall_s=timer() - t0)
        with log.progress(cfg.ticks - eco.tick_count, "ecosystem") as bar:
            while eco.tick_count < cfg.ticks:
                eco.tick()
                for ev in eco.drain_events():
                    log.record(ev)
                t = eco.tick_count
                if t % cfg.record_every == 0 or t == cfg.ticks:
                    log.record(eco.stats(), wall_s=timer() - t0)
                if t % cfg.checkpoint_every == 0 and t < cfg.ticks:
                    log.save_checkpoint(eco.canonicalize())
                bar.update(1)
        return _summary(eco, log, timer() - t0)
    finally:
        eco.close()


def _summary(eco: Ecosystem, log, wall: float) -> dict:
    c = eco.counts
    st = eco.stats()
    return {"ticks": eco.tick_count, "births": c["births"], "founders": c["founders"],
            "deaths": c["deaths"],
            "miscarriages": c["miscarriages"], "final_population": eco.population,
            "repairs": c["repairs_done"], "faults": c["faults"], "matings": c["matings"],
            "max_population": c["max_population"], "extinct": bool(eco.extinct),
            "school_gain": c["school_gain_sum"] / max(1, c["school_stages"]),
            "repair_recovery": c["recovery_sum"] / max(1, c["recovery_n"]),
            "bank_modules": st["bank_modules"], "world_modules": st["world_modules"],
            "wall_s": wall}


