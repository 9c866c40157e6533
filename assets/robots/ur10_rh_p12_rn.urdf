<?xml version="1.0"?>
<!-- UR10 arm with a Robotis RH-P12-RN-like two-finger gripper, written for Mason from public facts:
     UR10 DH d1 0.1273, a2 -0.612, a3 -0.5723, d4 0.163941, d5 0.1157, d6 0.0922 m (frames laid out as in
     ROS-Industrial ur_description); link masses 7.1, 12.7, 4.27, 2.0, 2.0, 0.365 kg with cylinder inertias;
     gripper about 0.5 kg, stroke about 106 mm, one motor (rh_r1) driving four finger joints through a
     parallel linkage (the other three joints mimic it). Collision shapes are primitives.
     Frames: tool0 (flange, z along the tool axis), tcp (between the fingertips),
     fingertip_left / fingertip_right (gel centre, z pointing at the other finger). -->
<robot name="ur10_rh_p12_rn">
  <link name="world"/>

  <joint name="world_joint" type="fixed">
    <parent link="world"/>
    <child link="base_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>

  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0.019" rpy="0 0 0"/>
      <mass value="4.0"/>
      <inertia ixx="0.00610633" ixy="0" ixz="0" iyy="0.00610633" iyz="0" izz="0.01125"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0.019" rpy="0 0 0"/>
      <geometry><cylinder radius="0.075" length="0.038"/></geometry>
    </collision>
    <visual>
      <origin xyz="0 0 0.019" rpy="0 0 0"/>
      <geometry><cylinder radius="0.075" length="0.038"/></geometry>
    </visual>
  </link>

  <joint name="shoulder_pan_joint" type="revolute">
    <parent link="base_link"/>
    <child link="shoulder_link"/>
    <origin xyz="0 0 0.1273" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="330" velocity="2.094"/>
  </joint>

  <link name="shoulder_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="7.1"/>
      <inertia ixx="0.0291544" ixy="0" ixz="0" iyy="0.0291544" iyz="0" izz="0.0199687"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.075" length="0.18"/></geometry>
    </collision>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.075" length="0.18"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0.11 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.075" length="0.22"/></geometry>
    </collision>
    <visual>
      <origin xyz="0 0.11 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.075" length="0.22"/></geometry>
    </visual>
  </link>

  <joint name="shoulder_lift_joint" type="revolute">
    <parent link="shoulder_link"/>
    <child link="upper_arm_link"/>
    <origin xyz="0 0.220941 0" rpy="0 1.5707963267948966 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="330" velocity="2.094"/>
  </joint>

  <link name="upper_arm_link">
    <inertial>
      <origin xyz="0 0 0.306" rpy="0 0 0"/>
      <mass value="12.7"/>
      <inertia ixx="0.407822" ixy="0" ixz="0" iyy="0.407822" iyz="0" izz="0.02286"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0.306" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.612"/></geometry>
    </collision>
    <visual>
      <origin xyz="0 0 0.306" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.612"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 -0.086 0.612" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.065" length="0.2"/></geometry>
    </collision>
    <visual>
      <origin xyz="0 -0.086 0.612" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.065" length="0.2"/></geometry>
    </visual>
  </link>

  <joint name="elbow_joint" type="revolute">
    <parent link="upper_arm_link"/>
    <child link="forearm_link"/>
    <origin xyz="0 -0.1719 0.612" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="150" velocity="3.142"/>
  </joint>

  <link name="forearm_link">
    <inertial>
      <origin xyz="0 0 0.28615" rpy="0 0 0"/>
      <mass value="4.27"/>
      <inertia ixx="0.119214" ixy="0" ixz="0" iyy="0.119214" iyz="0" izz="0.0053375"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0.28615" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.5723"/></geometry>
    </collision>
    <visual>
      <origin xyz="0 0 0.28615" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.5723"/></geometry>
    </visual>
  </link>

  <joint name="wrist_1_joint" type="revolute">
    <parent link="forearm_link"/>
    <child link="wrist_1_link"/>
    <origin xyz="0 0 0.5723" rpy="0 1.5707963267948966 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="54" velocity="3.142"/>
  </joint>

  <link name="wrist_1_link">
    <inertial>
      <origin xyz="0 0.06 0" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.0034125" ixy="0" ixz="0" iyy="0.002025" iyz="0" izz="0.0034125"/>
    </inertial>
    <collision>
      <origin xyz="0 0.06 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.045" length="0.12"/></geometry>
    </collision>
    <visual>
      <origin xyz="0 0.06 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.045" length="0.12"/></geometry>
    </visual>
  </link>

  <joint name="wrist_2_joint" type="revolute">
    <parent link="wrist_1_link"/>
    <child link="wrist_2_link"/>
    <origin xyz="0 0.1149 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="54" velocity="3.142"/>
  </joint>

  <link name="wrist_2_link">
    <inertial>
      <origin xyz="0 0 0.058" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.0034125" ixy="0" ixz="0" iyy="0.0034125" iyz="0" izz="0.002025"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0.058" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.12"/></geometry>
    </collision>
    <visual>
      <origin xyz="0 0 0.058" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.12"/></geometry>
    </visual>
  </link>

  <joint name="wrist_3_joint" type="revolute">
    <parent link="wrist_2_link"/>
    <child link="wrist_3_link"/>
    <origin xyz="0 0 0.1157" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="54" velocity="3.142"/>
  </joint>

  <link name="wrist_3_link">
    <inertial>
      <origin xyz="0 0.07 0" rpy="0 0 0"/>
      <mass value="0.365"/>
      <inertia ixx="0.000260823" ixy="0" ixz="0" iyy="0.000369562" iyz="0" izz="0.000260823"/>
    </inertial>
    <collision>
      <origin xyz="0 0.07 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.045" length="0.05"/></geometry>
    </collision>
    <visual>
      <origin xyz="0 0.07 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.045" length="0.05"/></geometry>
    </visual>
  </link>

  <joint name="tool0_joint" type="fixed">
    <parent link="wrist_3_link"/>
    <child link="tool0"/>
    <origin xyz="0 0.0922 0" rpy="-1.5707963267948966 0 0"/>
  </joint>

  <link name="tool0"/>

  <joint name="gripper_mount_joint" type="fixed">
    <parent link="tool0"/>
    <child link="rh_p12_rn_base"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>

  <link name="rh_p12_rn_base">
    <inertial>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <mass value="0.3"/>
      <inertia ixx="0.0003125" ixy="0" ixz="0" iyy="0.0006725" iyz="0" izz="0.000485"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <geometry><box size="0.13 0.05 0.10"/></geometry>
    </collision>
    <visual>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <geometry><box size="0.13 0.05 0.10"/></geometry>
    </visual>
  </link>

  <joint name="tcp_joint" type="fixed">
    <parent link="rh_p12_rn_base"/>
    <child link="tcp"/>
    <origin xyz="0 0 0.18" rpy="0 0 0"/>
  </joint>

  <link name="tcp"/>

  <joint name="rh_r1" type="revolute">
    <parent link="rh_p12_rn_base"/>
    <child link="rh_p12_rn_r1"/>
    <origin xyz="0.058 0 0.10" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0" upper="1.1" effort="20.4" velocity="2.0"/>
  </joint>

  <link name="rh_p12_rn_r1">
    <inertial>
      <origin xyz="0 0 0.03" rpy="0 0 0"/>
      <mass value="0.04"/>
      <inertia ixx="1.275e-05" ixy="0" ixz="0" iyy="1.23333e-05" iyz="0" izz="1.08333e-06"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0.03" rpy="0 0 0"/>
      <geometry><box size="0.01 0.015 0.06"/></geometry>
    </collision>
    <visual>
      <origin xyz="0 0 0.03" rpy="0 0 0"/>
      <geometry><box size="0.01 0.015 0.06"/></geometry>
    </visual>
  </link>

  <joint name="rh_r2" type="revolute">
    <parent link="rh_p12_rn_r1"/>
    <child link="rh_p12_rn_r2"/>
    <origin xyz="0 0 0.06" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0" upper="1.1" effort="20.4" velocity="2.0"/>
    <mimic joint="rh_r1" multiplier="1" offset="0"/>
  </joint>

  <link name="rh_p12_rn_r2">
    <inertial>
      <origin xyz="0 0 0.02" rpy="0 0 0"/>
      <mass value="0.06"/>
      <inertia ixx="1.25e-05" ixy="0" ixz="0" iyy="8.5e-06" iyz="0" izz="5e-06"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0.02" rpy="0 0 0"/>
      <geometry><box size="0.01 0.03 0.04"/></geometry>
    </collision>
    <visual>
      <origin xyz="0 0 0.02" rpy="0 0 0"/>
      <geometry><box size="0.01 0.03 0.04"/></geometry>
    </visual>
  </link>

  <joint name="fingertip_right_joint" type="fixed">
    <parent link="rh_p12_rn_r2"/>
    <child link="fingertip_right"/>
    <origin xyz="-0.005 0 0.02" rpy="0 -1.5707963267948966 0"/>
  </joint>

  <link name="fingertip_right"/>

  <joint name="rh_l1" type="revolute">
    <parent link="rh_p12_rn_base"/>
    <child link="rh_p12_rn_l1"/>
    <origin xyz="-0.058 0 0.10" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0" upper="1.1" effort="20.4" velocity="2.0"/>
    <mimic joint="rh_r1" multiplier="1" offset="0"/>
  </joint>

  <link name="rh_p12_rn_l1">
    <inertial>
      <origin xyz="0 0 0.03" rpy="0 0 0"/>
      <mass value="0.04"/>
      <inertia ixx="1.275e-05" ixy="0" ixz="0" iyy="1.23333e-05" iyz="0" izz="1.08333e-06"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0.03" rpy="0 0 0"/>
      <geometry><box size="0.01 0.015 0.06"/></geometry>
    </collision>
    <visual>
      <origin xyz="0 0 0.03" rpy="0 0 0"/>
      <geometry><box size="0.01 0.015 0.06"/></geometry>
    </visual>
  </link>

  <joint name="rh_l2" type="revolute">
    <parent link="rh_p12_rn_l1"/>
    <child link="rh_p12_rn_l2"/>
    <origin xyz="0 0 0.06" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0" upper="1.1" effort="20.4" velocity="2.0"/>
    <mimic joint="rh_r1" multiplier="1" offset="0"/>
  </joint>

  <link name="rh_p12_rn_l2">
    <inertial>
      <origin xyz="0 0 0.02" rpy="0 0 0"/>
      <mass value="0.06"/>
      <inertia ixx="1.25e-05" ixy="0" ixz="0" iyy="8.5e-06" iyz="0" izz="5e-06"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0.02" rpy="0 0 0"/>
      <geometry><box size="0.01 0.03 0.04"/></geometry>
    </collision>
    <visual>
      <origin xyz="0 0 0.02" rpy="0 0 0"/>
      <geometry><box size="0.01 0.03 0.04"/></geometry>
    </visual>
  </link>

  <joint name="fingertip_left_joint" type="fixed">
    <parent link="rh_p12_rn_l2"/>
    <child link="fingertip_left"/>
    <origin xyz="0.005 0 0.02" rpy="0 1.5707963267948966 0"/>
  </joint>

  <link name="fingertip_left"/>

</robot>
