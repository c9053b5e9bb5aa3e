"""ROS plumbing shared by every orni node, the recorder, the viewer and the CLI.

* :mod:`~orni_sim.ros.network`, :mod:`~orni_sim.ros.env` -- the DDS policy (closed to the network).
* :mod:`~orni_sim.ros.topics` -- topic and service names, the SIL QoS.
* :mod:`~orni_sim.ros.runner` -- a node's ``main()``: signals, parameters, executor, exit codes.
* :mod:`~orni_sim.ros.frames` -- THE converter between the model (thesis units, FRD/NED) and the
  wire (SI, REP-103 FLU/ENU), driven by one field schema.
* :mod:`~orni_sim.ros.cdr`, :mod:`~orni_sim.ros.wire` -- the one CDR codec and the serialized
  publish/take path; result-file logging.
"""
