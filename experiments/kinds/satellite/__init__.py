"""Experiment kind ``satellite``: vision-based relative navigation of a servicing chaser to a
tumbling target, with EvoPose in the guidance loop (the seed's satellite servicing mission).

The target tumbles torque-free; the chaser moves by the Clohessy-Wiltshire equations; its
camera images the target's corners (shadows drop points, reflections add false ones); a pose
method estimates the target's pose in each frame; the guidance flies the seed's phases —
ballistic, reaching, inspection fly-around, (alignment,) final approach along V-bar or R-bar,
capture — from the *estimated* relative state. The simulation and the flight loop are library
code: :mod:`agents.skills.satellite_world` and :mod:`agents.skills.satellite_approach`
(:func:`~agents.skills.satellite_approach.fly_approach`); this package maps the config onto
them (``schema.py``, ``run.py``), records every step and plots (``plots.py``).

**Guidance** (``mission.guidance``):

- ``"attitude"`` (default): the early phases (ballistic, reaching, inspection) use the
  estimated position only. After the inspection the chaser docks with the target's port:
  *alignment* flies it, at ``inspection_range``, along a great circle *in the target's body
  frame* (at ``align_rate_deg_s``) onto the axis of the port facing it, turning with the
  target; the *final approach* closes along that rotating port axis with the old speed
  profile. Both use the target's attitude and rate estimated from the pose method's rotation
  (an SO(3) alpha-beta filter over the fixes, :class:`~agents.skills.satellite_world.AttitudeFilter`;
  never the ground truth), with the reference's velocity and acceleration fed forward and
  the PD at ``chaser.dock_bandwidth``; the chaser's docking axis slews (at most
  ``chaser.slew_rate_deg_s``) onto the estimated port axis one step ahead.
- ``"position"``: the old behaviour — down the fixed LVLH V-bar / R-bar axis on the estimated
  position only, the docking axis pointing at the target.

**Ports.** The satellite model looks the same after a 180 deg turn about any body axis, so the
image cannot tell its +x face from its -x face: the target carries a port on both, and the
chaser docks with the one facing it (:data:`agents.skills.satellite_world.PORT_AXES_BODY`).
The corridor along body x is clear of the solar panels.

**Cameras.** A far-range camera (``camera.focal_px``) and a wide-angle near-range camera
(``camera.near_focal_px``) on the same boresight; the near one images the target while the
estimated range is below ``camera.near_range_m`` (1 m hysteresis). At ``focal_px = 800`` the
panels leave the frame below about 9 m and EvoPose's fits break (measured with the far camera
alone: 4 of 6 R-bar and 1 of 6 V-bar seeds missed the port, the attitude estimate coasting on
a stale rate once the fits were lost); the pose track carries over the switch
(:meth:`agents.skills.evopose.PoseTracker.set_intrinsics`).

**Docking success** (one contact per mission, judged on the truth). Contact happens on the
final approach at the first step whose estimated range is within 0.1 m of ``capture_range``
(the capture mechanism's reach from the target centre) and, for attitude guidance, whose
go / no-go on the estimates passes: an attitude fix at most
:data:`~agents.skills.satellite_approach.FRESH_FIX_S` s old, the docking axis within half
``attitude_tolerance_deg`` of the estimated port axis, the estimated lateral offset from that
axis below half ``capture_tolerance`` (a no-go keeps flying). The contact docks when, with
``p`` the true axis of the port facing the chaser: the range error along ``p`` and the lateral
offset from it are both <= ``capture_tolerance`` (m), the chaser's speed relative to the
target's surface there (``|v - w x r|``) is <= ``capture_speed`` (m/s), and the angle
between the chaser's docking axis and ``-p`` is <= ``attitude_tolerance_deg``
(default 5 deg, a typical docking-mechanism misalignment limit). A failed contact ends the
mission (``final_phase = "contact_failed"``); no contact by ``max_time_s`` is a timeout; a
true range below ``keep_out`` is a collision.

Methods (``methods``), each flying its own mission from the same start: ``evopose``
(:class:`agents.skills.evopose.PoseTracker`, Table 1 techniques on), ``evopose_no_tracking``
(a fresh EvoPose search each frame, same frame budget), ``solvepnp_known_correspondences``
(OpenCV given the true correspondences: the ideal sensor), ``cma`` (CMA-ES each frame with the
frame budget; slow in Python — off by default), ``ground_truth`` (the true pose every frame:
the bound on what the guidance can do).

Summary per method: ``success_rate`` (frames with rotation error < 5 deg and translation error
< 5 %), ``median_rot_err_deg``, ``median_trans_err_rel``, ``evaluations`` and ``wall_s`` (per
frame), ``guidance``, ``docked``, ``contact`` (reached contact), ``dock_failure`` (the failed
criteria, comma-separated among range, lateral, speed, attitude, or timeout / collision; empty
when docked), at contact (``None`` without one) ``attitude_error_deg``,
``contact_position_error_m`` (to the port's capture point), ``contact_range_error_m``,
``contact_lateral_m``, ``contact_speed_m_s``, ``position_estimate_error_m`` (the chaser's
estimate of its own position) and ``port_estimate_error_deg`` (estimated vs true port axis;
attitude guidance only); ``closest_approach_m`` (true, to the target centre), ``delta_v``
(m/s, sum of |a| dt), ``duration_s`` (time to contact), ``collision``, ``final_phase`` and
``per_phase`` errors.
"""

from experiments.kinds.satellite.plots import plot
from experiments.kinds.satellite.run import plan_from_config, run
from experiments.kinds.satellite.schema import ChaserCamera, Chaser, Mission, Orbit, SatelliteConfig, Target
from experiments.registry import Kind, register

__all__ = ["SatelliteConfig", "Orbit", "Target", "Chaser", "Mission", "ChaserCamera", "plan_from_config", "run",
           "plot", "KIND"]

KIND = register(Kind(name="satellite", schema=SatelliteConfig, run=run, plot=plot,
                     description="chaser docks with a tumbling target, EvoPose in the guidance loop (CW)"))
