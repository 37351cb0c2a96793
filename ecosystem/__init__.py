"""The online ecosystem: modular robots that live, learn, mate, die and are recycled in one
pybullet world, hands-free (seed 000, part 3: online ecosystem, robot school, real mating and
the EvoSphere features), and an evolved body's measured gait as the capabilities record with
which it joins a team (:func:`walker_capabilities`)."""

from ecosystem.capabilities import walker_capabilities
from ecosystem.individual import Individual, learned_genome
from ecosystem.inworld import Learner
from ecosystem.lineage import Lineage, LineageEntry
from ecosystem.loop import Ecosystem, descriptor, diversity
from ecosystem.mating import accepts, child_genome, heritable, mating_pairs, willing
from ecosystem.organ_bank import OrganBank, conservation_error, module_counts
from ecosystem.repair import detach, draw_fault, motion_mismatch, relearn
from ecosystem.sandbox import SandboxResult, rollout
from ecosystem.school import StageReport, learn_stage, school, stage_fitness
from ecosystem.settings import (ArenaSettings, EnergySettings, FaultSettings, InWorldSettings,
                                MatingSettings, SchoolSettings, Settings, SourceSettings, ViabilitySettings,
                                settings_from_dict)
from ecosystem.viability import Verdict, viability_test
from ecosystem.world import Arena, feed

__all__ = [
    "Arena", "ArenaSettings", "Ecosystem", "EnergySettings", "FaultSettings", "Individual",
    "InWorldSettings", "Learner", "Lineage", "LineageEntry", "MatingSettings", "OrganBank", "SandboxResult", "SchoolSettings",
    "Settings", "SourceSettings", "StageReport", "Verdict", "ViabilitySettings", "accepts",
    "child_genome", "conservation_error", "descriptor", "detach", "diversity", "draw_fault",
    "feed", "heritable", "learn_stage", "learned_genome", "mating_pairs", "module_counts",
    "motion_mismatch", "relearn", "rollout", "school", "settings_from_dict", "stage_fitness",
    "viability_test", "walker_capabilities", "willing",
]
