"""The per-step rules of a plant episode, once, as kernels (``orni_sim.base.kernelkit``):

* :func:`failure_due` -- a scheduled failure acts from the first step with t_k >= t_onset (1e-9 s
  tolerance against the accumulated t_k): ``episode.FailureSchedule`` and the lane loop;
* :func:`divergence_code` -- which of ``scenario.DIVERGENCE_LIMITS`` a state left (``DIV_*``):
  ``scenario.diverged_reason`` and the lane loop;
* :func:`ros_round_trip` -- a scaled value through the ROS message and back, ``(x * k) * (1 / k)``
  (sign flips are exact): ``ros.frames.controller_view`` and the lane loop's controller view.

The actuator rule (``command_within_limits``) and the attitude (``quat_to_euler``) are flight-model
kernels (:mod:`orni_sim.model.kernels`; this module is not part of that namespace).  Python callers use
the plain form (:data:`plain`, the same code objects); the lane loop (``orni.lane_kernels``) calls them
compiled.
"""
from __future__ import annotations

import math

from orni_sim.base.kernelkit import KernelSet

kernel = KernelSet(__name__, __file__)

#: divergence codes (:func:`divergence_code`); the messages are ``scenario.diverged_reason``'s
DIV_NONE, DIV_NONFINITE, DIV_ALPHA, DIV_THETA, DIV_Q, DIV_AIRSPEED = range(6)
#: tolerance of a failure onset against the accumulated step time (s)
ONSET_TOLERANCE_S = 1e-9


@kernel
def failure_due(onset_s, t_s):
    """True if a failure with onset ``onset_s`` acts at the step at ``t_s`` (s)."""
    return onset_s <= t_s + ONSET_TOLERANCE_S


@kernel
def divergence_code(alpha_rad, theta_rad, q_radps, airspeed_fts, abs_alpha_rad, abs_theta_rad, abs_q_radps,
                    min_airspeed_fts, max_airspeed_fts):
    """``DIV_*``: the first limit the state left, in the order non-finite, alpha, theta, q, airspeed."""
    if not (math.isfinite(alpha_rad) and math.isfinite(theta_rad) and math.isfinite(q_radps)
            and math.isfinite(airspeed_fts)):
        return DIV_NONFINITE
    if abs(alpha_rad) > abs_alpha_rad:
        return DIV_ALPHA
    if abs(theta_rad) > abs_theta_rad:
        return DIV_THETA
    if abs(q_radps) > abs_q_radps:
        return DIV_Q
    if not min_airspeed_fts <= airspeed_fts <= max_airspeed_fts:
        return DIV_AIRSPEED
    return DIV_NONE


@kernel
def ros_round_trip(x, to_wire, from_wire):
    """A model value through a ROS field and back: ``(x * to_wire) * from_wire`` (e.g. ft -> m -> ft)."""
    return (x * to_wire) * from_wire


#: the plain-Python form of these kernels (the same code objects)
plain = kernel.plain_module()
