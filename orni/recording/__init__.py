"""Record, read, recover, watch and replay orni runs.

* :mod:`orni.recording.mcap_writer`  -- rosbag2-profile MCAP writer (schemas from installed ``.msg`` files).
* :mod:`orni.recording.mcap_reader`  -- read a recording into numpy time series (no ROS needed).
* :mod:`orni.recording.recover`      -- restore the complete chunks of a file whose writer was killed.
* :mod:`orni.recording.rerun_views`  -- rerun blueprint, 3-D ornithopter, batch (``send_columns``) logging.
* :mod:`orni.recording.replay`       -- republish a recording onto ROS topics with ``/clock``.

Only the writer's default QoS helpers and :mod:`replay` touch rclpy, and only lazily.
"""

#: The topics an orni run publishes, and their types.  The recorder records these plus any
#: other ``/orni/...`` topic it discovers.
ORNI_TOPICS = {
    "/clock": "rosgraph_msgs/msg/Clock",
    "/orni/state": "orni_msgs/msg/State",
    "/orni/tail_cmd": "orni_msgs/msg/TailCommand",
    "/orni/controller_status": "orni_msgs/msg/ControllerStatus",
    "/orni/pilot_cmd": "orni_msgs/msg/PilotCommand",
}

#: Name of the MCAP metadata record that makes a recording describe itself.
ORNI_METADATA_NAME = "orni"
