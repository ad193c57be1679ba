# Example parameters for scrpe_node (ROS units: metres, radians).
#   scrpe_node --ros-args --params-file config/scrpe_node.yaml
#   ros2 launch scrpe_ros scrpe.launch.py
# robot and errors_file take a path or the name of a shipped file
# (config/robots/<name>.yaml, config/errors/<name>.yaml).
scrpe_node:
  ros__parameters:
    robot: puma600
    errors_file: puma600        # seeds errors.*; empty: the robot file's errors, else zero
                                # (another robot's file, by its fingerprint, is refused)
    order: 2                    # 1: Eq. 15, 2: Eq. 15 + 16
    cache_dir: ''               # compiled-model cache; empty: the default
    base_frame: ''              # frame_id of every output; empty: the robot's base frame
                                # (frames.base of the robot file), else base_link
    max_joint_age: 0.5          # s: joint states merge by name; older joint values are stale
    joint_prefix: ''            # joint_states names = joint_prefix + robot joint names
    qos_depth: 10               # joint_states subscription (best effort, keep last)
    max_error_length: 0.05      # m, bound on errors.d and errors.a
    max_error_angle: 0.1        # rad, bound on errors.theta, errors.alpha, errors.beta
    persist_errors: false       # write accepted updates back to errors_file
    status_period: 1.0          # s between status lines and /diagnostics messages
    warn_position_error: 0.005  # m: /diagnostics WARN when a position error is over this
    warn_orientation_error: 0.01  # rad: the same for the orientation error
    stale_timeout: 1.0          # s: /diagnostics WARN when no usable joint state came for this long
    marker_rate: 10.0           # Hz, most ~/markers messages per second; 0: no markers
    marker_scale: 100.0         # ~/markers error arrow length per metre of error (1 mm -> 10 cm)
    # The current error parameters (SI, one value per joint) are the parameters
    # errors.theta, errors.d, errors.a, errors.alpha, errors.beta; set here they
    # override errors_file, e.g.
    # errors.theta: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
