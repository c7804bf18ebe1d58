<?xml version="1.0"?>
    <!-- Workspace of the simulated Bento Arm: a table (top at 0.20 m) and one fixed block at each
         end of the shoulder's range (+-1.2 rad), 0.04 m wide along the jaws' closing direction,
         so that the open gripper arrives around a block and closes on it. Loaded as a fixed
         base: nothing the arm does moves it. -->
    <robot name="bento_workspace">
      <material name="wood"><color rgba="0.7 0.55 0.35 1"/></material>
      <material name="red"><color rgba="0.8 0.2 0.2 1"/></material>
      <link name="table">
        <inertial><mass value="0"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>
        <visual><origin xyz="0.42 0 0.19"/><geometry><box size="0.6 1.4 0.02"/></geometry><material name="wood"/></visual>
        <collision><origin xyz="0.42 0 0.19"/><geometry><box size="0.6 1.4 0.02"/></geometry></collision>
        <!-- left block: at shoulder = +1.2 rad -->
        <visual><origin xyz="0.20473 0.52660 0.24" rpy="0 0 1.2"/><geometry><box size="0.04 0.03 0.08"/></geometry><material name="red"/></visual>
        <collision><origin xyz="0.20473 0.52660 0.24" rpy="0 0 1.2"/><geometry><box size="0.04 0.03 0.08"/></geometry></collision>
        <!-- right block: at shoulder = -1.2 rad -->
        <visual><origin xyz="0.20473 -0.52660 0.24" rpy="0 0 -1.2"/><geometry><box size="0.04 0.03 0.08"/></geometry><material name="red"/></visual>
        <collision><origin xyz="0.20473 -0.52660 0.24" rpy="0 0 -1.2"/><geometry><box size="0.04 0.03 0.08"/></geometry></collision>
      </link>
</robot>
