<?xml version="1.0"?>
<!-- quadsim "Minimal"-class quadruped, authored with primitive geometry.
     Frames: base x forward, y left, z up; SI units; angles in radians.
     Each leg: hip (abduction, about x) -> upper (about y) -> lower/knee (about y) -> fixed foot joint.
     The fixed foot joint is the emulated force/torque sensor of the paper (eq. 1-2). -->
<robot name="quadsim_minimal">
  <link name="base">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="1.375"/>
      <inertia ixx="1.947917e-03" ixy="0" ixz="0" iyy="8.307292e-03" iyz="0" izz="9.132292e-03"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.26 0.11 0.07"/></geometry>
    </collision>
  </link>
  <link name="FL_hip">
    <inertial>
      <origin xyz="0 0.03 0" rpy="0 0 0"/>
      <mass value="0.2"/>
      <inertia ixx="8.333333e-05" ixy="0" ixz="0" iyy="8.333333e-05" iyz="0" izz="8.333333e-05"/>
    </inertial>
  </link>
  <link name="FL_upper">
    <inertial>
      <origin xyz="0 0 -0.0535" rpy="0 0 0"/>
      <mass value="0.13"/>
      <inertia ixx="1.308017e-04" ixy="0" ixz="0" iyy="1.308017e-04" iyz="0" izz="1.354167e-05"/>
    </inertial>
    <collision>
      <origin xyz="0 0 -0.0535" rpy="0 0 0"/>
      <geometry><box size="0.025 0.025 0.107"/></geometry>
    </collision>
  </link>
  <link name="FL_lower">
    <inertial>
      <origin xyz="0 0 -0.0725" rpy="0 0 0"/>
      <mass value="0.05"/>
      <inertia ixx="8.927083e-05" ixy="0" ixz="0" iyy="8.927083e-05" iyz="0" izz="3.333333e-06"/>
    </inertial>
    <collision>
      <origin xyz="0 0 -0.0575" rpy="0 0 0"/>
      <geometry><box size="0.02 0.02 0.115"/></geometry>
    </collision>
  </link>
  <link name="FL_foot">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.005"/>
      <inertia ixx="2.420000e-07" ixy="0" ixz="0" iyy="2.420000e-07" iyz="0" izz="2.420000e-07"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.011"/></geometry>
    </collision>
  </link>
  <joint name="FL_hip_joint" type="revolute">
    <parent link="base"/>
    <child link="FL_hip"/>
    <origin xyz="0.115 0.0375 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.6" upper="0.6" effort="3.0" velocity="8.0"/>
  </joint>
  <joint name="FL_upper_joint" type="revolute">
    <parent link="FL_hip"/>
    <child link="FL_upper"/>
    <origin xyz="0 0.055 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.8" upper="1.8" effort="3.0" velocity="8.0"/>
  </joint>
  <joint name="FL_lower_joint" type="revolute">
    <parent link="FL_upper"/>
    <child link="FL_lower"/>
    <origin xyz="0 0 -0.107" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0.2" upper="2.8" effort="3.0" velocity="8.0"/>
  </joint>
  <joint name="FL_foot_joint" type="fixed">
    <parent link="FL_lower"/>
    <child link="FL_foot"/>
    <origin xyz="0 0 -0.145" rpy="0 0 0"/>
  </joint>
  <link name="FR_hip">
    <inertial>
      <origin xyz="0 -0.03 0" rpy="0 0 0"/>
      <mass value="0.2"/>
      <inertia ixx="8.333333e-05" ixy="0" ixz="0" iyy="8.333333e-05" iyz="0" izz="8.333333e-05"/>
    </inertial>
  </link>
  <link name="FR_upper">
    <inertial>
      <origin xyz="0 0 -0.0535" rpy="0 0 0"/>
      <mass value="0.13"/>
      <inertia ixx="1.308017e-04" ixy="0" ixz="0" iyy="1.308017e-04" iyz="0" izz="1.354167e-05"/>
    </inertial>
    <collision>
      <origin xyz="0 0 -0.0535" rpy="0 0 0"/>
      <geometry><box size="0.025 0.025 0.107"/></geometry>
    </collision>
  </link>
  <link name="FR_lower">
    <inertial>
      <origin xyz="0 0 -0.0725" rpy="0 0 0"/>
      <mass value="0.05"/>
      <inertia ixx="8.927083e-05" ixy="0" ixz="0" iyy="8.927083e-05" iyz="0" izz="3.333333e-06"/>
    </inertial>
    <collision>
      <origin xyz="0 0 -0.0575" rpy="0 0 0"/>
      <geometry><box size="0.02 0.02 0.115"/></geometry>
    </collision>
  </link>
  <link name="FR_foot">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.005"/>
      <inertia ixx="2.420000e-07" ixy="0" ixz="0" iyy="2.420000e-07" iyz="0" izz="2.420000e-07"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.011"/></geometry>
    </collision>
  </link>
  <joint name="FR_hip_joint" type="revolute">
    <parent link="base"/>
    <child link="FR_hip"/>
    <origin xyz="0.115 -0.0375 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.6" upper="0.6" effort="3.0" velocity="8.0"/>
  </joint>
  <joint name="FR_upper_joint" type="revolute">
    <parent link="FR_hip"/>
    <child link="FR_upper"/>
    <origin xyz="0 -0.055 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.8" upper="1.8" effort="3.0" velocity="8.0"/>
  </joint>
  <joint name="FR_lower_joint" type="revolute">
    <parent link="FR_upper"/>
    <child link="FR_lower"/>
    <origin xyz="0 0 -0.107" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0.2" upper="2.8" effort="3.0" velocity="8.0"/>
  </joint>
  <joint name="FR_foot_joint" type="fixed">
    <parent link="FR_lower"/>
    <child link="FR_foot"/>
    <origin xyz="0 0 -0.145" rpy="0 0 0"/>
  </joint>
  <link name="BL_hip">
    <inertial>
      <origin xyz="0 0.03 0" rpy="0 0 0"/>
      <mass value="0.2"/>
      <inertia ixx="8.333333e-05" ixy="0" ixz="0" iyy="8.333333e-05" iyz="0" izz="8.333333e-05"/>
    </inertial>
  </link>
  <link name="BL_upper">
    <inertial>
      <origin xyz="0 0 -0.0535" rpy="0 0 0"/>
      <mass value="0.13"/>
      <inertia ixx="1.308017e-04" ixy="0" ixz="0" iyy="1.308017e-04" iyz="0" izz="1.354167e-05"/>
    </inertial>
    <collision>
      <origin xyz="0 0 -0.0535" rpy="0 0 0"/>
      <geometry><box size="0.025 0.025 0.107"/></geometry>
    </collision>
  </link>
  <link name="BL_lower">
    <inertial>
      <origin xyz="0 0 -0.0725" rpy="0 0 0"/>
      <mass value="0.05"/>
      <inertia ixx="8.927083e-05" ixy="0" ixz="0" iyy="8.927083e-05" iyz="0" izz="3.333333e-06"/>
    </inertial>
    <collision>
      <origin xyz="0 0 -0.0575" rpy="0 0 0"/>
      <geometry><box size="0.02 0.02 0.115"/></geometry>
    </collision>
  </link>
  <link name="BL_foot">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.005"/>
      <inertia ixx="2.420000e-07" ixy="0" ixz="0" iyy="2.420000e-07" iyz="0" izz="2.420000e-07"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.011"/></geometry>
    </collision>
  </link>
  <joint name="BL_hip_joint" type="revolute">
    <parent link="base"/>
    <child link="BL_hip"/>
    <origin xyz="-0.115 0.0375 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.6" upper="0.6" effort="3.0" velocity="8.0"/>
  </joint>
  <joint name="BL_upper_joint" type="revolute">
    <parent link="BL_hip"/>
    <child link="BL_upper"/>
    <origin xyz="0 0.055 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.8" upper="1.8" effort="3.0" velocity="8.0"/>
  </joint>
  <joint name="BL_lower_joint" type="revolute">
    <parent link="BL_upper"/>
    <child link="BL_lower"/>
    <origin xyz="0 0 -0.107" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0.2" upper="2.8" effort="3.0" velocity="8.0"/>
  </joint>
  <joint name="BL_foot_joint" type="fixed">
    <parent link="BL_lower"/>
    <child link="BL_foot"/>
    <origin xyz="0 0 -0.145" rpy="0 0 0"/>
  </joint>
  <link name="BR_hip">
    <inertial>
      <origin xyz="0 -0.03 0" rpy="0 0 0"/>
      <mass value="0.2"/>
      <inertia ixx="8.333333e-05" ixy="0" ixz="0" iyy="8.333333e-05" iyz="0" izz="8.333333e-05"/>
    </inertial>
  </link>
  <link name="BR_upper">
    <inertial>
      <origin xyz="0 0 -0.0535" rpy="0 0 0"/>
      <mass value="0.13"/>
      <inertia ixx="1.308017e-04" ixy="0" ixz="0" iyy="1.308017e-04" iyz="0" izz="1.354167e-05"/>
    </inertial>
    <collision>
      <origin xyz="0 0 -0.0535" rpy="0 0 0"/>
      <geometry><box size="0.025 0.025 0.107"/></geometry>
    </collision>
  </link>
  <link name="BR_lower">
    <inertial>
      <origin xyz="0 0 -0.0725" rpy="0 0 0"/>
      <mass value="0.05"/>
      <inertia ixx="8.927083e-05" ixy="0" ixz="0" iyy="8.927083e-05" iyz="0" izz="3.333333e-06"/>
    </inertial>
    <collision>
      <origin xyz="0 0 -0.0575" rpy="0 0 0"/>
      <geometry><box size="0.02 0.02 0.115"/></geometry>
    </collision>
  </link>
  <link name="BR_foot">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.005"/>
      <inertia ixx="2.420000e-07" ixy="0" ixz="0" iyy="2.420000e-07" iyz="0" izz="2.420000e-07"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.011"/></geometry>
    </collision>
  </link>
  <joint name="BR_hip_joint" type="revolute">
    <parent link="base"/>
    <child link="BR_hip"/>
    <origin xyz="-0.115 -0.0375 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.6" upper="0.6" effort="3.0" velocity="8.0"/>
  </joint>
  <joint name="BR_upper_joint" type="revolute">
    <parent link="BR_hip"/>
    <child link="BR_upper"/>
    <origin xyz="0 -0.055 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.8" upper="1.8" effort="3.0" velocity="8.0"/>
  </joint>
  <joint name="BR_lower_joint" type="revolute">
    <parent link="BR_upper"/>
    <child link="BR_lower"/>
    <origin xyz="0 0 -0.107" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0.2" upper="2.8" effort="3.0" velocity="8.0"/>
  </joint>
  <joint name="BR_foot_joint" type="fixed">
    <parent link="BR_lower"/>
    <child link="BR_foot"/>
    <origin xyz="0 0 -0.145" rpy="0 0 0"/>
  </joint>
</robot>
