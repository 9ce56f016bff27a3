<?xml version="1.0"?>
<!-- The dual XYZ testbed of Muramatsu & Hino, IEEE Access 11 (2023), section V.
     See README.md beside this file for the mechanism and the actuator map. -->
<robot name="dual_xyz">
  <material name="frame_grey"><color rgba="0.6 0.6 0.6 1"/></material>
  <material name="upper_blue"><color rgba="0.15 0.35 0.8 1"/></material>
  <material name="lower_orange"><color rgba="0.9 0.5 0.1 1"/></material>
  <material name="motor_black"><color rgba="0.1 0.1 0.1 1"/></material>
  <material name="tip_white"><color rgba="0.95 0.95 0.95 1"/></material>
  <link name="world"/>

  <!-- ===================== upper robot ===================== -->
  <link name="upper_column">
    <visual>
      <origin xyz="0 0 0.550" rpy="0 0 0"/>
      <geometry><box size="0.06 0.06 0.4"/></geometry>
      <material name="frame_grey"/>
    </visual>
  </link>
  <joint name="upper_column_mount" type="fixed">
    <parent link="world"/>
    <child link="upper_column"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <link name="upper_carriage">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.16"/>
      <inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.025" rpy="0 0 0"/>
      <geometry><box size="0.1 0.1 0.05"/></geometry>
      <material name="upper_blue"/>
    </visual>
  </link>
  <joint name="upper_z" type="prismatic">
    <parent link="upper_column"/>
    <child link="upper_carriage"/>
    <origin xyz="0 0 0.350" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.4" upper="0.4" effort="50" velocity="2"/>
  </joint>
  <!-- link 1: turns with the absolute angle th (motor on the carriage); massless,
       the motor rotor's inertia 3.8e-3 kg m^2 about the joint axis -->
  <link name="upper_link1">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0"/>
      <inertia ixx="2e-3" ixy="0" ixz="0" iyy="2e-3" iyz="0" izz="3.8e-3"/>
    </inertial>
    <visual>
      <origin xyz="0.15 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.012" length="0.3"/></geometry>
      <material name="upper_blue"/>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.03" length="0.04"/></geometry>
      <material name="motor_black"/>
    </visual>
  </link>
  <joint name="upper_shoulder" type="revolute">
    <parent link="upper_carriage"/>
    <child link="upper_link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="5" velocity="30"/>
  </joint>
  <!-- link 2: its absolute angle is th' + pi/2 (second motor on the carriage, belt
       drive); the URDF joint is relative, joint = th' - th, the pi/2 is in rpy -->
  <link name="upper_link2">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0"/>
      <inertia ixx="2e-3" ixy="0" ixz="0" iyy="2e-3" iyz="0" izz="3.8e-3"/>
    </inertial>
    <visual>
      <origin xyz="0.15 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.01" length="0.3"/></geometry>
      <material name="upper_blue"/>
    </visual>
    <visual>
      <origin xyz="0.3 0 -0.1750" rpy="0 0 0"/>
      <geometry><cylinder radius="0.008" length="0.3500"/></geometry>
      <material name="upper_blue"/>
    </visual>
    <visual>
      <origin xyz="0.3 0 -0.3500" rpy="0 0 0"/>
      <geometry><sphere radius="0.012"/></geometry>
      <material name="tip_white"/>
    </visual>
  </link>
  <joint name="upper_elbow" type="revolute">
    <parent link="upper_link1"/>
    <child link="upper_link2"/>
    <origin xyz="0.3 0 0" rpy="0 0 1.5707963267948966"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="5" velocity="30"/>
  </joint>
  <link name="upper_tip"/>
  <joint name="upper_tip_joint" type="fixed">
    <parent link="upper_link2"/>
    <child link="upper_tip"/>
    <origin xyz="0.3 0 -0.3500" rpy="3.141592653589793 0 0"/>
  </joint>

  <!-- ===================== lower robot ===================== -->
  <link name="lower_column">
    <visual>
      <origin xyz="0 0 -0.650" rpy="0 0 0"/>
      <geometry><box size="0.06 0.06 0.4"/></geometry>
      <material name="frame_grey"/>
    </visual>
  </link>
  <joint name="lower_column_mount" type="fixed">
    <parent link="world"/>
    <child link="lower_column"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <link name="lower_carriage">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.16"/>
      <inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.025" rpy="0 0 0"/>
      <geometry><box size="0.1 0.1 0.05"/></geometry>
      <material name="lower_orange"/>
    </visual>
  </link>
  <joint name="lower_z" type="prismatic">
    <parent link="lower_column"/>
    <child link="lower_carriage"/>
    <origin xyz="0 0 -0.450" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.4" upper="0.4" effort="50" velocity="2"/>
  </joint>
  <!-- link 1: turns with the absolute angle th (motor on the carriage); massless,
       the motor rotor's inertia 3.8e-3 kg m^2 about the joint axis -->
  <link name="lower_link1">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0"/>
      <inertia ixx="2e-3" ixy="0" ixz="0" iyy="2e-3" iyz="0" izz="3.8e-3"/>
    </inertial>
    <visual>
      <origin xyz="0.15 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.012" length="0.3"/></geometry>
      <material name="lower_orange"/>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.03" length="0.04"/></geometry>
      <material name="motor_black"/>
    </visual>
  </link>
  <joint name="lower_shoulder" type="revolute">
    <parent link="lower_carriage"/>
    <child link="lower_link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="5" velocity="30"/>
  </joint>
  <!-- link 2: its absolute angle is th' + pi/2 (second motor on the carriage, belt
       drive); the URDF joint is relative, joint = th' - th, the pi/2 is in rpy -->
  <link name="lower_link2">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0"/>
      <inertia ixx="2e-3" ixy="0" ixz="0" iyy="2e-3" iyz="0" izz="3.8e-3"/>
    </inertial>
    <visual>
      <origin xyz="0.15 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.01" length="0.3"/></geometry>
      <material name="lower_orange"/>
    </visual>
    <visual>
      <origin xyz="0.3 0 0.1750" rpy="0 0 0"/>
      <geometry><cylinder radius="0.008" length="0.3500"/></geometry>
      <material name="lower_orange"/>
    </visual>
    <visual>
      <origin xyz="0.3 0 0.3500" rpy="0 0 0"/>
      <geometry><sphere radius="0.012"/></geometry>
      <material name="tip_white"/>
    </visual>
  </link>
  <joint name="lower_elbow" type="revolute">
    <parent link="lower_link1"/>
    <child link="lower_link2"/>
    <origin xyz="0.3 0 0" rpy="0 0 1.5707963267948966"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="5" velocity="30"/>
  </joint>
  <link name="lower_tip"/>
  <joint name="lower_tip_joint" type="fixed">
    <parent link="lower_link2"/>
    <child link="lower_tip"/>
    <origin xyz="0.3 0 0.3500" rpy="0 0 0"/>
  </joint>
</robot>
