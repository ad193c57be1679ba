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
