"""The robots' skills: EvoPose (pose from an image by evolution, tracking) and its peers, the
satellite approach, point clouds and point pair features, calibration, the 5-DOF arm, the
vision-host/controller link, bin picking, and one skill attempt at the moment of use."""
from agents.skills.evopose import EvoPoseConfig, PoseResult, PoseTracker, estimate_pose  # noqa: E501
from agents.skills.pointcloud import deproject, voxel_downsample, uniform_downsample, remove_statistical_outliers, estimate_normals, normalise, sample_mesh_area_weighted, sample_mesh_poisson_disk, read_ply, write_ply  # noqa: E501
from agents.skills.ppf import PPFMatcher, ppf_feature  # noqa: E501
from agents.skills.calibration import fit_extrinsics, find_colour_centre, hsv_mask, marker_centre, calibration_error, calibrate_intrinsics  # noqa: E501
from agents.skills.arm import SEED_ARM, forward_kinematics, solve_ik, top_down_ik, choose_reachable_grasp, joint_trajectory, quintic_duration, pick_motion_time, repeatability_report  # noqa: E501
from agents.skills.link import ControllerServer, LinkClient, LinkError, MessageError  # noqa: E501
from agents.skills.evopose_capability import NO_POSE, PoseCapability, measure_pose_capability  # noqa: E501
from agents.skills.bin_picking import BinPickingSkill, SkillFigures, Workspace  # noqa: E501
from agents.skills.skill_use import BinPickUse, PoseUse, SkillAttempt, relative_pose  # noqa: E501
from agents.skills.pose_peers import MissingPeer, solve_cma, solve_pnp_known  # noqa: E501
from agents.skills.satellite_world import MU_EARTH, PORT_AXES_BODY, AlphaBeta, AttitudeFilter, TumblingBody, angle_between_deg, camera_rotation, cw_accel, cw_stm, docking_attitude_error_deg, facing_port, great_circle, mean_motion, render_corners, slew, synchronised_reference  # noqa: E501
from agents.skills.satellite_approach import APPROACH_BRAKING, FRESH_FIX_S, PHASES, POSE_METHODS, ApproachMission, ApproachPlan, ChaserCameras, ChaserSpec, TargetSpec, approach_profile, approach_steps, fly_approach, phase_reference  # noqa: E501
