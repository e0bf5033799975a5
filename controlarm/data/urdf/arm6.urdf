<?xml version="1.0"?>
<!-- A 6-joint industrial-style arm written for controlarm (BSD-3-Clause, as the
     package). Its joint geometry follows the common UR5-like layout (shoulder
     offset, two long links, three wrist joints); the inertial data are made up
     for testing: off-diagonal inertia terms, offset and rotated inertial frames,
     a fixed flange and tool frame merged into the last link, a continuous last
     joint, damping and friction. No meshes. -->
<robot name="arm6">
  <link name="world"/>
  <joint name="world_joint" type="fixed">
    <parent link="world"/>
    <child link="base_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0.03" rpy="0 0 0"/>
      <mass value="4.0"/>
      <inertia ixx="0.0061" ixy="0" ixz="0" iyy="0.0061" iyz="0" izz="0.0056"/>
    </inertial>
  </link>
  <joint name="shoulder_pan_joint" type="revolute">
    <parent link="base_link"/>
    <child link="shoulder_link"/>
    <origin xyz="0 0 0.089159" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.2832" upper="6.2832" effort="150" velocity="3.15"/>
    <dynamics damping="0.5" friction="0.1"/>
  </joint>
  <link name="shoulder_link">
    <inertial>
      <origin xyz="0 0.01 -0.02" rpy="0 0 0"/>
      <mass value="3.7"/>
      <inertia ixx="0.0149" ixy="0.0002" ixz="-0.0001" iyy="0.0149" iyz="0.0003" izz="0.0104"/>
    </inertial>
  </link>
  <joint name="shoulder_lift_joint" type="revolute">
    <parent link="shoulder_link"/>
    <child link="upper_arm_link"/>
    <origin xyz="0 0.13585 0" rpy="0 1.5707963267948966 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-6.2832" upper="6.2832" effort="150" velocity="3.15"/>
    <dynamics damping="0.5" friction="0.1"/>
  </joint>
  <link name="upper_arm_link">
    <inertial>
      <origin xyz="0.005 -0.01 0.28" rpy="0.02 0 0.01"/>
      <mass value="8.393"/>
      <inertia ixx="0.2269" ixy="0.0011" ixz="-0.0034" iyy="0.2259" iyz="0.0021" izz="0.0151"/>
    </inertial>
  </link>
  <joint name="elbow_joint" type="revolute">
    <parent link="upper_arm_link"/>
    <child link="forearm_link"/>
    <origin xyz="0 -0.1197 0.425" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.1416" upper="3.1416" effort="150" velocity="3.15"/>
    <dynamics damping="0.3" friction="0.05"/>
  </joint>
  <link name="forearm_link">
    <inertial>
      <origin xyz="0 0.005 0.196" rpy="0 0 0"/>
      <mass value="2.275"/>
      <inertia ixx="0.0312" ixy="-0.0004" ixz="0.0006" iyy="0.0311" iyz="0.0009" izz="0.0041"/>
    </inertial>
  </link>
  <joint name="wrist_1_joint" type="revolute">
    <parent link="forearm_link"/>
    <child link="wrist_1_link"/>
    <origin xyz="0 0 0.39225" rpy="0 1.5707963267948966 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-6.2832" upper="6.2832" effort="28" velocity="3.2"/>
    <dynamics damping="0.1" friction="0.02"/>
  </joint>
  <link name="wrist_1_link">
    <inertial>
      <origin xyz="0 0.09 0.002" rpy="0.1 -0.05 0"/>
      <mass value="1.219"/>
      <inertia ixx="0.0022" ixy="0.0001" ixz="0.0" iyy="0.0021" iyz="-0.0001" izz="0.002"/>
    </inertial>
  </link>
  <joint name="wrist_2_joint" type="revolute">
    <parent link="wrist_1_link"/>
    <child link="wrist_2_link"/>
    <origin xyz="0 0.093 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.2832" upper="6.2832" effort="28" velocity="3.2"/>
    <dynamics damping="0.1" friction="0.02"/>
  </joint>
  <link name="wrist_2_link">
    <inertial>
      <origin xyz="0.001 0 0.09465" rpy="0 0 0.3"/>
      <mass value="1.219"/>
      <inertia ixx="0.0022" ixy="0" ixz="0.0001" iyy="0.0021" iyz="0" izz="0.002"/>
    </inertial>
  </link>
  <joint name="wrist_3_joint" type="continuous">
    <parent link="wrist_2_link"/>
    <child link="wrist_3_link"/>
    <origin xyz="0 0 0.09465" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="28" velocity="3.2"/>
    <dynamics damping="0.05" friction="0.01"/>
  </joint>
  <link name="wrist_3_link">
    <inertial>
      <origin xyz="0 0.0615 0.002" rpy="0 0 0"/>
      <mass value="0.1879"/>
      <inertia ixx="0.000132" ixy="0" ixz="0" iyy="0.000192" iyz="1e-05" izz="0.000132"/>
    </inertial>
  </link>
  <joint name="flange_joint" type="fixed">
    <parent link="wrist_3_link"/>
    <child link="flange"/>
    <origin xyz="0 0.0823 0" rpy="0 0 1.5707963267948966"/>
  </joint>
  <link name="flange">
    <inertial>
      <origin xyz="0 0 0.03" rpy="0 0 0"/>
      <mass value="0.35"/>
      <inertia ixx="0.0003" ixy="0" ixz="0" iyy="0.0003" iyz="0" izz="0.0002"/>
    </inertial>
  </link>
  <joint name="tool_joint" type="fixed">
    <parent link="flange"/>
    <child link="tool0"/>
    <origin xyz="0 0 0.06" rpy="0 0 0"/>
  </joint>
  <link name="tool0"/>
</robot>
