<?xml version="1.0"?>
<!-- A Panda-class 7-DoF arm with a two-finger hand, for robot = "urdf" and the Pinocchio parity tests.
     Joint frames: Franka Emika's published kinematics, as franka_description's panda URDF places them
     (link lengths 0.333, 0.316, 0.0825, 0.384, 0.088, flange 0.107 m). Link masses are of the
     magnitude Gaz et al. identified (RA-L 4(4), 2019); centres of mass and inertias (solid
     cylinders) are plausible, not identified values: the tests need a realistic structure, and
     the two prismatic finger joints that adam-robotics 0.5.0 cannot take unlocked. -->
<robot name="panda">
  <link name="link0">
    <inertial>
      <origin xyz="-0.025 0 0.06" rpy="0 0 0"/>
      <mass value="2.81"/>
      <inertia ixx="0.0102799167" ixy="0" ixz="0" iyy="0.0102799167" iyz="0" izz="0.0113805"/>
    </inertial>
  </link>
  <link name="link1">
    <inertial>
      <origin xyz="0.0039 0.0021 -0.0476" rpy="0 0 0"/>
      <mass value="4.97"/>
      <inertia ixx="0.0226549167" ixy="0" ixz="0" iyy="0.0226549167" iyz="0" izz="0.0121765"/>
    </inertial>
  </link>
  <link name="link2">
    <inertial>
      <origin xyz="-0.0031 -0.0287 0.0035" rpy="0 0 0"/>
      <mass value="0.65"/>
      <inertia ixx="0.001365" ixy="0" ixz="0" iyy="0.00117" iyz="0" izz="0.001365"/>
    </inertial>
  </link>
  <link name="link3">
    <inertial>
      <origin xyz="0.0275 0.0392 -0.0666" rpy="0 0 0"/>
      <mass value="3.23"/>
      <inertia ixx="0.0136736667" ixy="0" ixz="0" iyy="0.0136736667" iyz="0" izz="0.005814"/>
    </inertial>
  </link>
  <link name="link4">
    <inertial>
      <origin xyz="-0.0532 0.1044 0.0275" rpy="0 0 0"/>
      <mass value="3.59"/>
      <inertia ixx="0.0151976667" ixy="0" ixz="0" iyy="0.006462" iyz="0" izz="0.0151976667"/>
    </inertial>
  </link>
  <link name="link5">
    <inertial>
      <origin xyz="-0.012 0.041 -0.0383" rpy="0 0 0"/>
      <mass value="1.23"/>
      <inertia ixx="0.007175" ixy="0" ixz="0" iyy="0.007175" iyz="0" izz="0.0015375"/>
    </inertial>
  </link>
  <link name="link6">
    <inertial>
      <origin xyz="0.0601 -0.0141 -0.0105" rpy="0 0 0"/>
      <mass value="1.67"/>
      <inertia ixx="0.00243541667" ixy="0" ixz="0" iyy="0.00243541667" iyz="0" izz="0.0020875"/>
    </inertial>
  </link>
  <link name="link7">
    <inertial>
      <origin xyz="0.0105 -0.0043 0.0616" rpy="0 0 0"/>
      <mass value="0.74"/>
      <inertia ixx="0.000518" ixy="0" ixz="0" iyy="0.000518" iyz="0" izz="0.000592"/>
    </inertial>
  </link>
  <link name="hand">
    <inertial>
      <origin xyz="-0.01 0 0.03" rpy="0 0 0"/>
      <mass value="0.73"/>
      <inertia ixx="0.000511" ixy="0" ixz="0" iyy="0.000511" iyz="0" izz="0.000584"/>
    </inertial>
  </link>
  <link name="leftfinger">
    <inertial>
      <origin xyz="0 0.01 0.02" rpy="0 0 0"/>
      <mass value="0.015"/>
      <inertia ixx="2.375e-06" ixy="0" ixz="0" iyy="2.375e-06" iyz="0" izz="7.5e-07"/>
    </inertial>
  </link>
  <link name="rightfinger">
    <inertial>
      <origin xyz="0 -0.01 0.02" rpy="0 0 0"/>
      <mass value="0.015"/>
      <inertia ixx="2.375e-06" ixy="0" ixz="0" iyy="2.375e-06" iyz="0" izz="7.5e-07"/>
    </inertial>
  </link>
  <link name="link8"/>
  <link name="tcp"/>
  <joint name="joint1" type="revolute">
    <parent link="link0"/>
    <child link="link1"/>
    <origin xyz="0 0 0.333" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9" upper="2.9" effort="87" velocity="2.175"/>
  </joint>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0 0 0" rpy="-1.57079633 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9" upper="2.9" effort="87" velocity="2.175"/>
  </joint>
  <joint name="joint3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0 -0.316 0" rpy="1.57079633 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9" upper="2.9" effort="87" velocity="2.175"/>
  </joint>
  <joint name="joint4" type="revolute">
    <parent link="link3"/>
    <child link="link4"/>
    <origin xyz="0.0825 0 0" rpy="1.57079633 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9" upper="2.9" effort="87" velocity="2.175"/>
  </joint>
  <joint name="joint5" type="revolute">
    <parent link="link4"/>
    <child link="link5"/>
    <origin xyz="-0.0825 0.384 0" rpy="-1.57079633 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9" upper="2.9" effort="87" velocity="2.175"/>
  </joint>
  <joint name="joint6" type="revolute">
    <parent link="link5"/>
    <child link="link6"/>
    <origin xyz="0 0 0" rpy="1.57079633 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9" upper="2.9" effort="87" velocity="2.175"/>
  </joint>
  <joint name="joint7" type="revolute">
    <parent link="link6"/>
    <child link="link7"/>
    <origin xyz="0.088 0 0" rpy="1.57079633 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9" upper="2.9" effort="87" velocity="2.175"/>
  </joint>
  <joint name="flange" type="fixed">
    <parent link="link7"/>
    <child link="link8"/>
    <origin xyz="0 0 0.107" rpy="0 0 0"/>
  </joint>
  <joint name="hand_joint" type="fixed">
    <parent link="link8"/>
    <child link="hand"/>
    <origin xyz="0 0 0" rpy="0 0 -0.785398163"/>
  </joint>
  <joint name="finger_joint1" type="prismatic">
    <parent link="hand"/>
    <child link="leftfinger"/>
    <origin xyz="0 0 0.0584" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0" upper="0.04" effort="20" velocity="0.2"/>
  </joint>
  <joint name="finger_joint2" type="prismatic">
    <parent link="hand"/>
    <child link="rightfinger"/>
    <origin xyz="0 0 0.0584" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0" upper="0.04" effort="20" velocity="0.2"/>
  </joint>
  <joint name="tcp_joint" type="fixed">
    <parent link="hand"/>
    <child link="tcp"/>
    <origin xyz="0 0 0.1034" rpy="0 0 0"/>
  </joint>
</robot>
