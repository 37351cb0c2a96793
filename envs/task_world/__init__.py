"""The 2-D multi-robot task world (pymunk): map, robots, sensors, mission objects, executors,
team execution, allocation methods and whole mission runs (area and transport missions, and
team missions of survey, inspect, pick and carry jobs with skills called at every use)."""

from envs.task_world.allocation import METHODS, Allocation, TransportTask, allocate
from envs.task_world.executors import GridPlanner, boustrophedon, path_length, steer, tsp_order
from envs.task_world.job_allocation import JOB_METHODS, allocate_jobs, bundle_times, refusal
from envs.task_world.job_mission import JobMissionResult, JobMissionSetup, job_world, robot_spec, run_job_mission
from envs.task_world.jobs import JobExecutor, JobSpec, SkillCall, SkillOutcome, attempts_before_giving_up
from envs.task_world.mission import MISSIONS, MethodResult, MissionSetup, run_method
from envs.task_world.mission_objects import CoverageGrid, MapSpec, random_map
from envs.task_world.render import render_frame, save_gif
from envs.task_world.robots import ROBOT_TYPES, RobotSpec, make_robot
from envs.task_world.skill_calls import make_skill_calls
from envs.task_world.sensors import cast_rays, comm_adjacency, comm_components
from envs.task_world.team import Leg, Team
from envs.task_world.world import StepResult, TaskWorld

__all__ = ["METHODS", "Allocation", "TransportTask", "allocate", "GridPlanner", "boustrophedon", "path_length",
           "steer", "tsp_order", "MISSIONS", "MethodResult", "MissionSetup", "run_method", "CoverageGrid", "MapSpec",
           "random_map", "render_frame", "save_gif", "ROBOT_TYPES", "RobotSpec", "make_robot", "cast_rays",
           "comm_adjacency", "comm_components", "Leg", "Team", "StepResult", "TaskWorld",
           "JOB_METHODS", "allocate_jobs", "bundle_times", "refusal", "JobMissionResult", "JobMissionSetup",
           "job_world", "robot_spec", "run_job_mission", "JobExecutor", "JobSpec", "SkillCall", "SkillOutcome",
           "attempts_before_giving_up", "make_skill_calls"]
