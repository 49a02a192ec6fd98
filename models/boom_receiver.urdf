<?xml version="1.0"?>
<!--
  boomdyn: flying boom and receiver in coupled mode (Yang, Yang & Lu 2017, section 1.2).

  The single source of kinematics, masses and inertias.  Frames follow conventions.md:
    tanker          = S_T (x forward, y starboard, z down; origin at the tanker centre of mass)
    fixed_boom      = S_B (origin at the pivot P, x from nozzle to pivot, y boom pitch axis)
    extension_boom  : axes of S_B, origin at the nozzle N
    receiver        : axes of S_R (body axes), origin at the nozzle N (= receptacle)
  Each movable joint carries one paper coordinate and is named after it; its value IS that
  coordinate:  R_TB = Rx(phi) Ry(theta);  N = P - (L_FB + l) x_B;
               R_BR = Rx(-phi_t) Ry(-theta_t) Rz(-psi_t)   (paper: S_R -> S_B by psi_t, theta_t, phi_t).
  Provenance tags (reference-configuration.md):  F found in a public source,  D derived from one,
  P from the paper,  E engineering estimate.
  Intermediate links of the universal joint (pivot_roll) and of the spherical joint (nozzle_roll,
  nozzle_pitch) are massless: the joints are ideal (paper assumption 4).  They say so with an explicit
  zero <inertial>, since some engines (PyBullet, DART) give a link without one 1 kg.
-->
<robot name="boom_receiver">
  <!-- MuJoCo reads this element when it imports the URDF (massless gimbal links); others ignore it. -->
  <mujoco>
    <compiler discardvisual="false" fusestatic="false" boundmass="1e-9" boundinertia="1e-12"/>
  </mujoco>

  <material name="tanker_grey"><color rgba="0.55 0.57 0.60 1"/></material>
  <material name="boom_yellow"><color rgba="0.95 0.75 0.10 1"/></material>
  <material name="eb_orange"><color rgba="0.95 0.45 0.10 1"/></material>
  <material name="receiver_blue"><color rgba="0.20 0.35 0.80 1"/></material>

  <!-- S_T.  Visual: the tanker's aft fuselage around the pivot (E, shape only). -->
  <link name="tanker">
    <visual>
      <origin xyz="-16.0 0 0.5" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="2.0" length="14.0"/></geometry>
      <material name="tanker_grey"/>
    </visual>
  </link>

  <!-- Universal joint at the pivot P: first roll about x_T ... -->
  <!-- pivot position in S_T (-22, 0, 2.5) m (E; only matters for a tanker wake model) -->
  <joint name="phi" type="revolute">
    <parent link="tanker"/>
    <child link="pivot_roll"/>
    <origin xyz="-22.0 0 2.5" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-3.14159" upper="3.14159" effort="1e9" velocity="100"/>
  </joint>
  <link name="pivot_roll"><inertial><mass value="0"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>

  <!-- ... then pitch about the new y axis. -->
  <joint name="theta" type="revolute">
    <parent link="pivot_roll"/>
    <child link="fixed_boom"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.14159" upper="3.14159" effort="1e9" velocity="100"/>
  </joint>

  <!-- Fixed boom (body 1).  E: 600 kg, centre of mass 5.5 m aft of the pivot on the boom axis,
       slender tube Jxx 24, Jyy = Jzz 6570 kg m^2 about its centre of mass (S_B axes). -->
  <link name="fixed_boom">
    <inertial>
      <origin xyz="-5.5 0 0" rpy="0 0 0"/>
      <mass value="600.0"/>
      <inertia ixx="24.0" ixy="0" ixz="0" iyy="6570.0" iyz="0" izz="6570.0"/>
    </inertial>
    <!-- fairing, diameter 0.40 m (E), from the pivot to the aft end at L_FB -->
    <visual>
      <origin xyz="-5.73 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.20" length="11.46"/></geometry>
      <material name="boom_yellow"/>
    </visual>
    <!-- elevator (horizontal surfaces, 2.2 m^2 total, E) at 9.5 m aft of the pivot -->
    <visual>
      <origin xyz="-9.5 0 0" rpy="0 0 0"/>
      <geometry><box size="0.80 2.75 0.06"/></geometry>
      <material name="boom_yellow"/>
    </visual>
    <!-- rudder (vertical surface, 1.1 m^2, E) at 9.5 m aft of the pivot -->
    <visual>
      <origin xyz="-9.5 0 -0.89" rpy="0 0 0"/>
      <geometry><box size="0.80 0.06 1.375"/></geometry>
      <material name="boom_yellow"/>
    </visual>
  </link>

  <!-- Telescope: prismatic along -x_B, so positive l extends.  Joint origin at the fixed boom's aft
       end, L_FB = 11.46 m aft of the pivot (D: chosen with the receptacle offset so that the paper's
       trim geometry results).  l = 0: extension boom fully inside.  Mechanical travel 0 ... 6 m (D). -->
  <joint name="l" type="prismatic">
    <parent link="fixed_boom"/>
    <child link="extension_boom"/>
    <origin xyz="-11.46 0 0" rpy="0 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="0.0" upper="6.0" effort="1e9" velocity="10"/>
  </joint>

  <!-- Extension boom (body 2), frame origin at the nozzle N.  E: 6.0 m long, 200 kg with fuel,
       centre of mass 3.0 m forward of the nozzle, Jxx 2, Jyy = Jzz 600 kg m^2. -->
  <link name="extension_boom">
    <inertial>
      <origin xyz="3.0 0 0" rpy="0 0 0"/>
      <mass value="200.0"/>
      <inertia ixx="2.0" ixy="0" ixz="0" iyy="600.0" iyz="0" izz="600.0"/>
    </inertial>
    <visual>
      <origin xyz="3.0 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.12" length="6.0"/></geometry>
      <material name="eb_orange"/>
    </visual>
  </link>

  <!-- Ideal spherical joint at the nozzle as three revolute joints about -x, -y, -z
       (R_BR = Rx(-phi_t) Ry(-theta_t) Rz(-psi_t)). -->
  <joint name="phi_t" type="revolute">
    <parent link="extension_boom"/>
    <child link="nozzle_roll"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-3.14159" upper="3.14159" effort="1e9" velocity="100"/>
  </joint>
  <link name="nozzle_roll"><inertial><mass value="0"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>
  <joint name="theta_t" type="revolute">
    <parent link="nozzle_roll"/>
    <child link="nozzle_pitch"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-1.5707" upper="1.5707" effort="1e9" velocity="100"/>
  </joint>
  <link name="nozzle_pitch"><inertial><mass value="0"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>
  <joint name="psi_t" type="revolute">
    <parent link="nozzle_pitch"/>
    <child link="receiver"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-3.14159" upper="3.14159" effort="1e9" velocity="100"/>
  </joint>

  <!-- Receiver (body 3), F-16 class.  Frame: S_R axes, origin at the receptacle (= nozzle).
       Mass 9295 kg and inertia Jx 12875, Jy 75674, Jz 85552, Jxz 1331 kg m^2 (F: Stevens & Lewis,
       "Aircraft Control and Simulation", F-16 model nlplant.c); inertia matrix
       [[Jx, 0, -Jxz], [0, Jy, 0], [-Jxz, 0, Jz]], so ixz = -Jxz.
       Receptacle relative to the centre of mass (+4.73, 0, -1.0) m in S_R (D: solved so that the
       paper's trim geometry results), hence the centre of mass at (-4.73, 0, +1.0) from the nozzle. -->
  <link name="receiver">
    <inertial>
      <origin xyz="-4.73 0 1.0" rpy="0 0 0"/>
      <mass value="9295.0"/>
      <inertia ixx="12875.0" ixy="0" ixz="-1331.0" iyy="75674.0" iyz="0" izz="85552.0"/>
    </inertial>
    <!-- fuselage (shape only, E) -->
    <visual>
      <origin xyz="-4.23 0 1.0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.65" length="15.0"/></geometry>
      <material name="receiver_blue"/>
    </visual>
    <!-- wing: span b = 9.144 m, mean chord 3.45 m (F) -->
    <visual>
      <origin xyz="-4.73 0 1.2" rpy="0 0 0"/>
      <geometry><box size="3.45 9.144 0.15"/></geometry>
      <material name="receiver_blue"/>
    </visual>
    <!-- horizontal tail -->
    <visual>
      <origin xyz="-10.5 0 1.2" rpy="0 0 0"/>
      <geometry><box size="1.8 5.6 0.10"/></geometry>
      <material name="receiver_blue"/>
    </visual>
    <!-- vertical tail -->
    <visual>
      <origin xyz="-10.2 0 -0.6" rpy="0 0 0"/>
      <geometry><box size="2.2 0.12 2.6"/></geometry>
      <material name="receiver_blue"/>
    </visual>
    <!-- receptacle marker at the nozzle -->
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.25"/></geometry>
      <material name="eb_orange"/>
    </visual>
  </link>
</robot>
