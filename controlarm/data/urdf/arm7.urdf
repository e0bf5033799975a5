<?xml version="1.0"?>
<!-- A 7-joint collaborative-style arm written for controlarm (BSD-3-Clause, as
     the package). Its joint geometry follows the common Panda-like layout
     (alternating +-90 degree joint frames, small elbow offsets); the inertial
     data are made up for testing. A hand with two prismatic fingers hangs off
     the flange, so the tree branches: read it with tip_link="hand" (the
     fingers are then locked and merged), or tip_link="left_finger". No meshes. -->
<robot name="arm7">
  <link name="base">
    <inertial>
      <origin xyz="-0.04 0 0.05" rpy="0 0 0"/>
      <mass value="2.5"/>
      <inertia ixx="0.009" ixy="0" ixz="0.0005" iyy="0.012" iyz="0" izz="0.011"/>
    </inertial>
  </link>
  <joint name="joint1" type="revolute">
    <parent link="base"/>
    <child link="link1"/>
    <origin xyz="0 0 0.333" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="87" velocity="2.175"/>
    <dynamics damping="0.2" friction="0.05"/>
  </joint>
  <link name="link1">
    <inertial>
      <origin xyz="0.003 -0.03 -0.07" rpy="0 0 0"/>
      <mass value="3.06"/>
      <inertia ixx="0.0703" ixy="-0.0001" ixz="0.0068" iyy="0.0706" iyz="0.0192" izz="0.0091"/>
    </inertial>
  </link>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0 0 0" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.7628" upper="1.7628" effort="87" velocity="2.175"/>
    <dynamics damping="0.2" friction="0.05"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="-0.003 -0.03 0.03" rpy="0.1 0 0"/>
      <mass value="2.34"/>
      <inertia ixx="0.008" ixy="-0.004" ixz="0.0103" iyy="0.0281" iyz="0.0007" izz="0.0258"/>
    </inertial>
  </link>
  <joint name="joint3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0 -0.316 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="87" velocity="2.175"/>
    <dynamics damping="0.2" friction="0.05"/>
  </joint>
  <link name="link3">
    <inertial>
      <origin xyz="0.03 0.04 -0.07" rpy="0 0 0"/>
      <mass value="2.36"/>
      <inertia ixx="0.0372" ixy="-0.0048" ixz="-0.0114" iyy="0.0361" iyz="-0.0128" izz="0.0108"/>
    </inertial>
  </link>
  <joint name="joint4" type="revolute">
    <parent link="link3"/>
    <child link="link4"/>
    <origin xyz="0.0825 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.0718" upper="-0.0698" effort="87" velocity="2.175"/>
    <dynamics damping="0.2" friction="0.05"/>
  </joint>
  <link name="link4">
    <inertial>
      <origin xyz="-0.05 0.1 0.03" rpy="0 0.2 0"/>
      <mass value="2.38"/>
      <inertia ixx="0.026" ixy="0.0078" ixz="-0.0013" iyy="0.0195" iyz="0.0086" izz="0.0283"/>
    </inertial>
  </link>
  <joint name="joint5" type="revolute">
    <parent link="link4"/>
    <child link="link5"/>
    <origin xyz="-0.0825 0.384 0" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="12" velocity="2.61"/>
    <dynamics damping="0.2" friction="0.05"/>
  </joint>
  <link name="link5">
    <inertial>
      <origin xyz="-0.01 0.04 -0.11" rpy="0 0 0"/>
      <mass value="2.74"/>
      <inertia ixx="0.0356" ixy="-0.0022" ixz="-0.0071" iyy="0.0294" iyz="-0.0002" izz="0.0086"/>
    </inertial>
  </link>
  <joint name="joint6" type="revolute">
    <parent link="link5"/>
    <child link="link6"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.0175" upper="3.7525" effort="12" velocity="2.61"/>
    <dynamics damping="0.2" friction="0.05"/>
  </joint>
  <link name="link6">
    <inertial>
      <origin xyz="0.06 -0.01 0.01" rpy="0 0 0.1"/>
      <mass value="1.55"/>
      <inertia ixx="0.002" ixy="0.0001" ixz="0.0011" iyy="0.004" iyz="-0.0001" izz="0.0054"/>
    </inertial>
  </link>
  <joint name="joint7" type="revolute">
    <parent link="link6"/>
    <child link="link7"/>
    <origin xyz="0.088 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="12" velocity="2.61"/>
    <dynamics damping="0.2" friction="0.05"/>
  </joint>
  <link name="link7">
    <inertial>
      <origin xyz="0.01 0.01 0.08" rpy="0 0 0"/>
      <mass value="0.54"/>
      <inertia ixx="0.0125" ixy="-0.0004" ixz="-0.0011" iyy="0.01" iyz="-0.0007" izz="0.0048"/>
    </inertial>
  </link>
  <joint name="flange_joint" type="fixed">
    <parent link="link7"/>
    <child link="flange"/>
    <origin xyz="0 0 0.107" rpy="0 0 0"/>
  </joint>
  <link name="flange"/>
  <joint name="hand_joint" type="fixed">
    <parent link="flange"/>
    <child link="hand"/>
    <origin xyz="0 0 0" rpy="0 0 -0.7853981633974483"/>
  </joint>
  <link name="hand">
    <inertial>
      <origin xyz="-0.01 0 0.03" rpy="0 0 0"/>
      <mass value="0.73"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.0025" iyz="0" izz="0.0017"/>
    </inertial>
  </link>
  <joint name="left_finger_joint" type="prismatic">
    <parent link="hand"/>
    <child link="left_finger"/>
    <origin xyz="0 0 0.0584" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0.0" upper="0.04" effort="20" velocity="0.2"/>
  </joint>
  <link name="left_finger">
    <inertial>
      <origin xyz="0 0.01 0.02" rpy="0 0 0"/>
      <mass value="0.015"/>
      <inertia ixx="2.4e-06" ixy="0" ixz="0" iyy="2.4e-06" iyz="0" izz="1.1e-06"/>
    </inertial>
  </link>
  <joint name="right_finger_joint" type="prismatic">
    <parent link="hand"/>
    <child link="right_finger"/>
    <origin xyz="0 0 0.0584" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0.0" upper="0.04" effort="20" velocity="0.2"/>
  </joint>
  <link name="right_finger">
    <inertial>
      <origin xyz="0 0.01 0.02" rpy="0 0 0"/>
      <mass value="0.015"/>
      <inertia ixx="2.4e-06" ixy="0" ixz="0" iyy="2.4e-06" iyz="0" izz="1.1e-06"/>
    </inertial>
  </link>
</robot>
