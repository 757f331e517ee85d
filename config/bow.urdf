<?xml version="1.0"?>
<!--
  Baxter-On-Wheels (BOW) for bow-cloth: a Rethink Baxter (no pedestal) on a powered wheelchair.
  Authored from shared/reference/baxter_bow_facts.md; the source IDs there are cited in brackets.

  Frames (REP-103: metres, radians, x forward, y left, z up; REP-105):
    base_link   on the floor under the mid-point of the drive axle (the unicycle reference point of eq. 2)
    chair       wheelchair reference frame, drive-axle mid-point, 0.145 m above the floor [K2]
    torso       Baxter's `base` frame (= torso), chair + (0.055, 0, 0.30), no rotation [K2]
    <side>_hand Baxter's hand flange [R1]
    <side>_gripper  tool point: electric gripper with extended_narrow fingers, the Rethink xacro default,
                0.1577 m beyond the flange along hand +z [R1g]. Chosen because it is the default gripper
                shipped in baxter_description and a sheet corner is held between the finger tips.
    head_camera_optical_frame  the head RGB-D camera, REP-103 optical convention.
  Joint limits and velocities are R1's (1.5 rad/s shoulder/elbow, 4.0 rad/s wrist, the conservative choice).
  Frame-only links carry a 1 g placeholder inertial (pybullet wants one). Collision shapes are R1's cylinders; the torso is a box inside the mesh's bounding box, the chair a box,
  wheels and casters cylinders [K2]. No meshes.
-->
<robot name="baxter_on_wheels">
  <material name="red"><color rgba="0.75 0.1 0.1 1"/></material>
  <material name="black"><color rgba="0.15 0.15 0.15 1"/></material>
  <material name="grey"><color rgba="0.6 0.6 0.6 1"/></material>
  <material name="blue"><color rgba="0.2 0.3 0.6 1"/></material>

  <!-- ===================== wheelchair base [K2] ===================== -->
  <link name="base_link"><inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.001"/><inertia ixx="1e-7" ixy="0" ixz="0" iyy="1e-7" iyz="0" izz="1e-7"/></inertial></link>
  <link name="chair">
    <inertial><origin xyz="0 0 0.125" rpy="0 0 0"/><mass value="60.0"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>
    <visual><origin xyz="0 0 0.125" rpy="0 0 0"/><geometry><box size="0.45 0.50 0.35"/></geometry><material name="blue"/></visual>
    <collision><origin xyz="0 0 0.125" rpy="0 0 0"/><geometry><box size="0.45 0.50 0.35"/></geometry></collision>
  </link>
  <joint name="chair_joint" type="fixed"><parent link="base_link"/><child link="chair"/><origin xyz="0 0 0.145" rpy="0 0 0"/></joint>
  <link name="left_drive_wheel">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="1.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><origin xyz="0 0 0" rpy="1.57079632679 0 0"/><geometry><cylinder radius="0.145" length="0.05"/></geometry><material name="black"/></visual>
    <collision><origin xyz="0 0 0" rpy="1.57079632679 0 0"/><geometry><cylinder radius="0.145" length="0.05"/></geometry></collision>
  </link>
  <joint name="left_drive_wheel_joint" type="fixed"><parent link="chair"/><child link="left_drive_wheel"/><origin xyz="0 0.275 0" rpy="0 0 0"/></joint>
  <link name="right_drive_wheel">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="1.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><origin xyz="0 0 0" rpy="1.57079632679 0 0"/><geometry><cylinder radius="0.145" length="0.05"/></geometry><material name="black"/></visual>
    <collision><origin xyz="0 0 0" rpy="1.57079632679 0 0"/><geometry><cylinder radius="0.145" length="0.05"/></geometry></collision>
  </link>
  <joint name="right_drive_wheel_joint" type="fixed"><parent link="chair"/><child link="right_drive_wheel"/><origin xyz="0 -0.275 0" rpy="0 0 0"/></joint>
  <link name="front_left_caster">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="1.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><origin xyz="0 0 0" rpy="1.57079632679 0 0"/><geometry><cylinder radius="0.07" length="0.04"/></geometry><material name="black"/></visual>
    <collision><origin xyz="0 0 0" rpy="1.57079632679 0 0"/><geometry><cylinder radius="0.07" length="0.04"/></geometry></collision>
  </link>
  <joint name="front_left_caster_joint" type="fixed"><parent link="chair"/><child link="front_left_caster"/><origin xyz="0.25 0.275 -0.075" rpy="0 0 0"/></joint>
  <link name="front_right_caster">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="1.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><origin xyz="0 0 0" rpy="1.57079632679 0 0"/><geometry><cylinder radius="0.07" length="0.04"/></geometry><material name="black"/></visual>
    <collision><origin xyz="0 0 0" rpy="1.57079632679 0 0"/><geometry><cylinder radius="0.07" length="0.04"/></geometry></collision>
  </link>
  <joint name="front_right_caster_joint" type="fixed"><parent link="chair"/><child link="front_right_caster"/><origin xyz="0.25 -0.275 -0.075" rpy="0 0 0"/></joint>
  <link name="rear_left_caster">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="1.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><origin xyz="0 0 0" rpy="1.57079632679 0 0"/><geometry><cylinder radius="0.07" length="0.04"/></geometry><material name="black"/></visual>
    <collision><origin xyz="0 0 0" rpy="1.57079632679 0 0"/><geometry><cylinder radius="0.07" length="0.04"/></geometry></collision>
  </link>
  <joint name="rear_left_caster_joint" type="fixed"><parent link="chair"/><child link="rear_left_caster"/><origin xyz="-0.32 0.10 -0.075" rpy="0 0 0"/></joint>
  <link name="rear_right_caster">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="1.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><origin xyz="0 0 0" rpy="1.57079632679 0 0"/><geometry><cylinder radius="0.07" length="0.04"/></geometry><material name="black"/></visual>
    <collision><origin xyz="0 0 0" rpy="1.57079632679 0 0"/><geometry><cylinder radius="0.07" length="0.04"/></geometry></collision>
  </link>
  <joint name="rear_right_caster_joint" type="fixed"><parent link="chair"/><child link="rear_right_caster"/><origin xyz="-0.32 -0.10 -0.075" rpy="0 0 0"/></joint>

  <!-- ===================== Baxter torso [R1, R1m] ===================== -->
  <link name="torso">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="35.336455"/><inertia ixx="1.849155" ixy="-0.000354" ixz="-0.154188" iyy="1.662671" iyz="0.003292" izz="0.802239"/></inertial>
    <visual><origin xyz="-0.0095 0 0.31225" rpy="0 0 0"/><geometry><box size="0.419 0.40 0.7475"/></geometry><material name="black"/></visual>
    <collision><origin xyz="-0.0095 0 0.31225" rpy="0 0 0"/><geometry><box size="0.419 0.40 0.7475"/></geometry></collision>
  </link>
  <joint name="torso_mount" type="fixed"><parent link="chair"/><child link="torso"/><origin xyz="0.055 0 0.30" rpy="0 0 0"/></joint>

  <!-- ===================== head (R1): pan joint, screen, head RGB-D camera ===================== -->
  <link name="head">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.547767"/><inertia ixx="0.004641" ixy="0.000159" ixz="0.000242" iyy="0.003295" iyz="-0.001324" izz="0.003415"/></inertial>
    <visual><origin xyz="0.10 0 0.0" rpy="0 -0.18 0"/><geometry><box size="0.03 0.28 0.18"/></geometry><material name="black"/></visual>
    <collision><origin xyz="-0.02 0.04 0.064" rpy="0 0 0"/><geometry><sphere radius="0.22"/></geometry></collision>
    <collision><origin xyz="-0.02 -0.04 0.064" rpy="0 0 0"/><geometry><sphere radius="0.22"/></geometry></collision>
  </link>
  <joint name="head_pan" type="revolute"><parent link="torso"/><child link="head"/><origin xyz="0.06 0 0.686" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-1.3963" upper="1.3963" velocity="1.0" effort="50"/></joint>
  <!-- head_camera: Baxter's head camera mount (R1), used here as the BOW's head RGB-D sensor.
       Its axes are x = robot left, y = up, z = optical axis (10.30 deg below horizontal at pan 0). -->
  <link name="head_camera"><inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.001"/><inertia ixx="1e-7" ixy="0" ixz="0" iyy="1e-7" iyz="0" izz="1e-7"/></inertial></link>
  <joint name="head_camera" type="fixed"><parent link="head"/><child link="head_camera"/><origin xyz="0.12839 0 0.06368" rpy="1.75057 0 1.57079632679"/></joint>
  <!-- REP-103 optical frame (x right, y down, z forward): head_camera turned 180 deg about its z -->
  <link name="head_camera_optical_frame"><inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.001"/><inertia ixx="1e-7" ixy="0" ixz="0" iyy="1e-7" iyz="0" izz="1e-7"/></inertial></link>
  <joint name="head_camera_optical" type="fixed"><parent link="head_camera"/><child link="head_camera_optical_frame"/><origin xyz="0 0 0" rpy="0 0 3.14159265359"/></joint>

  <!-- ===================== left arm (R1 baxter_base.urdf.xacro) ===================== -->
  <link name="left_arm_mount"><inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.001"/><inertia ixx="1e-7" ixy="0" ixz="0" iyy="1e-7" iyz="0" izz="1e-7"/></inertial></link>
  <joint name="left_torso_arm_mount" type="fixed"><parent link="torso"/><child link="left_arm_mount"/><origin xyz="0.024645 0.219645 0.118588" rpy="0 0 0.7854"/></joint>
  <link name="left_upper_shoulder">
    <inertial><origin xyz="0.01783 0.00086 0.19127" rpy="0 0 0"/><mass value="5.70044"/><inertia ixx="0.04709102262" ixy="0.00012787556" ixz="0.00614870039" iyy="0.03766976455" iyz="0.00078086899" izz="0.03595988478"/></inertial>
    <visual><origin xyz="0 0 0.1361" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.2722"/></geometry><material name="red"/></visual>
    <collision><origin xyz="0 0 0.1361" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.2722"/></geometry></collision>
  </link>
  <joint name="left_s0" type="revolute"><parent link="left_arm_mount"/><child link="left_upper_shoulder"/><origin xyz="0.055695 0 0.011038" rpy="0 0 0"/><axis xyz="0 0 1"/><limit lower="-1.70167993878" upper="1.70167993878" velocity="1.5" effort="50"/><dynamics damping="0.7" friction="0"/></joint>
  <link name="left_lower_shoulder">
    <inertial><origin xyz="0.06845 0.00269 -0.00529" rpy="0 0 0"/><mass value="3.22698"/><inertia ixx="0.01175209419" ixy="-0.00030096398" ixz="0.00207675762" iyy="0.0278859752" iyz="-0.00018821993" izz="0.02078749298"/></inertial>
    <visual><origin xyz="0 0 0.0" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.12"/></geometry><material name="red"/></visual>
    <collision><origin xyz="0 0 0.0" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.12"/></geometry></collision>
  </link>
  <link name="left_lower_shoulder_visual">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.001"/><inertia ixx="1e-7" ixy="0" ixz="0" iyy="1e-7" iyz="0" izz="1e-7"/></inertial>
    <visual><origin xyz="0 0 0.1365" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.273"/></geometry><material name="red"/></visual>
    <collision><origin xyz="0 0 0.1365" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.273"/></geometry></collision>
  </link>
  <joint name="left_e0_fixed" type="fixed"><parent link="left_lower_shoulder"/><child link="left_lower_shoulder_visual"/><origin xyz="0.107 0 0" rpy="1.57079632679 0 1.57079632679"/></joint>
  <joint name="left_s1" type="revolute"><parent link="left_upper_shoulder"/><child link="left_lower_shoulder"/><origin xyz="0.069 0 0.27035" rpy="-1.57079632679 0 0"/><axis xyz="0 0 1"/><limit lower="-2.147" upper="1.047" velocity="1.5" effort="50"/><dynamics damping="0.7" friction="0"/></joint>
  <link name="left_upper_elbow">
    <inertial><origin xyz="-0.00276 0.00132 0.18086" rpy="0 0 0"/><mass value="4.31272"/><inertia ixx="0.02661733557" ixy="0.00029270634" ixz="0.00392189887" iyy="0.02844355207" iyz="0.0010838933" izz="0.01248008322"/></inertial>
    <visual><origin xyz="0 0 -0.0535" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.107"/></geometry><material name="red"/></visual>
    <collision><origin xyz="0 0 -0.0535" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.107"/></geometry></collision>
  </link>
  <joint name="left_e0" type="revolute"><parent link="left_lower_shoulder"/><child link="left_upper_elbow"/><origin xyz="0.102 0 0" rpy="1.57079632679 0 1.57079632679"/><axis xyz="0 0 1"/><limit lower="-3.05417993878" upper="3.05417993878" velocity="1.5" effort="50"/><dynamics damping="0.7" friction="0"/></joint>
  <link name="left_lower_elbow">
    <inertial><origin xyz="0.02611 0.00159 -0.01117" rpy="0 0 0"/><mass value="2.07206"/><inertia ixx="0.00711582686" ixy="0.00036036173" ixz="0.0007459496" iyy="0.01318227876" iyz="-0.00019663418" izz="0.00926852064"/></inertial>
    <visual><origin xyz="0 0 0.0" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.1"/></geometry><material name="red"/></visual>
    <collision><origin xyz="0 0 0.0" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.1"/></geometry></collision>
  </link>
  <link name="left_lower_elbow_visual">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.001"/><inertia ixx="1e-7" ixy="0" ixz="0" iyy="1e-7" iyz="0" izz="1e-7"/></inertial>
    <visual><origin xyz="0 0 0.136" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.272"/></geometry><material name="red"/></visual>
    <collision><origin xyz="0 0 0.136" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.272"/></geometry></collision>
  </link>
  <joint name="left_w0_fixed" type="fixed"><parent link="left_lower_elbow"/><child link="left_lower_elbow_visual"/><origin xyz="0.088 0 0" rpy="1.57079632679 0 1.57079632679"/></joint>
  <joint name="left_e1" type="revolute"><parent link="left_upper_elbow"/><child link="left_lower_elbow"/><origin xyz="0.069 0 0.26242" rpy="-1.57079632679 -1.57079632679 0"/><axis xyz="0 0 1"/><limit lower="-0.05" upper="2.618" velocity="1.5" effort="50"/><dynamics damping="0.7" friction="0"/></joint>
  <link name="left_upper_forearm">
    <inertial><origin xyz="-0.00168 0.0046 0.13952" rpy="0 0 0"/><mass value="2.24665"/><inertia ixx="0.01667742825" ixy="0.00018403705" ixz="0.00018657629" iyy="0.01675457264" iyz="-0.00064732352" izz="0.0037463115"/></inertial>
    <visual><origin xyz="0 0 -0.044" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.088"/></geometry><material name="red"/></visual>
    <collision><origin xyz="0 0 -0.044" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.088"/></geometry></collision>
  </link>
  <joint name="left_w0" type="revolute"><parent link="left_lower_elbow"/><child link="left_upper_forearm"/><origin xyz="0.10359 0 0" rpy="1.57079632679 0 1.57079632679"/><axis xyz="0 0 1"/><limit lower="-3.059" upper="3.059" velocity="4.0" effort="15"/><dynamics damping="0.7" friction="0"/></joint>
  <link name="left_lower_forearm">
    <inertial><origin xyz="0.06041 0.00697 0.006" rpy="0 0 0"/><mass value="1.60979"/><inertia ixx="0.00387607152" ixy="-0.00044384784" ixz="-0.00021115038" iyy="0.00700537914" iyz="0.00015348067" izz="0.0055275524"/></inertial>
    <visual><origin xyz="0 0 0.0" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.1"/></geometry><material name="red"/></visual>
    <collision><origin xyz="0 0 0.0" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.1"/></geometry></collision>
  </link>
  <joint name="left_w1" type="revolute"><parent link="left_upper_forearm"/><child link="left_lower_forearm"/><origin xyz="0.01 0 0.2707" rpy="-1.57079632679 -1.57079632679 0"/><axis xyz="0 0 1"/><limit lower="-1.57079632679" upper="2.094" velocity="4.0" effort="15"/><dynamics damping="0.7" friction="0"/></joint>
  <link name="left_wrist">
    <inertial><origin xyz="0.00198 0.00125 0.01855" rpy="0 0 0"/><mass value="0.35093"/><inertia ixx="0.00025289155" ixy="0.00000575311" ixz="-0.00000159345" iyy="0.0002688601" iyz="-0.00000519818" izz="0.0003074118"/></inertial>
    <visual><origin xyz="0 0 0.0" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.165"/></geometry><material name="black"/></visual>
    <collision><origin xyz="0 0 0.0" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.165"/></geometry></collision>
  </link>
  <joint name="left_w2" type="revolute"><parent link="left_lower_forearm"/><child link="left_wrist"/><origin xyz="0.115975 0 0" rpy="1.57079632679 0 1.57079632679"/><axis xyz="0 0 1"/><limit lower="-3.059" upper="3.059" velocity="4.0" effort="15"/><dynamics damping="0.7" friction="0"/></joint>
  <link name="left_hand">
    <inertial><origin xyz="0.01093 0.00042 -0.01532" rpy="0 0 0"/><mass value="0.19125"/><inertia ixx="0.00017588" ixy="0.00000147073" ixz="0.0000243633" iyy="0.00021166377" iyz="0.00000172689" izz="0.00023745397"/></inertial>
    <visual><origin xyz="0 0 -0.0232" rpy="0 0 0"/><geometry><cylinder radius="0.04" length="0.0464"/></geometry><material name="black"/></visual>
    <collision><origin xyz="0 0 -0.0232" rpy="0 0 0"/><geometry><cylinder radius="0.04" length="0.0464"/></geometry></collision>
  </link>
  <joint name="left_hand" type="fixed"><parent link="left_wrist"/><child link="left_hand"/><origin xyz="0 0 0.11355" rpy="0 0 0"/></joint>
  <link name="left_gripper_base">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.3"/><inertia ixx="2e-08" ixy="0" ixz="0" iyy="3e-08" iyz="0" izz="2e-08"/></inertial>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><cylinder radius="0.029" length="0.05"/></geometry><material name="black"/></visual>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><cylinder radius="0.029" length="0.05"/></geometry></collision>
    <visual><origin xyz="0 0.015 0.077" rpy="0 0 0"/><geometry><box size="0.02 0.008 0.11"/></geometry><material name="grey"/></visual>
    <visual><origin xyz="0 -0.015 0.077" rpy="0 0 0"/><geometry><box size="0.02 0.008 0.11"/></geometry><material name="grey"/></visual>
  </link>
  <joint name="left_gripper_base" type="fixed"><parent link="left_hand"/><child link="left_gripper_base"/><origin xyz="0 0 0.025" rpy="0 0 0"/></joint>
  <!-- left_gripper: the grasp point between the finger tips (tool point of eqs. 6-8) -->
  <link name="left_gripper"><inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.001"/><inertia ixx="1e-7" ixy="0" ixz="0" iyy="1e-7" iyz="0" izz="1e-7"/></inertial></link>
  <joint name="left_endpoint" type="fixed"><parent link="left_gripper_base"/><child link="left_gripper"/><origin xyz="0 0 0.1327" rpy="0 0 0"/></joint>

  <!-- ===================== right arm (R1 baxter_base.urdf.xacro) ===================== -->
  <link name="right_arm_mount"><inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.001"/><inertia ixx="1e-7" ixy="0" ixz="0" iyy="1e-7" iyz="0" izz="1e-7"/></inertial></link>
  <joint name="right_torso_arm_mount" type="fixed"><parent link="torso"/><child link="right_arm_mount"/><origin xyz="0.024645 -0.219645 0.118588" rpy="0 0 -0.7854"/></joint>
  <link name="right_upper_shoulder">
    <inertial><origin xyz="0.01783 0.00086 0.19127" rpy="0 0 0"/><mass value="5.70044"/><inertia ixx="0.04709102262" ixy="0.00012787556" ixz="0.00614870039" iyy="0.03766976455" iyz="0.00078086899" izz="0.03595988478"/></inertial>
    <visual><origin xyz="0 0 0.1361" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.2722"/></geometry><material name="red"/></visual>
    <collision><origin xyz="0 0 0.1361" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.2722"/></geometry></collision>
  </link>
  <joint name="right_s0" type="revolute"><parent link="right_arm_mount"/><child link="right_upper_shoulder"/><origin xyz="0.055695 0 0.011038" rpy="0 0 0"/><axis xyz="0 0 1"/><limit lower="-1.70167993878" upper="1.70167993878" velocity="1.5" effort="50"/><dynamics damping="0.7" friction="0"/></joint>
  <link name="right_lower_shoulder">
    <inertial><origin xyz="0.06845 0.00269 -0.00529" rpy="0 0 0"/><mass value="3.22698"/><inertia ixx="0.01175209419" ixy="-0.00030096398" ixz="0.00207675762" iyy="0.0278859752" iyz="-0.00018821993" izz="0.02078749298"/></inertial>
    <visual><origin xyz="0 0 0.0" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.12"/></geometry><material name="red"/></visual>
    <collision><origin xyz="0 0 0.0" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.12"/></geometry></collision>
  </link>
  <link name="right_lower_shoulder_visual">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.001"/><inertia ixx="1e-7" ixy="0" ixz="0" iyy="1e-7" iyz="0" izz="1e-7"/></inertial>
    <visual><origin xyz="0 0 0.1365" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.273"/></geometry><material name="red"/></visual>
    <collision><origin xyz="0 0 0.1365" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.273"/></geometry></collision>
  </link>
  <joint name="right_e0_fixed" type="fixed"><parent link="right_lower_shoulder"/><child link="right_lower_shoulder_visual"/><origin xyz="0.107 0 0" rpy="1.57079632679 0 1.57079632679"/></joint>
  <joint name="right_s1" type="revolute"><parent link="right_upper_shoulder"/><child link="right_lower_shoulder"/><origin xyz="0.069 0 0.27035" rpy="-1.57079632679 0 0"/><axis xyz="0 0 1"/><limit lower="-2.147" upper="1.047" velocity="1.5" effort="50"/><dynamics damping="0.7" friction="0"/></joint>
  <link name="right_upper_elbow">
    <inertial><origin xyz="-0.00276 0.00132 0.18086" rpy="0 0 0"/><mass value="4.31272"/><inertia ixx="0.02661733557" ixy="0.00029270634" ixz="0.00392189887" iyy="0.02844355207" iyz="0.0010838933" izz="0.01248008322"/></inertial>
    <visual><origin xyz="0 0 -0.0535" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.107"/></geometry><material name="red"/></visual>
    <collision><origin xyz="0 0 -0.0535" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.107"/></geometry></collision>
  </link>
  <joint name="right_e0" type="revolute"><parent link="right_lower_shoulder"/><child link="right_upper_elbow"/><origin xyz="0.102 0 0" rpy="1.57079632679 0 1.57079632679"/><axis xyz="0 0 1"/><limit lower="-3.05417993878" upper="3.05417993878" velocity="1.5" effort="50"/><dynamics damping="0.7" friction="0"/></joint>
  <link name="right_lower_elbow">
    <inertial><origin xyz="0.02611 0.00159 -0.01117" rpy="0 0 0"/><mass value="2.07206"/><inertia ixx="0.00711582686" ixy="0.00036036173" ixz="0.0007459496" iyy="0.01318227876" iyz="-0.00019663418" izz="0.00926852064"/></inertial>
    <visual><origin xyz="0 0 0.0" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.1"/></geometry><material name="red"/></visual>
    <collision><origin xyz="0 0 0.0" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.1"/></geometry></collision>
  </link>
  <link name="right_lower_elbow_visual">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.001"/><inertia ixx="1e-7" ixy="0" ixz="0" iyy="1e-7" iyz="0" izz="1e-7"/></inertial>
    <visual><origin xyz="0 0 0.136" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.272"/></geometry><material name="red"/></visual>
    <collision><origin xyz="0 0 0.136" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.272"/></geometry></collision>
  </link>
  <joint name="right_w0_fixed" type="fixed"><parent link="right_lower_elbow"/><child link="right_lower_elbow_visual"/><origin xyz="0.088 0 0" rpy="1.57079632679 0 1.57079632679"/></joint>
  <joint name="right_e1" type="revolute"><parent link="right_upper_elbow"/><child link="right_lower_elbow"/><origin xyz="0.069 0 0.26242" rpy="-1.57079632679 -1.57079632679 0"/><axis xyz="0 0 1"/><limit lower="-0.05" upper="2.618" velocity="1.5" effort="50"/><dynamics damping="0.7" friction="0"/></joint>
  <link name="right_upper_forearm">
    <inertial><origin xyz="-0.00168 0.0046 0.13952" rpy="0 0 0"/><mass value="2.24665"/><inertia ixx="0.01667742825" ixy="0.00018403705" ixz="0.00018657629" iyy="0.01675457264" iyz="-0.00064732352" izz="0.0037463115"/></inertial>
    <visual><origin xyz="0 0 -0.044" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.088"/></geometry><material name="red"/></visual>
    <collision><origin xyz="0 0 -0.044" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.088"/></geometry></collision>
  </link>
  <joint name="right_w0" type="revolute"><parent link="right_lower_elbow"/><child link="right_upper_forearm"/><origin xyz="0.10359 0 0" rpy="1.57079632679 0 1.57079632679"/><axis xyz="0 0 1"/><limit lower="-3.059" upper="3.059" velocity="4.0" effort="15"/><dynamics damping="0.7" friction="0"/></joint>
  <link name="right_lower_forearm">
    <inertial><origin xyz="0.06041 0.00697 0.006" rpy="0 0 0"/><mass value="1.60979"/><inertia ixx="0.00387607152" ixy="-0.00044384784" ixz="-0.00021115038" iyy="0.00700537914" iyz="0.00015348067" izz="0.0055275524"/></inertial>
    <visual><origin xyz="0 0 0.0" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.1"/></geometry><material name="red"/></visual>
    <collision><origin xyz="0 0 0.0" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.1"/></geometry></collision>
  </link>
  <joint name="right_w1" type="revolute"><parent link="right_upper_forearm"/><child link="right_lower_forearm"/><origin xyz="0.01 0 0.2707" rpy="-1.57079632679 -1.57079632679 0"/><axis xyz="0 0 1"/><limit lower="-1.57079632679" upper="2.094" velocity="4.0" effort="15"/><dynamics damping="0.7" friction="0"/></joint>
  <link name="right_wrist">
    <inertial><origin xyz="0.00198 0.00125 0.01855" rpy="0 0 0"/><mass value="0.35093"/><inertia ixx="0.00025289155" ixy="0.00000575311" ixz="-0.00000159345" iyy="0.0002688601" iyz="-0.00000519818" izz="0.0003074118"/></inertial>
    <visual><origin xyz="0 0 0.0" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.165"/></geometry><material name="black"/></visual>
    <collision><origin xyz="0 0 0.0" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.165"/></geometry></collision>
  </link>
  <joint name="right_w2" type="revolute"><parent link="right_lower_forearm"/><child link="right_wrist"/><origin xyz="0.115975 0 0" rpy="1.57079632679 0 1.57079632679"/><axis xyz="0 0 1"/><limit lower="-3.059" upper="3.059" velocity="4.0" effort="15"/><dynamics damping="0.7" friction="0"/></joint>
  <link name="right_hand">
    <inertial><origin xyz="0.01093 0.00042 -0.01532" rpy="0 0 0"/><mass value="0.19125"/><inertia ixx="0.00017588" ixy="0.00000147073" ixz="0.0000243633" iyy="0.00021166377" iyz="0.00000172689" izz="0.00023745397"/></inertial>
    <visual><origin xyz="0 0 -0.0232" rpy="0 0 0"/><geometry><cylinder radius="0.04" length="0.0464"/></geometry><material name="black"/></visual>
    <collision><origin xyz="0 0 -0.0232" rpy="0 0 0"/><geometry><cylinder radius="0.04" length="0.0464"/></geometry></collision>
  </link>
  <joint name="right_hand" type="fixed"><parent link="right_wrist"/><child link="right_hand"/><origin xyz="0 0 0.11355" rpy="0 0 0"/></joint>
  <link name="right_gripper_base">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.3"/><inertia ixx="2e-08" ixy="0" ixz="0" iyy="3e-08" iyz="0" izz="2e-08"/></inertial>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><cylinder radius="0.029" length="0.05"/></geometry><material name="black"/></visual>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><cylinder radius="0.029" length="0.05"/></geometry></collision>
    <visual><origin xyz="0 0.015 0.077" rpy="0 0 0"/><geometry><box size="0.02 0.008 0.11"/></geometry><material name="grey"/></visual>
    <visual><origin xyz="0 -0.015 0.077" rpy="0 0 0"/><geometry><box size="0.02 0.008 0.11"/></geometry><material name="grey"/></visual>
  </link>
  <joint name="right_gripper_base" type="fixed"><parent link="right_hand"/><child link="right_gripper_base"/><origin xyz="0 0 0.025" rpy="0 0 0"/></joint>
  <!-- right_gripper: the grasp point between the finger tips (tool point of eqs. 6-8) -->
  <link name="right_gripper"><inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.001"/><inertia ixx="1e-7" ixy="0" ixz="0" iyy="1e-7" iyz="0" izz="1e-7"/></inertial></link>
  <joint name="right_endpoint" type="fixed"><parent link="right_gripper_base"/><child link="right_gripper"/><origin xyz="0 0 0.1327" rpy="0 0 0"/></joint>

</robot>
