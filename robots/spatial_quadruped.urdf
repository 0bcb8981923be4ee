<?xml version="1.0"?>
<robot xmlns:softleg="https://softleg.dev/description" name="softleg_spatial_quadruped">
  <!-- softleg spatial quadruped (eBert-like), generated from its parameters: SpatialQuadrupedParameters(body_mass=2.5, body_size=(0.4, 0.16, 0.08), hip_offset=0.18, hip_width=0.08, hip_length=0.04, hip_mass=0.1, link_length=0.16, upper_mass=0.15, lower_mass=0.08, abduction_stiffness=13.0, flexion_stiffness=6.5, knee_stiffness=6.5, rest_flexion=0.6, gravity=9.81, floor_friction=1.0, floor_impedance=0.99). Axes x forward, y left, z up. The body floats on the floating joint base (coordinates base_x, base_y, base_z [m] from the rest pose and base_roll, base_pitch, base_yaw [rad], R = Rz(yaw) Ry(pitch) Rx(roll)); each leg has a hip abduction (about +x), a hip flexion and a knee joint (about +y), each with a series-elastic spring (Gazebo springStiffness, springReference), the feet pinned to the ground (softleg:foot). Links without <inertial> are massless. -->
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
  <!-- the ground; the body floats above it -->
  <link name="odom" />
  <link name="base_link">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0 0 0" />
      <mass value="2.5" />
      <inertia ixx="0.006666666666666667" ixy="0" ixz="0" iyy="0.03466666666666667" iyz="0" izz="0.038666666666666676" />
    </inertial>
    <visual>
      <origin xyz="0.0 0.0 0.0" rpy="0 0 0" />
      <geometry>
        <box size="0.4 0.16 0.08" />
      </geometry>
      <material name="body" />
    </visual>
  </link>
  <joint name="base" type="floating">
    <parent link="odom" />
    <child link="base_link" />
    <origin xyz="0.0 0.0 0.26410739677109707" rpy="0 0 0" />
  </joint>
  <!-- leg front_left: abduction, flexion and knee, each a series-elastic spring -->
  <link name="front_left_hip_link">
    <inertial>
      <origin xyz="0.0 0.02 0.0" rpy="0 0 0" />
      <mass value="0.1" />
      <inertia ixx="1.3333333333333335e-05" ixy="0" ixz="0" iyy="0.0" iyz="0" izz="1.3333333333333335e-05" />
    </inertial>
    <visual>
      <origin xyz="0.0 0.0 0.0" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.0225" />
      </geometry>
      <material name="link" />
    </visual>
  </link>
  <link name="front_left_upper_link">
    <inertial>
      <origin xyz="0.0 0.0 -0.08" rpy="0 0 0" />
      <mass value="0.15" />
      <inertia ixx="0.00032" ixy="0" ixz="0" iyy="0.00032" iyz="0" izz="0.0" />
    </inertial>
    <visual>
      <origin xyz="0.0 0.0 -0.08" rpy="0 0 0" />
      <geometry>
        <cylinder radius="0.015" length="0.16" />
      </geometry>
      <material name="link" />
    </visual>
  </link>
  <link name="front_left_lower_link">
    <inertial>
      <origin xyz="0.0 0.0 -0.08" rpy="0 0 0" />
      <mass value="0.08" />
      <inertia ixx="0.0001706666666666667" ixy="0" ixz="0" iyy="0.0001706666666666667" iyz="0" izz="0.0" />
    </inertial>
    <visual>
      <origin xyz="0.0 0.0 -0.08" rpy="0 0 0" />
      <geometry>
        <cylinder radius="0.015" length="0.16" />
      </geometry>
      <material name="link" />
    </visual>
  </link>
  <link name="front_left_foot">
    <visual>
      <origin xyz="0.0 0.0 0.0" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.02" />
      </geometry>
      <material name="foot" />
    </visual>
  </link>
  <joint name="front_left_hip_abduction_joint" type="revolute">
    <parent link="base_link" />
    <child link="front_left_hip_link" />
    <origin xyz="0.18 0.08 0.0" rpy="0 0 0" />
    <axis xyz="1.0 0.0 0.0" />
    <limit lower="-1.5707963267948966" upper="1.5707963267948966" effort="0" velocity="0" />
  </joint>
  <joint name="front_left_hip_flexion_joint" type="revolute">
    <parent link="front_left_hip_link" />
    <child link="front_left_upper_link" />
    <origin xyz="0.0 0.04 0.0" rpy="0 0 0" />
    <axis xyz="0.0 1.0 0.0" />
    <limit lower="-1.5707963267948966" upper="1.5707963267948966" effort="0" velocity="0" />
  </joint>
  <joint name="front_left_knee_joint" type="revolute">
    <parent link="front_left_upper_link" />
    <child link="front_left_lower_link" />
    <origin xyz="0.0 0.0 -0.16" rpy="0 0 0" />
    <axis xyz="0.0 1.0 0.0" />
    <limit lower="-3.141592653589793" upper="0.0" effort="0" velocity="0" />
  </joint>
  <joint name="front_left_foot_joint" type="fixed">
    <parent link="front_left_lower_link" />
    <child link="front_left_foot" />
    <origin xyz="0.0 0.0 -0.16" rpy="0 0 0" />
  </joint>
  <gazebo reference="front_left_hip_abduction_joint">
    <springStiffness>13.0</springStiffness>
    <springReference>0.0</springReference>
  </gazebo>
  <gazebo reference="front_left_hip_flexion_joint">
    <springStiffness>6.5</springStiffness>
    <springReference>0.6</springReference>
  </gazebo>
  <gazebo reference="front_left_knee_joint">
    <springStiffness>6.5</springStiffness>
    <springReference>-1.2</springReference>
  </gazebo>
  <softleg:foot link="front_left_foot" />
  <!-- leg front_right: abduction, flexion and knee, each a series-elastic spring -->
  <link name="front_right_hip_link">
    <inertial>
      <origin xyz="0.0 -0.02 0.0" rpy="0 0 0" />
      <mass value="0.1" />
      <inertia ixx="1.3333333333333335e-05" ixy="0" ixz="0" iyy="0.0" iyz="0" izz="1.3333333333333335e-05" />
    </inertial>
    <visual>
      <origin xyz="0.0 0.0 0.0" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.0225" />
      </geometry>
      <material name="link" />
    </visual>
  </link>
  <link name="front_right_upper_link">
    <inertial>
      <origin xyz="0.0 0.0 -0.08" rpy="0 0 0" />
      <mass value="0.15" />
      <inertia ixx="0.00032" ixy="0" ixz="0" iyy="0.00032" iyz="0" izz="0.0" />
    </inertial>
    <visual>
      <origin xyz="0.0 0.0 -0.08" rpy="0 0 0" />
      <geometry>
        <cylinder radius="0.015" length="0.16" />
      </geometry>
      <material name="link" />
    </visual>
  </link>
  <link name="front_right_lower_link">
    <inertial>
      <origin xyz="0.0 0.0 -0.08" rpy="0 0 0" />
      <mass value="0.08" />
      <inertia ixx="0.0001706666666666667" ixy="0" ixz="0" iyy="0.0001706666666666667" iyz="0" izz="0.0" />
    </inertial>
    <visual>
      <origin xyz="0.0 0.0 -0.08" rpy="0 0 0" />
      <geometry>
        <cylinder radius="0.015" length="0.16" />
      </geometry>
      <material name="link" />
    </visual>
  </link>
  <link name="front_right_foot">
    <visual>
      <origin xyz="0.0 0.0 0.0" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.02" />
      </geometry>
      <material name="foot" />
    </visual>
  </link>
  <joint name="front_right_hip_abduction_joint" type="revolute">
    <parent link="base_link" />
    <child link="front_right_hip_link" />
    <origin xyz="0.18 -0.08 0.0" rpy="0 0 0" />
    <axis xyz="1.0 0.0 0.0" />
    <limit lower="-1.5707963267948966" upper="1.5707963267948966" effort="0" velocity="0" />
  </joint>
  <joint name="front_right_hip_flexion_joint" type="revolute">
    <parent link="front_right_hip_link" />
    <child link="front_right_upper_link" />
    <origin xyz="0.0 -0.04 0.0" rpy="0 0 0" />
    <axis xyz="0.0 1.0 0.0" />
    <limit lower="-1.5707963267948966" upper="1.5707963267948966" effort="0" velocity="0" />
  </joint>
  <joint name="front_right_knee_joint" type="revolute">
    <parent link="front_right_upper_link" />
    <child link="front_right_lower_link" />
    <origin xyz="0.0 0.0 -0.16" rpy="0 0 0" />
    <axis xyz="0.0 1.0 0.0" />
    <limit lower="-3.141592653589793" upper="0.0" effort="0" velocity="0" />
  </joint>
  <joint name="front_right_foot_joint" type="fixed">
    <parent link="front_right_lower_link" />
    <child link="front_right_foot" />
    <origin xyz="0.0 0.0 -0.16" rpy="0 0 0" />
  </joint>
  <gazebo reference="front_right_hip_abduction_joint">
    <springStiffness>13.0</springStiffness>
    <springReference>0.0</springReference>
  </gazebo>
  <gazebo reference="front_right_hip_flexion_joint">
    <springStiffness>6.5</springStiffness>
    <springReference>0.6</springReference>
  </gazebo>
  <gazebo reference="front_right_knee_joint">
    <springStiffness>6.5</springStiffness>
    <springReference>-1.2</springReference>
  </gazebo>
  <softleg:foot link="front_right_foot" />
  <!-- leg hind_left: abduction, flexion and knee, each a series-elastic spring -->
  <link name="hind_left_hip_link">
    <inertial>
      <origin xyz="0.0 0.02 0.0" rpy="0 0 0" />
      <mass value="0.1" />
      <inertia ixx="1.3333333333333335e-05" ixy="0" ixz="0" iyy="0.0" iyz="0" izz="1.3333333333333335e-05" />
    </inertial>
    <visual>
      <origin xyz="0.0 0.0 0.0" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.0225" />
      </geometry>
      <material name="link" />
    </visual>
  </link>
  <link name="hind_left_upper_link">
    <inertial>
      <origin xyz="0.0 0.0 -0.08" rpy="0 0 0" />
      <mass value="0.15" />
      <inertia ixx="0.00032" ixy="0" ixz="0" iyy="0.00032" iyz="0" izz="0.0" />
    </inertial>
    <visual>
      <origin xyz="0.0 0.0 -0.08" rpy="0 0 0" />
      <geometry>
        <cylinder radius="0.015" length="0.16" />
      </geometry>
      <material name="link" />
    </visual>
  </link>
  <link name="hind_left_lower_link">
    <inertial>
      <origin xyz="0.0 0.0 -0.08" rpy="0 0 0" />
      <mass value="0.08" />
      <inertia ixx="0.0001706666666666667" ixy="0" ixz="0" iyy="0.0001706666666666667" iyz="0" izz="0.0" />
    </inertial>
    <visual>
      <origin xyz="0.0 0.0 -0.08" rpy="0 0 0" />
      <geometry>
        <cylinder radius="0.015" length="0.16" />
      </geometry>
      <material name="link" />
    </visual>
  </link>
  <link name="hind_left_foot">
    <visual>
      <origin xyz="0.0 0.0 0.0" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.02" />
      </geometry>
      <material name="foot" />
    </visual>
  </link>
  <joint name="hind_left_hip_abduction_joint" type="revolute">
    <parent link="base_link" />
    <child link="hind_left_hip_link" />
    <origin xyz="-0.18 0.08 0.0" rpy="0 0 0" />
    <axis xyz="1.0 0.0 0.0" />
    <limit lower="-1.5707963267948966" upper="1.5707963267948966" effort="0" velocity="0" />
  </joint>
  <joint name="hind_left_hip_flexion_joint" type="revolute">
    <parent link="hind_left_hip_link" />
    <child link="hind_left_upper_link" />
    <origin xyz="0.0 0.04 0.0" rpy="0 0 0" />
    <axis xyz="0.0 1.0 0.0" />
    <limit lower="-1.5707963267948966" upper="1.5707963267948966" effort="0" velocity="0" />
  </joint>
  <joint name="hind_left_knee_joint" type="revolute">
    <parent link="hind_left_upper_link" />
    <child link="hind_left_lower_link" />
    <origin xyz="0.0 0.0 -0.16" rpy="0 0 0" />
    <axis xyz="0.0 1.0 0.0" />
    <limit lower="0.0" upper="3.141592653589793" effort="0" velocity="0" />
  </joint>
  <joint name="hind_left_foot_joint" type="fixed">
    <parent link="hind_left_lower_link" />
    <child link="hind_left_foot" />
    <origin xyz="0.0 0.0 -0.16" rpy="0 0 0" />
  </joint>
  <gazebo reference="hind_left_hip_abduction_joint">
    <springStiffness>13.0</springStiffness>
    <springReference>0.0</springReference>
  </gazebo>
  <gazebo reference="hind_left_hip_flexion_joint">
    <springStiffness>6.5</springStiffness>
    <springReference>-0.6</springReference>
  </gazebo>
  <gazebo reference="hind_left_knee_joint">
    <springStiffness>6.5</springStiffness>
    <springReference>1.2</springReference>
  </gazebo>
  <softleg:foot link="hind_left_foot" />
  <!-- leg hind_right: abduction, flexion and knee, each a series-elastic spring -->
  <link name="hind_right_hip_link">
    <inertial>
      <origin xyz="0.0 -0.02 0.0" rpy="0 0 0" />
      <mass value="0.1" />
      <inertia ixx="1.3333333333333335e-05" ixy="0" ixz="0" iyy="0.0" iyz="0" izz="1.3333333333333335e-05" />
    </inertial>
    <visual>
      <origin xyz="0.0 0.0 0.0" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.0225" />
      </geometry>
      <material name="link" />
    </visual>
  </link>
  <link name="hind_right_upper_link">
    <inertial>
      <origin xyz="0.0 0.0 -0.08" rpy="0 0 0" />
      <mass value="0.15" />
      <inertia ixx="0.00032" ixy="0" ixz="0" iyy="0.00032" iyz="0" izz="0.0" />
    </inertial>
    <visual>
      <origin xyz="0.0 0.0 -0.08" rpy="0 0 0" />
      <geometry>
        <cylinder radius="0.015" length="0.16" />
      </geometry>
      <material name="link" />
    </visual>
  </link>
  <link name="hind_right_lower_link">
    <inertial>
      <origin xyz="0.0 0.0 -0.08" rpy="0 0 0" />
      <mass value="0.08" />
      <inertia ixx="0.0001706666666666667" ixy="0" ixz="0" iyy="0.0001706666666666667" iyz="0" izz="0.0" />
    </inertial>
    <visual>
      <origin xyz="0.0 0.0 -0.08" rpy="0 0 0" />
      <geometry>
        <cylinder radius="0.015" length="0.16" />
      </geometry>
      <material name="link" />
    </visual>
  </link>
  <link name="hind_right_foot">
    <visual>
      <origin xyz="0.0 0.0 0.0" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.02" />
      </geometry>
      <material name="foot" />
    </visual>
  </link>
  <joint name="hind_right_hip_abduction_joint" type="revolute">
    <parent link="base_link" />
    <child link="hind_right_hip_link" />
    <origin xyz="-0.18 -0.08 0.0" rpy="0 0 0" />
    <axis xyz="1.0 0.0 0.0" />
    <limit lower="-1.5707963267948966" upper="1.5707963267948966" effort="0" velocity="0" />
  </joint>
  <joint name="hind_right_hip_flexion_joint" type="revolute">
    <parent link="hind_right_hip_link" />
    <child link="hind_right_upper_link" />
    <origin xyz="0.0 -0.04 0.0" rpy="0 0 0" />
    <axis xyz="0.0 1.0 0.0" />
    <limit lower="-1.5707963267948966" upper="1.5707963267948966" effort="0" velocity="0" />
  </joint>
  <joint name="hind_right_knee_joint" type="revolute">
    <parent link="hind_right_upper_link" />
    <child link="hind_right_lower_link" />
    <origin xyz="0.0 0.0 -0.16" rpy="0 0 0" />
    <axis xyz="0.0 1.0 0.0" />
    <limit lower="0.0" upper="3.141592653589793" effort="0" velocity="0" />
  </joint>
  <joint name="hind_right_foot_joint" type="fixed">
    <parent link="hind_right_lower_link" />
    <child link="hind_right_foot" />
    <origin xyz="0.0 0.0 -0.16" rpy="0 0 0" />
  </joint>
  <gazebo reference="hind_right_hip_abduction_joint">
    <springStiffness>13.0</springStiffness>
    <springReference>0.0</springReference>
  </gazebo>
  <gazebo reference="hind_right_hip_flexion_joint">
    <springStiffness>6.5</springStiffness>
    <springReference>-0.6</springReference>
  </gazebo>
  <gazebo reference="hind_right_knee_joint">
    <springStiffness>6.5</springStiffness>
    <springReference>1.2</springReference>
  </gazebo>
  <softleg:foot link="hind_right_foot" />
  <!-- the feet's contact with the floor in simulation -->
  <softleg:floor friction="1.0" impedance="0.99" />
</robot>
