<?xml version="1.0"?>
<robot xmlns:softleg="https://softleg.dev/description" name="softleg_tentacle">
  <!-- softleg tentacle: 5 uniform links of length 0.1 m and mass 0.05 kg standing on revolute joints about +y, each with a series-elastic spring of stiffness 2.6977500000000005 N m/rad at rest upright (k = 2 g sum of the moments above each joint: stable upright). Axes x forward, z up. -->
  <material name="link">
    <color rgba="0.25 0.45 0.85 1.0" />
  </material>
  <material name="body">
    <color rgba="0.85 0.35 0.2 1.0" />
  </material>
  <material name="foot">
    <color rgba="0.2 0.2 0.2 1.0" />
  </material>
  <softleg:gravity value="9.81" />
  <link name="base">
    <visual>
      <origin xyz="0.0 0.0 0.0" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.03" />
      </geometry>
      <material name="foot" />
    </visual>
  </link>
  <link name="link1">
    <inertial>
      <origin xyz="0.0 0.0 0.05" rpy="0 0 0" />
      <mass value="0.05" />
      <inertia ixx="4.166666666666668e-05" ixy="0" ixz="0" iyy="4.166666666666668e-05" iyz="0" izz="0.0" />
    </inertial>
    <visual>
      <origin xyz="0.0 0.0 0.05" rpy="0 0 0" />
      <geometry>
        <cylinder radius="0.015" length="0.1" />
      </geometry>
      <material name="link" />
    </visual>
  </link>
  <joint name="joint1" type="revolute">
    <parent link="base" />
    <child link="link1" />
    <origin xyz="0.0 0.0 0.0" rpy="0 0 0" />
    <axis xyz="0.0 1.0 0.0" />
    <limit lower="-1.5707963267948966" upper="1.5707963267948966" effort="0" velocity="0" />
  </joint>
  <gazebo reference="joint1">
    <springStiffness>2.6977500000000005</springStiffness>
    <springReference>0.0</springReference>
  </gazebo>
  <link name="link2">
    <inertial>
      <origin xyz="0.0 0.0 0.05" rpy="0 0 0" />
      <mass value="0.05" />
      <inertia ixx="4.166666666666668e-05" ixy="0" ixz="0" iyy="4.166666666666668e-05" iyz="0" izz="0.0" />
    </inertial>
    <visual>
      <origin xyz="0.0 0.0 0.05" rpy="0 0 0" />
      <geometry>
        <cylinder radius="0.015" length="0.1" />
      </geometry>
      <material name="link" />
    </visual>
  </link>
  <joint name="joint2" type="revolute">
    <parent link="link1" />
    <child link="link2" />
    <origin xyz="0.0 0.0 0.1" rpy="0 0 0" />
    <axis xyz="0.0 1.0 0.0" />
    <limit lower="-1.5707963267948966" upper="1.5707963267948966" effort="0" velocity="0" />
  </joint>
  <gazebo reference="joint2">
    <springStiffness>2.6977500000000005</springStiffness>
    <springReference>0.0</springReference>
  </gazebo>
  <link name="link3">
    <inertial>
      <origin xyz="0.0 0.0 0.05" rpy="0 0 0" />
      <mass value="0.05" />
      <inertia ixx="4.166666666666668e-05" ixy="0" ixz="0" iyy="4.166666666666668e-05" iyz="0" izz="0.0" />
    </inertial>
    <visual>
      <origin xyz="0.0 0.0 0.05" rpy="0 0 0" />
      <geometry>
        <cylinder radius="0.015" length="0.1" />
      </geometry>
      <material name="link" />
    </visual>
  </link>
  <joint name="joint3" type="revolute">
    <parent link="link2" />
    <child link="link3" />
    <origin xyz="0.0 0.0 0.1" rpy="0 0 0" />
    <axis xyz="0.0 1.0 0.0" />
    <limit lower="-1.5707963267948966" upper="1.5707963267948966" effort="0" velocity="0" />
  </joint>
  <gazebo reference="joint3">
    <springStiffness>2.6977500000000005</springStiffness>
    <springReference>0.0</springReference>
  </gazebo>
  <link name="link4">
    <inertial>
      <origin xyz="0.0 0.0 0.05" rpy="0 0 0" />
      <mass value="0.05" />
      <inertia ixx="4.166666666666668e-05" ixy="0" ixz="0" iyy="4.166666666666668e-05" iyz="0" izz="0.0" />
    </inertial>
    <visual>
      <origin xyz="0.0 0.0 0.05" rpy="0 0 0" />
      <geometry>
        <cylinder radius="0.015" length="0.1" />
      </geometry>
      <material name="link" />
    </visual>
  </link>
  <joint name="joint4" type="revolute">
    <parent link="link3" />
    <child link="link4" />
    <origin xyz="0.0 0.0 0.1" rpy="0 0 0" />
    <axis xyz="0.0 1.0 0.0" />
    <limit lower="-1.5707963267948966" upper="1.5707963267948966" effort="0" velocity="0" />
  </joint>
  <gazebo reference="joint4">
    <springStiffness>2.6977500000000005</springStiffness>
    <springReference>0.0</springReference>
  </gazebo>
  <link name="link5">
    <inertial>
      <origin xyz="0.0 0.0 0.05" rpy="0 0 0" />
      <mass value="0.05" />
      <inertia ixx="4.166666666666668e-05" ixy="0" ixz="0" iyy="4.166666666666668e-05" iyz="0" izz="0.0" />
    </inertial>
    <visual>
      <origin xyz="0.0 0.0 0.05" rpy="0 0 0" />
      <geometry>
        <cylinder radius="0.015" length="0.1" />
      </geometry>
      <material name="link" />
    </visual>
  </link>
  <joint name="joint5" type="revolute">
    <parent link="link4" />
    <child link="link5" />
    <origin xyz="0.0 0.0 0.1" rpy="0 0 0" />
    <axis xyz="0.0 1.0 0.0" />
    <limit lower="-1.5707963267948966" upper="1.5707963267948966" effort="0" velocity="0" />
  </joint>
  <gazebo reference="joint5">
    <springStiffness>2.6977500000000005</springStiffness>
    <springReference>0.0</springReference>
  </gazebo>
</robot>
