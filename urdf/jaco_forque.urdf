<?xml version="1.0"?>
<!--
  Kinova JACO 2, 6 DoF, curved (60 deg) wrist, "j2n6s200", holding the feeding "forque" (a fork on
  an ATI Nano25 force/torque sensor) with a RealSense D415 on the wrist.

  Written for this project from the arm's published geometry (see urdf/README.md and DESIGN.md
  section 5); simple cylinders and boxes stand in for meshes. One file, read by arm_control
  (urdf-rs) and by the MuJoCo bridge (MuJoCo's URDF importer).

  Frames worth knowing:
    j2n6s200_link_base          robot base, z up
    j2n6s200_end_effector       0.16 m beyond joint 6, z pointing out of the hand
    forque_ft_sensor            the F/T sensor's frame, 0.092 m along the end effector's z
    forkTip                     centre of the tines' tips, 0.093 m beyond the sensor; z points out
                                of the tines, the four tines lie in a row along x
    camera_link                 the D415 body frame (REP-103: x forward, y left, z up), placed
                                with the ADA eye-in-hand calibration from the end effector
    camera_color_optical_frame  the colour camera (REP-103 optical: z forward, x right, y down)

  Every link carries an <inertial>: MuJoCo refuses moving bodies without mass. Frame-only links
  carry a negligible one (0.1 g).
-->
<robot name="jaco_forque">
  <mujoco>
    <!-- Keep fixed links (forkTip, the camera frames) as their own bodies, and keep visuals. -->
    <compiler fusestatic="false" discardvisual="false"/>
  </mujoco>

  <material name="carbon"><color rgba="0.15 0.15 0.17 1"/></material>
  <material name="ring"><color rgba="0.55 0.55 0.6 1"/></material>
  <material name="steel"><color rgba="0.78 0.78 0.8 1"/></material>
  <material name="sensor"><color rgba="0.3 0.3 0.32 1"/></material>
  <material name="camera"><color rgba="0.12 0.12 0.12 1"/></material>

  <link name="j2n6s200_link_base">
    <inertial>
      <origin xyz="0 0 0.078375" rpy="0 0 0"/>
      <mass value="0.468"/>
      <inertia ixx="0.00119518" ixy="0" ixz="0" iyy="0.00119518" iyz="0" izz="0.00047385"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.078375" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.15675"/></geometry>
      <material name="carbon"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.078375" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.15675"/></geometry>
    </collision>
  </link>

  <link name="j2n6s200_link_1">
    <inertial>
      <origin xyz="0 0 -0.064375" rpy="0 0 0"/>
      <mass value="0.748"/>
      <inertia ixx="0.00106706" ixy="0" ixz="0" iyy="0.00106706" iyz="0" izz="0.000659736"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.064375" rpy="0 0 0"/>
      <geometry><cylinder radius="0.042" length="0.10875"/></geometry>
      <material name="carbon"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.064375" rpy="0 0 0"/>
      <geometry><cylinder radius="0.042" length="0.10875"/></geometry>
    </collision>
  </link>

  <link name="j2n6s200_link_2">
    <inertial>
      <origin xyz="0 -0.21 0" rpy="1.5707963267948966 0 0"/>
      <mass value="0.99"/>
      <inertia ixx="0.00928744" ixy="0" ixz="0" iyy="0.00928744" iyz="0" izz="0.000606375"/>
    </inertial>
    <visual>
      <origin xyz="0 -0.21 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.035" length="0.33"/></geometry>
      <material name="carbon"/>
    </visual>
    <collision>
      <origin xyz="0 -0.21 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.035" length="0.33"/></geometry>
    </collision>
  </link>

  <link name="j2n6s200_link_3">
    <inertial>
      <origin xyz="0 0.11365 -0.0114" rpy="-1.5707963267948966 0 0"/>
      <mass value="0.676"/>
      <inertia ixx="0.00137438" ixy="0" ixz="0" iyy="0.00137438" iyz="0" izz="0.0003042"/>
    </inertial>
    <visual>
      <origin xyz="0 0.11365 -0.0114" rpy="-1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.03" length="0.1473"/></geometry>
      <material name="carbon"/>
    </visual>
    <collision>
      <origin xyz="0 0.11365 -0.0114" rpy="-1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.03" length="0.1473"/></geometry>
    </collision>
  </link>

  <link name="j2n6s200_link_4">
    <inertial>
      <origin xyz="0 -0.014812 -0.025656" rpy="2.6179938779914944 0 0"/>
      <mass value="0.426"/>
      <inertia ixx="0.000220473" ixy="0" ixz="0" iyy="0.000220473" iyz="0" izz="0.0001917"/>
    </inertial>
    <visual>
      <origin xyz="0 -0.014812 -0.025656" rpy="2.6179938779914944 0 0"/>
      <geometry><cylinder radius="0.03" length="0.0592495"/></geometry>
      <material name="carbon"/>
    </visual>
    <collision>
      <origin xyz="0 -0.014812 -0.025656" rpy="2.6179938779914944 0 0"/>
      <geometry><cylinder radius="0.03" length="0.0592495"/></geometry>
    </collision>
  </link>

  <link name="j2n6s200_link_5">
    <inertial>
      <origin xyz="0 -0.014812 -0.025656" rpy="2.6179938779914944 0 0"/>
      <mass value="0.426"/>
      <inertia ixx="0.000220473" ixy="0" ixz="0" iyy="0.000220473" iyz="0" izz="0.0001917"/>
    </inertial>
    <visual>
      <origin xyz="0 -0.014812 -0.025656" rpy="2.6179938779914944 0 0"/>
      <geometry><cylinder radius="0.03" length="0.0592495"/></geometry>
      <material name="ring"/>
    </visual>
    <collision>
      <origin xyz="0 -0.014812 -0.025656" rpy="2.6179938779914944 0 0"/>
      <geometry><cylinder radius="0.03" length="0.0592495"/></geometry>
    </collision>
  </link>

  <link name="j2n6s200_link_6">
    <inertial>
      <origin xyz="0 0 -0.09" rpy="0 0 0"/>
      <mass value="0.99"/>
      <inertia ixx="0.00192019" ixy="0" ixz="0" iyy="0.00192019" iyz="0" izz="0.000606375"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.09" rpy="0 0 0"/>
      <geometry><cylinder radius="0.035" length="0.14"/></geometry>
      <material name="carbon"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.09" rpy="0 0 0"/>
      <geometry><cylinder radius="0.035" length="0.14"/></geometry>
    </collision>
  </link>

  <!-- frame only: 0.16 m beyond joint 6, z out of the hand -->
  <link name="j2n6s200_end_effector">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.0001"/>
      <inertia ixx="1e-09" ixy="0" ixz="0" iyy="1e-09" iyz="0" izz="1e-09"/>
    </inertial>
  </link>

  <!-- adapter between the hand and the F/T sensor -->
  <link name="forque_mount">
    <inertial>
      <origin xyz="0 0 0.0406" rpy="0 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="6.05703e-05" ixy="0" ixz="0" iyy="6.05703e-05" iyz="0" izz="1.125e-05"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.0406" rpy="0 0 0"/>
      <geometry><cylinder radius="0.015" length="0.0812"/></geometry>
      <material name="ring"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.0406" rpy="0 0 0"/>
      <geometry><cylinder radius="0.015" length="0.0812"/></geometry>
    </collision>
  </link>

  <!-- ATI Nano25 F/T sensor (25 mm x 21.6 mm); this link's frame is the sensor's measurement frame -->
  <link name="forque_ft_sensor">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.0634"/>
      <inertia ixx="4.94155e-06" ixy="0" ixz="0" iyy="4.94155e-06" iyz="0" izz="4.95313e-06"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.0125" length="0.0216"/></geometry>
      <material name="sensor"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.0125" length="0.0216"/></geometry>
    </collision>
  </link>

  <!-- the fork: a handle from the sensor, a bridge, and four 30 mm tines in a row along x -->
  <link name="forque_fork">
    <inertial>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <mass value="0.03"/>
      <inertia ixx="1.627e-05" ixy="0" ixz="0" iyy="1.627e-05" iyz="0" izz="5.4e-07"/>
    </inertial>
    <visual name="fork_handle_visual">
      <origin xyz="0 0 0.0354" rpy="0 0 0"/>
      <geometry><cylinder radius="0.004" length="0.0492"/></geometry>
      <material name="steel"/>
    </visual>
    <collision name="fork_handle">
      <origin xyz="0 0 0.0354" rpy="0 0 0"/>
      <geometry><cylinder radius="0.004" length="0.0492"/></geometry>
    </collision>
    <visual name="fork_bridge_visual">
      <origin xyz="0 0 0.0615" rpy="0 0 0"/>
      <geometry><box size="0.0195 0.003 0.003"/></geometry>
      <material name="steel"/>
    </visual>
    <collision name="fork_bridge">
      <origin xyz="0 0 0.0615" rpy="0 0 0"/>
      <geometry><box size="0.0195 0.003 0.003"/></geometry>
    </collision>
    <visual name="fork_tine_1_visual">
      <origin xyz="-0.0081 0 0.078" rpy="0 0 0"/>
      <geometry><box size="0.0015 0.0012 0.03"/></geometry>
      <material name="steel"/>
    </visual>
    <collision name="fork_tine_1">
      <origin xyz="-0.0081 0 0.078" rpy="0 0 0"/>
      <geometry><box size="0.0015 0.0012 0.03"/></geometry>
    </collision>
    <visual name="fork_tine_2_visual">
      <origin xyz="-0.0027 0 0.078" rpy="0 0 0"/>
      <geometry><box size="0.0015 0.0012 0.03"/></geometry>
      <material name="steel"/>
    </visual>
    <collision name="fork_tine_2">
      <origin xyz="-0.0027 0 0.078" rpy="0 0 0"/>
      <geometry><box size="0.0015 0.0012 0.03"/></geometry>
    </collision>
    <visual name="fork_tine_3_visual">
      <origin xyz="0.0027 0 0.078" rpy="0 0 0"/>
      <geometry><box size="0.0015 0.0012 0.03"/></geometry>
      <material name="steel"/>
    </visual>
    <collision name="fork_tine_3">
      <origin xyz="0.0027 0 0.078" rpy="0 0 0"/>
      <geometry><box size="0.0015 0.0012 0.03"/></geometry>
    </collision>
    <visual name="fork_tine_4_visual">
      <origin xyz="0.0081 0 0.078" rpy="0 0 0"/>
      <geometry><box size="0.0015 0.0012 0.03"/></geometry>
      <material name="steel"/>
    </visual>
    <collision name="fork_tine_4">
      <origin xyz="0.0081 0 0.078" rpy="0 0 0"/>
      <geometry><box size="0.0015 0.0012 0.03"/></geometry>
    </collision>
  </link>

  <!-- frame only: the tines' tips (centre of the row) -->
  <link name="forkTip">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.0001"/>
      <inertia ixx="1e-09" ixy="0" ixz="0" iyy="1e-09" iyz="0" izz="1e-09"/>
    </inertial>
  </link>

  <!-- RealSense D415 body (99 x 23 x 20 mm) behind the lens; REP-103 body frame: x forward -->
  <link name="camera_link">
    <inertial>
      <origin xyz="-0.0105 0 0" rpy="0 0 0"/>
      <mass value="0.072"/>
      <inertia ixx="6.198e-05" ixy="0" ixz="0" iyy="5.574e-06" iyz="0" izz="6.1206e-05"/>
    </inertial>
    <visual>
      <origin xyz="-0.0105 0 0" rpy="0 0 0"/>
      <geometry><box size="0.02 0.099 0.023"/></geometry>
      <material name="camera"/>
    </visual>
    <collision>
      <origin xyz="-0.0105 0 0" rpy="0 0 0"/>
      <geometry><box size="0.02 0.099 0.023"/></geometry>
    </collision>
  </link>

  <!-- frame only: REP-103 optical frame, z forward, x right, y down -->
  <link name="camera_color_optical_frame">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.0001"/>
      <inertia ixx="1e-09" ixy="0" ixz="0" iyy="1e-09" iyz="0" izz="1e-09"/>
    </inertial>
  </link>

  <joint name="j2n6s200_joint_1" type="continuous">
    <parent link="j2n6s200_link_base"/>
    <child link="j2n6s200_link_1"/>
    <origin xyz="0 0 0.15675" rpy="0 3.141592653589793 0"/>
    <axis xyz="0 0 1"/>
    <limit effort="40" velocity="0.6283"/>
    <dynamics damping="0.1" friction="0"/>
  </joint>

  <!-- 47 .. 313 deg -->
  <joint name="j2n6s200_joint_2" type="revolute">
    <parent link="j2n6s200_link_1"/>
    <child link="j2n6s200_link_2"/>
    <origin xyz="0 0.0016 -0.11875" rpy="-1.5707963267948966 0 3.141592653589793"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.8203047484373349" upper="5.462880558742251" effort="80" velocity="0.6283"/>
    <dynamics damping="0.1" friction="0"/>
  </joint>

  <!-- 19 .. 341 deg -->
  <joint name="j2n6s200_joint_3" type="revolute">
    <parent link="j2n6s200_link_2"/>
    <child link="j2n6s200_link_3"/>
    <origin xyz="0 -0.41 0" rpy="0 3.141592653589793 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.3316125578789226" upper="5.951572749300664" effort="40" velocity="0.6283"/>
    <dynamics damping="0.1" friction="0"/>
  </joint>

  <joint name="j2n6s200_joint_4" type="continuous">
    <parent link="j2n6s200_link_3"/>
    <child link="j2n6s200_link_4"/>
    <origin xyz="0 0.2073 -0.0114" rpy="-1.5707963267948966 0 3.141592653589793"/>
    <axis xyz="0 0 1"/>
    <limit effort="20" velocity="0.8378"/>
    <dynamics damping="0.1" friction="0"/>
  </joint>

  <joint name="j2n6s200_joint_5" type="continuous">
    <parent link="j2n6s200_link_4"/>
    <child link="j2n6s200_link_5"/>
    <origin xyz="0 -0.03703 -0.06414" rpy="1.0471975511965976 0 3.141592653589793"/>
    <axis xyz="0 0 1"/>
    <limit effort="20" velocity="0.8378"/>
    <dynamics damping="0.1" friction="0"/>
  </joint>

  <joint name="j2n6s200_joint_6" type="continuous">
    <parent link="j2n6s200_link_5"/>
    <child link="j2n6s200_link_6"/>
    <origin xyz="0 -0.03703 -0.06414" rpy="1.0471975511965976 0 3.141592653589793"/>
    <axis xyz="0 0 1"/>
    <limit effort="20" velocity="0.8378"/>
    <dynamics damping="0.1" friction="0"/>
  </joint>

  <joint name="j2n6s200_joint_end_effector" type="fixed">
    <parent link="j2n6s200_link_6"/>
    <child link="j2n6s200_end_effector"/>
    <origin xyz="0 0 -0.16" rpy="3.141592653589793 0 0"/>
  </joint>

  <joint name="forque_mount_joint" type="fixed">
    <parent link="j2n6s200_end_effector"/>
    <child link="forque_mount"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>

  <!-- the sensor frame sits 0.092 m along the end effector's z -->
  <joint name="forque_ft_sensor_joint" type="fixed">
    <parent link="forque_mount"/>
    <child link="forque_ft_sensor"/>
    <origin xyz="0 0 0.092" rpy="0 0 0"/>
  </joint>

  <joint name="forque_fork_joint" type="fixed">
    <parent link="forque_ft_sensor"/>
    <child link="forque_fork"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>

  <!-- the tines' tips, 0.093 m beyond the sensor -->
  <joint name="forkTip_joint" type="fixed">
    <parent link="forque_fork"/>
    <child link="forkTip"/>
    <origin xyz="0 0 0.093" rpy="0 0 0"/>
  </joint>

  <!-- ADA eye-in-hand calibration, end effector -> camera body (x forward along the fork) -->
  <joint name="camera_joint" type="fixed">
    <parent link="j2n6s200_end_effector"/>
    <child link="camera_link"/>
    <origin xyz="0.0194 -0.01606 0.029014" rpy="0.17234 -1.56127 2.96967"/>
  </joint>

  <!-- REP-103 body -> optical, as the RealSense driver publishes it -->
  <joint name="camera_color_optical_joint" type="fixed">
    <parent link="camera_link"/>
    <child link="camera_color_optical_frame"/>
    <origin xyz="0 0 0" rpy="-1.5707963267948966 0 -1.5707963267948966"/>
  </joint>

</robot>
