<?xml version="1.0"?>
<!--
  The three-axis planar articulated arm of the pinvsc source paper
  (eqs. 13-15), in the world x-z plane with gravity along -z.

  Paper coordinates (x, y) are world (x, z): the tool path A = (0.2, 0) m to
  B = (0.2, 0.4) m is world (0.2, 0, 0) to (0.2, 0, 0.4). Joint axes are -y,
  so a positive joint angle turns the arm from +x towards +z and q1 (and
  q1 + q2) are measured from the horizontal, as in the paper's cos(q1) and
  cos(q1 + q2) gravity terms.

  Links 1 and 2 are uniform rods (CoM at a_i/2, inertia m_i a_i^2 / 12 about
  the CoM), m3 is a point mass at the wrist (end of link 2), and joint 3, the
  tool roll in the plane, carries no link inertia: only the rotor's N^2 J_m.
  The tool tip lies on joint 3's axis, so joint 3 turns the tool, not the tip.

  Every number, its unit and its origin: docs/paper-arm.md. Drive data use
  Drake's <drake:gear_ratio>/<drake:rotor_inertia> and pinvsc's own
  <pinvsc:motor> and <pinvsc:friction> elements.
-->
<!-- A drive variant of the paper arm (docs/study.md, 'The headroom mechanism'): motors 1-2 with a
     2000:1 gearhead and a weaker, higher-resistance winding, so that the voltage the path needs with the
     non-optimal gains (peak |U| 4.25 V) sits just above gamma = 3.837 V. Everything else as the bundled arm. -->
<robot name="paper_arm"
       xmlns:drake="http://drake.mit.edu"
       xmlns:pinvsc="https://github.com/pinvsc/pinvsc/xmlns/drive/1">

  <material name="base_grey"><color rgba="0.35 0.35 0.4 1"/></material>
  <material name="link_orange"><color rgba="0.95 0.55 0.15 1"/></material>
  <material name="link_blue"><color rgba="0.2 0.45 0.85 1"/></material>
  <material name="tool_green"><color rgba="0.2 0.7 0.3 1"/></material>

  <link name="base_link">
    <visual>
      <origin xyz="0 0 -0.05" rpy="0 0 0"/>
      <geometry><box size="0.12 0.12 0.1"/></geometry>
      <material name="base_grey"/>
    </visual>
  </link>

  <!-- Link 1: uniform rod, a1 = 0.30 m, m1 = 1.5 kg -->
  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-3.1416" upper="3.1416" velocity="2.0" effort="40.0"/>
    <dynamics damping="0.05" friction="0.2"/>
    <pinvsc:friction static="0.3" stribeck_velocity="0.05" regularization_velocity="0.001"/>
  </joint>
  <link name="link1">
    <inertial>
      <origin xyz="0.15 0 0" rpy="0 0 0"/>
      <mass value="1.5"/>
      <!-- m a^2 / 12 about the rod's CoM, for the axes normal to the rod -->
      <inertia ixx="0" ixy="0" ixz="0" iyy="0.01125" iyz="0" izz="0.01125"/>
    </inertial>
    <visual>
      <origin xyz="0.15 0 0" rpy="0 1.5708 0"/>
      <geometry><cylinder radius="0.02" length="0.30"/></geometry>
      <material name="link_orange"/>
    </visual>
  </link>

  <!-- Link 2: uniform rod, a2 = 0.30 m, m2 = 1.0 kg -->
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.30 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-3.1416" upper="3.1416" velocity="2.0" effort="25.0"/>
    <dynamics damping="0.05" friction="0.15"/>
    <pinvsc:friction static="0.2" stribeck_velocity="0.05" regularization_velocity="0.001"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="0.15 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0.0075" iyz="0" izz="0.0075"/>
    </inertial>
    <visual>
      <origin xyz="0.15 0 0" rpy="0 1.5708 0"/>
      <geometry><cylinder radius="0.016" length="0.30"/></geometry>
      <material name="link_blue"/>
    </visual>
  </link>

  <!-- m3 = 0.62 kg: a point mass at the wrist (the end of link 2) -->
  <joint name="wrist_mass_joint" type="fixed">
    <parent link="link2"/>
    <child link="wrist_mass"/>
    <origin xyz="0.30 0 0" rpy="0 0 0"/>
  </joint>
  <link name="wrist_mass">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.62"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
    <visual>
      <geometry><sphere radius="0.03"/></geometry>
      <material name="link_blue"/>
    </visual>
  </link>

  <!-- Joint 3: tool roll in the plane, no link inertia of its own -->
  <joint name="joint3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0.30 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-6.2832" upper="6.2832" velocity="3.0" effort="10.0"/>
    <dynamics damping="0.01" friction="0.05"/>
    <pinvsc:friction static="0.08" stribeck_velocity="0.05" regularization_velocity="0.001"/>
  </joint>
  <link name="link3">
    <visual>
      <origin xyz="0 0 0.03" rpy="0 0 0"/>
      <geometry><box size="0.012 0.05 0.06"/></geometry>
      <material name="tool_green"/>
    </visual>
  </link>

  <!-- The tool tip, on joint 3's axis -->
  <joint name="tool_joint" type="fixed">
    <parent link="link3"/>
    <child link="tool"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <link name="tool"/>

  <!-- The digital controller: sample period [s] (zero-order hold), computation
       delay [samples], plant steps per sample (plant step = period / substeps).
       Calibrated with the drives by tools/calibrate_paper_arm.py (third calibration: 1 kHz, no delay) -->
  <pinvsc:controller sample_period="1.0e-3" delay="0" substeps="10"/>

  <!-- Drives: a DC motor with gearhead per joint. Motors 1-2 (N, J_m, L, K_t = K_e)
       are calibrated on the paper's non-optimal figures as its Tables 1-2 imply
       them (e_wmax 0.0965 mm sat, 0.1274 mm sign; E 19.02 J, 51.19 J), R and the
       wrist mass m3 kept from the first calibration, L and J_m of motor 3 from
       the second; tools/calibrate_paper_arm.py, docs/paper-arm.md -->
  <transmission name="transmission1">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="joint1"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="motor1">
      <drake:gear_ratio value="2000"/>
      <drake:rotor_inertia value="5.5e-7"/>
      <pinvsc:motor resistance="2.113" inductance="7.3e-3" torque_constant="0.001454"
                    back_emf_constant="0.001454" voltage_limit="24"/>
    </actuator>
  </transmission>
  <transmission name="transmission2">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="joint2"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="motor2">
      <drake:gear_ratio value="2000"/>
      <drake:rotor_inertia value="5.5e-7"/>
      <pinvsc:motor resistance="2.113" inductance="7.3e-3" torque_constant="0.001454"
                    back_emf_constant="0.001454" voltage_limit="24"/>
    </actuator>
  </transmission>
  <transmission name="transmission3">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="joint3"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="motor3">
      <drake:gear_ratio value="100"/>
      <drake:rotor_inertia value="5.0e-6"/>
      <pinvsc:motor resistance="2.0" inductance="4.0e-3" torque_constant="0.01"
                    back_emf_constant="0.01" voltage_limit="24"/>
    </actuator>
  </transmission>
</robot>
