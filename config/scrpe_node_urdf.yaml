# Example parameters for scrpe_node with the robot given as URDF text (ROS units).
#   scrpe_node --ros-args --params-file config/scrpe_node_urdf.yaml
# robot_description is what robot_state_publisher holds (here the ur5e URDF of
# config/urdf/ur5e.urdf); leave it and robot empty to take the URDF from the
# robot_description topic instead. Joint states are matched by URDF joint names.
# Keyed /** (every node), so that a renamed or namespaced node reads it too.
/**:
  ros__parameters:
    base_link: base_link        # chain start; empty: the URDF's root link
    tip_link: tool0             # chain end (tool point); empty: the single leaf
    order: 2
    base_frame: ''              # frame_id of every output; empty: the chain's base link
    # Base and tool errors (x, y, z m, rx, ry, rz rad), like errors.theta ... errors.beta:
    errors.base: [0.0005, -0.0003, 0.0, 0.0, 0.0, 0.0004]
    errors.tool: [0.0, 0.0, 0.0008, 0.0002, 0.0, 0.0]
    robot_description: |
      <?xml version="1.0"?>
      <!-- ur5e as a URDF, written from its DH table (config/robots/ur5e.yaml) by
           test/test_urdf.py::ur_urdf, for the README's import-urdf round trip.
           Not the URDF of ur_description (whose frames differ); the same kinematics. -->
      <robot name="ur5e">
        <link name="base_link"/>
        <link name="shoulder_link"/>
        <link name="upper_arm_link"/>
        <link name="forearm_link"/>
        <link name="wrist_1_link"/>
        <link name="wrist_2_link"/>
        <link name="wrist_3_link"/>
        <link name="tool0"/>
        <joint name="shoulder_pan_joint" type="revolute"><parent link="base_link"/><child link="shoulder_link"/><origin xyz="0.0 0.0 0.1625" rpy="0.0 -0.0 0.0"/><axis xyz="0 0 1"/><limit lower="-6.283185307179586" upper="6.283185307179586" effort="1" velocity="1"/></joint>
        <joint name="shoulder_lift_joint" type="revolute"><parent link="shoulder_link"/><child link="upper_arm_link"/><origin xyz="0.0 0.0 0.0" rpy="1.5707963267948966 -0.0 0.0"/><axis xyz="0 0 1"/><limit lower="-6.283185307179586" upper="6.283185307179586" effort="1" velocity="1"/></joint>
        <joint name="elbow_joint" type="revolute"><parent link="upper_arm_link"/><child link="forearm_link"/><origin xyz="-0.425 0.0 0.0" rpy="0.0 -0.0 0.0"/><axis xyz="0 0 1"/><limit lower="-6.283185307179586" upper="6.283185307179586" effort="1" velocity="1"/></joint>
        <joint name="wrist_1_joint" type="revolute"><parent link="forearm_link"/><child link="wrist_1_link"/><origin xyz="-0.3922 0.0 0.1333" rpy="0.0 -0.0 0.0"/><axis xyz="0 0 1"/><limit lower="-6.283185307179586" upper="6.283185307179586" effort="1" velocity="1"/></joint>
        <joint name="wrist_2_joint" type="revolute"><parent link="wrist_1_link"/><child link="wrist_2_link"/><origin xyz="0.0 -0.0997 6.1048642937495555e-18" rpy="1.5707963267948966 -0.0 0.0"/><axis xyz="0 0 1"/><limit lower="-6.283185307179586" upper="6.283185307179586" effort="1" velocity="1"/></joint>
        <joint name="wrist_3_joint" type="revolute"><parent link="wrist_2_link"/><child link="wrist_3_link"/><origin xyz="0.0 0.0996 6.098741059753818e-18" rpy="-1.5707963267948966 -0.0 0.0"/><axis xyz="0 0 1"/><limit lower="-6.283185307179586" upper="6.283185307179586" effort="1" velocity="1"/></joint>
        <joint name="flange-tool0" type="fixed"><parent link="wrist_3_link"/><child link="tool0"/><origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/></joint>
      </robot>
