"""Modular robots: module types, the tree genome and its operators, the pybullet body
builder, CPG + network brains, rollouts and the search loops that evolve them, an evolved
body's measured gait (speed and energy per metre on flat and rough ground), and 3-D pictures
of a body (TinyRenderer)."""

from modules.bodies import FIXED_BODIES, fixed_body, quadruped, snake
from modules.bullet import DirectClient, connect_direct
from modules.brain import BrainBatch, cpg_structure, sensor_inputs
from modules.evolve import Generation, SearchResult, evolve_bodies, evolve_brain, random_search
from modules.gait import ROUGH, ROUGH_SEEDS, GaitFigures, body_reach, measure_gait, rough_terrain_for
from modules.genome import BrainParams, Genome, InvalidGenome, Node, Placed, layout, validate
from modules.operators import (MUTATIONS, crossover, mutate, param_bounds, param_vector,
                               random_brain, random_genome, random_params, with_params)
from modules.parts import (BRICK, CELL, FACES, HEAD, JOINT, MODULE_TYPES, ModuleType,
                           module_type)
from modules.phenotype import (Robot, World, WorldPool, apply_targets, build, head_poses,
                               joint_states, read_ranges, remove)
from modules.render import render_body
from modules.simulate import RolloutResult, evaluate_json, simulate
from modules.terrain import RoughTerrain, add_heightfield, height_at, terrain_heights

__all__ = [
    "BRICK", "CELL", "FACES", "FIXED_BODIES", "HEAD", "JOINT", "MODULE_TYPES", "MUTATIONS",
    "ROUGH", "ROUGH_SEEDS", "BrainBatch", "BrainParams", "DirectClient", "GaitFigures",
    "Generation", "Genome", "InvalidGenome", "ModuleType", "Node", "Placed", "Robot",
    "RolloutResult", "RoughTerrain", "SearchResult", "World", "WorldPool", "apply_targets",
    "build", "connect_direct", "cpg_structure", "crossover", "evaluate_json", "evolve_bodies",
    "evolve_brain", "add_heightfield", "body_reach", "fixed_body", "head_poses", "height_at",
    "joint_states", "layout", "measure_gait", "module_type", "mutate", "param_bounds",
    "param_vector", "quadruped", "random_brain", "random_genome", "random_params",
    "random_search", "read_ranges", "remove", "render_body", "rough_terrain_for",
    "sensor_inputs", "simulate", "snake", "terrain_heights", "validate", "with_params",
]
