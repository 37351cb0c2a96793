"""The ``ecosystem`` kind's config: the experiment's own keys (run length, records,
checkpoints) on top of :class:`ecosystem.Settings`, which it embeds as it is (one source of
truth for every world setting, validated once)."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from ecosystem import Settings
from experiments.registry import ExperimentConfig

__all__ = ["EcosystemConfig", "to_settings", "RUN_KEYS"]

#: the config's keys that are not world settings
RUN_KEYS = ("kind", "description", "seeds", "ticks", "record_every", "checkpoint_every",
            "control", "positions_every")


class EcosystemConfig(ExperimentConfig, Settings):
    kind: Literal["ecosystem"] = "ecosystem"
    ticks: int = Field(3000, ge=1, le=100_000_000, description="run length, ticks")
    record_every: int = Field(60, ge=1, le=1_000_000, description="ticks between records")
    checkpoint_every: int = Field(600, ge=1, le=1_000_000,
                                  description="ticks between checkpoints (world rebuilds)")
    positions_every: int = Field(0, ge=0, le=1_000_000, description="ticks between records "
                                 "of every robot's position (0: never; the overhead GIF)")
    control: bool = Field(False, description="also run the control (selection removed: "
                          "random parents at the evolution arm's birth rate) on each seed")


def to_settings(cfg: EcosystemConfig) -> Settings:
    """The :class:`ecosystem.Settings` of a config (its world keys, validated again)."""
    return Settings.model_validate(cfg.model_dump(exclude=set(RUN_KEYS)))
