# Example parameters for scrpe_node (ROS units: metres, radians), made from the node's
# parameter table (scrpe_ros/ros/parameter_table.py: python -m scrpe_ros.ros.parameter_table
# --write); docs/node.md lists every parameter. Keyed /** (every node), so that a
# renamed or namespaced node reads it too.
#   scrpe_node --ros-args --params-file config/scrpe_node.yaml
#   ros2 launch scrpe_ros scrpe.launch.py
/**:
  ros__parameters:
    # robot YAML path, or a shipped name (puma600) found in
    # share/scrpe_ros/config/robots (installed) or config/robots (checkout)
    robot: puma600
    # error-parameter YAML (robot file units); seeds errors.*; empty: the robot file's
    # errors:, else zero; a file made for another robot (its fingerprint:) stops
    # start-up; its load term (gravity_load:) seeds errors.gravity_load
    errors_file: puma600
    # model order, 1 (Eq. 15) or 2 (Eq. 15 + 16)
    order: 2
    # model cache directory; empty: the default
    cache_dir: ''
    # frame_id of every output; empty: the robot's base frame (the robot file's
    # frames.base, the URDF's base link), else base_link
    base_frame: ''
    # joint states merge by name (several publishers, e.g. an arm and a gripper); a
    # merged state with a joint value older than this (s, header stamps) is stale: no
    # pose, counted in /diagnostics; settable at run time (ros2 param set)
    max_joint_age: 0.5
    # prepended to the robot file's joint names when matching joint states
    joint_prefix: ''
    # depth of the best-effort (sensor data) joint_states subscription
    qos_depth: 10
    # small-error bound on errors.d, errors.a and the frames' x, y, z (m)
    max_error_length: 0.05
    # small-error bound on errors.theta, errors.alpha, errors.beta and the frames' rx,
    # ry, rz (rad)
    max_error_angle: 0.1
    # write accepted updates back to errors_file (atomically, robot file units, with
    # robot: and fingerprint:, beside the joint-state stream: the newest update is
    # written last); an errors_file whose directory cannot be written stops start-up,
    # and an update while it cannot be is refused (...: errors could not be persisted
    # (persist_errors))
    persist_errors: false
    # seconds (steady time) between status lines and /diagnostics messages; under
    # use_sim_time with nothing on /clock they go on, with a warning every 5 s: waiting
    # for /clock; settable at run time (ros2 param set)
    status_period: 1.0
    # /diagnostics warns when a position error is over this (m); settable at run time
    # (ros2 param set)
    warn_position_error: 0.005
    # /diagnostics warns when an orientation error is over this (rad); settable at run
    # time (ros2 param set)
    warn_orientation_error: 0.01
    # /diagnostics warns when no usable joint state came for this long (s); settable at
    # run time (ros2 param set)
    stale_timeout: 1.0
    # most ~/markers messages per second (Hz); 0: no markers; settable at run time (ros2
    # param set)
    marker_rate: 10.0
    # length of the ~/markers error arrow per metre of position error (1 mm shows as 10
    # cm); settable at run time (ros2 param set)
    marker_scale: 100.0
    # The current error parameters (SI, one value per joint) are the parameters
    # errors.theta, errors.d, errors.a, errors.alpha, errors.beta (and errors.base,
    # errors.tool: x, y, z, rx, ry, rz; errors.gravity_load: the load term, k per
    # joint); set here they override errors_file, e.g.
    # errors.theta: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
