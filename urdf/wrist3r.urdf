<?xml version="1.0"?>
<!--
  wrist3r: the three-revolute wrist of Chelnokov (1994), section 3.

  Joint axes (the paper's X1'' = xi1, X2', X3):
    alpha_joint  about x of base_link   (the base axis xi1)
    beta_joint   about y of link_alpha  (the intermediate axis X2')
    gamma_joint  about z of link_beta   (the body axis X3)
  All three axes meet at one point (a spherical wrist). Every joint origin
  has rpy="0 0 0", so the orientation of end_link in the world is
  R = Rx(alpha) Ry(beta) Rz(gamma), i.e. lam = (3.7). Do not add rotations
  to the joint origins: (3.7)-(3.11) would no longer hold.

  beta reaches +-2.5 rad so that the gimbal lock cos(beta) = 0 (beta = +-pi/2)
  can be tested. URDF has no acceleration limits: manipquat.Manipulator takes
  accel_limit as a constructor argument.

  Inertias are those of the visual primitives (solid box / cylinder of the
  given mass), about each link's centre of mass; all positive definite.
-->
<robot name="wrist3r">

  <material name="grey"><color rgba="0.55 0.55 0.58 1.0"/></material>
  <material name="red"><color rgba="0.85 0.15 0.15 1.0"/></material>
  <material name="green"><color rgba="0.15 0.70 0.25 1.0"/></material>
  <material name="blue"><color rgba="0.15 0.35 0.85 1.0"/></material>
  <material name="yellow"><color rgba="0.95 0.80 0.10 1.0"/></material>

  <link name="world"/>

  <joint name="world_joint" type="fixed">
    <parent link="world"/>
    <child link="base_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>

  <!-- Pedestal: box 0.20 x 0.20 x 0.40 m, 5 kg, centre 0.20 m up. -->
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0.2" rpy="0 0 0"/>
      <mass value="5.0"/>
      <inertia ixx="0.08333333" ixy="0" ixz="0" iyy="0.08333333" iyz="0" izz="0.03333333"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.2" rpy="0 0 0"/>
      <geometry><box size="0.2 0.2 0.4"/></geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.2" rpy="0 0 0"/>
      <geometry><box size="0.2 0.2 0.4"/></geometry>
    </collision>
  </link>

  <!-- alpha: about x (xi1), at the wrist centre 0.5 m above the floor. -->
  <joint name="alpha_joint" type="revolute">
    <parent link="base_link"/>
    <child link="link_alpha"/>
    <origin xyz="0 0 0.5" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-3.14159265" upper="3.14159265" effort="20.0" velocity="6.0"/>
  </joint>

  <!-- Outer ring: cylinder r 0.04, length 0.20 along x, 1 kg. -->
  <link name="link_alpha">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.0008" ixy="0" ixz="0" iyy="0.00373333" iyz="0" izz="0.00373333"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 1.57079633 0"/>
      <geometry><cylinder radius="0.04" length="0.2"/></geometry>
      <material name="red"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 1.57079633 0"/>
      <geometry><cylinder radius="0.04" length="0.2"/></geometry>
    </collision>
  </link>

  <!-- beta: about y of the outer ring (X2'), same centre. -->
  <joint name="beta_joint" type="revolute">
    <parent link="link_alpha"/>
    <child link="link_beta"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.5" upper="2.5" effort="20.0" velocity="6.0"/>
  </joint>

  <!-- Inner ring: cylinder r 0.035, length 0.16 along y, 0.8 kg. -->
  <link name="link_beta">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.8"/>
      <inertia ixx="0.00195167" ixy="0" ixz="0" iyy="0.00049" iyz="0" izz="0.00195167"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="1.57079633 0 0"/>
      <geometry><cylinder radius="0.035" length="0.16"/></geometry>
      <material name="green"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="1.57079633 0 0"/>
      <geometry><cylinder radius="0.035" length="0.16"/></geometry>
    </collision>
  </link>

  <!-- gamma: about z of the inner ring (X3), same centre. -->
  <joint name="gamma_joint" type="revolute">
    <parent link="link_beta"/>
    <child link="end_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14159265" upper="3.14159265" effort="20.0" velocity="6.0"/>
  </joint>

  <!-- End link (body frame X): shaft along z (blue) and a pointer along x
       (yellow) so that rotation about X3 is visible. -->
  <link name="end_link">
    <inertial>
      <origin xyz="0 0 0.08" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.00111667" ixy="0" ixz="0" iyy="0.00111667" iyz="0" izz="0.0001"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.08" rpy="0 0 0"/>
      <geometry><cylinder radius="0.02" length="0.16"/></geometry>
      <material name="blue"/>
    </visual>
    <visual>
      <origin xyz="0.05 0 0.16" rpy="0 0 0"/>
      <geometry><box size="0.1 0.02 0.02"/></geometry>
      <material name="yellow"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.08" rpy="0 0 0"/>
      <geometry><cylinder radius="0.02" length="0.16"/></geometry>
    </collision>
  </link>

  <!-- Tool point at the tip of the shaft; same orientation as end_link. -->
  <joint name="tool_joint" type="fixed">
    <parent link="end_link"/>
    <child link="tool"/>
    <origin xyz="0 0 0.17" rpy="0 0 0"/>
  </joint>

  <!-- Tool marker: solid sphere r 0.015, 10 g. -->
  <link name="tool">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.01"/>
      <inertia ixx="9e-07" ixy="0" ixz="0" iyy="9e-07" iyz="0" izz="9e-07"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.015"/></geometry>
      <material name="yellow"/>
    </visual>
  </link>

</robot>
