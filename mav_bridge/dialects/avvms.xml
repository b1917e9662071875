<?xml version="1.0"?>
<!--
  AVVMS dialect: what common.xml lacks for an amphibious vehicle-manipulator (6 bevel-variant drive
  units, 6-joint arm). HIL_ACTUATOR_CONTROLS carries the 6 motors (channels 0-5) and the 6 bevel servos
  (channels 6-11); the arm's joint torques travel in AVVMS_JOINT_TORQUE_COMMAND.

  Message ids 46000-46099 and command ids 46100-46199. Chosen because no dialect shipped with pymavlink
  2.4.50 uses them: common.xml stops at 12920, ASLUAV uses 8000s, uAvionix 10001-10008, loweheiser
  10151, ardupilotmega 11000-11060, python_array_test 17150s, icarous 42000-42001, cubepilot
  50001-50005, csAirLink 52000-52001, storm32 60000-60047, AVSSUAS 60050s.
-->
<mavlink>
  <include>common.xml</include>
  <!-- development.xml: the standard-modes messages AVAILABLE_MODES/CURRENT_MODE/AVAILABLE_MODES_MONITOR (435-437) -->
  <include>development.xml</include>
  <version>3</version>
  <dialect>0</dialect>
  <enums>
    <enum name="AVVMS_DOMAIN">
      <description>Bevel configuration (domain) of the vehicle.</description>
      <entry value="0" name="AVVMS_DOMAIN_UNKNOWN"><description>Not known / keep.</description></entry>
      <entry value="1" name="AVVMS_DOMAIN_DRIVE"><description>Land: the units are wheels.</description></entry>
      <entry value="2" name="AVVMS_DOMAIN_FLY"><description>Air: the units are rotors.</description></entry>
      <entry value="3" name="AVVMS_DOMAIN_SWIM"><description>Water: the units are thrusters.</description></entry>
    </enum>
    <enum name="AVVMS_DRIVE_ROLE">
      <description>Role a drive unit plays for its current bevel angle.</description>
      <entry value="0" name="AVVMS_DRIVE_ROLE_TRANSITION"><description>Bevel between configurations.</description></entry>
      <entry value="1" name="AVVMS_DRIVE_ROLE_ROTOR"><description>Rotor (unidirectional thrust in air).</description></entry>
      <entry value="2" name="AVVMS_DRIVE_ROLE_WHEEL"><description>Wheel (axle horizontal).</description></entry>
      <entry value="3" name="AVVMS_DRIVE_ROLE_THRUSTER"><description>Bidirectional thruster in water.</description></entry>
    </enum>
    <enum name="AVVMS_TRANSITION_STATE">
      <entry value="0" name="AVVMS_TRANSITION_STATE_IDLE"><description>No transition.</description></entry>
      <entry value="1" name="AVVMS_TRANSITION_STATE_IN_PROGRESS"><description>Bevels turning / motors changing role.</description></entry>
      <entry value="2" name="AVVMS_TRANSITION_STATE_DONE"><description>Last transition completed.</description></entry>
      <entry value="3" name="AVVMS_TRANSITION_STATE_FAILED"><description>Last transition refused or aborted.</description></entry>
    </enum>
    <enum name="MAV_CMD">
      <entry value="46100" name="MAV_CMD_AVVMS_EE_POSE" hasLocation="true" isDestination="true">
        <description>Move the end effector to a pose (local NED of the vehicle's world frame).</description>
        <param index="1" label="Roll" units="rad">End-effector roll.</param>
        <param index="2" label="Pitch" units="rad">End-effector pitch.</param>
        <param index="3" label="Yaw" units="rad">End-effector yaw.</param>
        <param index="4" label="Duration" units="s" minValue="0">Duration of the move (0: default).</param>
        <param index="5" label="X" units="m">North.</param>
        <param index="6" label="Y" units="m">East.</param>
        <param index="7" label="Z" units="m">Down.</param>
      </entry>
    </enum>
  </enums>
  <messages>
    <!-- Standard messages this pymavlink's common.xml / development.xml lack, copied verbatim (same id, names and
         field types, hence the same CRC extra) so the wire matches their owners: VISION_POSITION_DELTA from
         ardupilotmega.xml (ArduSub / BlueOS send a DVL with it), ESC_STATUS from upstream common.xml (PX4). -->
    <message id="291" name="ESC_STATUS">
      <description>ESC information for higher rate streaming.</description>
      <field type="uint8_t" name="index" instance="true">Index of the first ESC in this message. minValue = 0, maxValue = 60, increment = 4.</field>
      <field type="uint64_t" name="time_usec" units="us">Timestamp (UNIX Epoch time or time since system boot).</field>
      <field type="int32_t[4]" name="rpm" units="rpm">Reported motor RPM from each ESC (negative for reverse rotation).</field>
      <field type="float[4]" name="voltage" units="V">Voltage measured from each ESC.</field>
      <field type="float[4]" name="current" units="A">Current measured from each ESC.</field>
    </message>
    <message id="11011" name="VISION_POSITION_DELTA">
      <description>Camera vision based attitude and position deltas.</description>
      <field name="time_usec" type="uint64_t" units="us">Timestamp (synced to UNIX time or since system boot).</field>
      <field name="time_delta_usec" type="uint64_t" units="us">Time since the last reported camera frame.</field>
      <field type="float[3]" name="angle_delta" units="rad">Defines a rotation vector [roll, pitch, yaw] to the current MAV_FRAME_BODY_FRD from the previous MAV_FRAME_BODY_FRD.</field>
      <field type="float[3]" name="position_delta" units="m">Change in position to the current MAV_FRAME_BODY_FRD from the previous FRAME_BODY_FRD rotated to the current MAV_FRAME_BODY_FRD.</field>
      <field type="float" name="confidence" units="%">Normalised confidence value from 0 to 100.</field>
    </message>
    <message id="46000" name="AVVMS_JOINT_TORQUE_COMMAND">
      <description>Arm joint torque command, sent by the autopilot with each HIL_ACTUATOR_CONTROLS.</description>
      <field type="uint64_t" name="time_usec" units="us">Timestamp (vehicle time of the sensor step it answers).</field>
      <field type="float[6]" name="torque" units="N.m">Joint torques, joints 1-6.</field>
      <field type="uint8_t" name="flags">Bit 0: lockstep (the plant waits for it before stepping).</field>
    </message>
    <message id="46001" name="AVVMS_JOINT_STATE">
      <description>Arm joint encoders and applied torques.</description>
      <field type="uint64_t" name="time_usec" units="us">Timestamp (vehicle time).</field>
      <field type="float[6]" name="position" units="rad">Joint angles.</field>
      <field type="float[6]" name="velocity" units="rad/s">Joint rates.</field>
      <field type="float[6]" name="effort" units="N.m">Applied joint torques (after limits).</field>
    </message>
    <message id="46002" name="AVVMS_DRIVE_STATE">
      <description>State of the six drive units.</description>
      <field type="uint64_t" name="time_usec" units="us">Timestamp (vehicle time).</field>
      <field type="float[6]" name="bevel_angle" units="rad">Measured bevel angles (encoders), wrapped to [-pi, pi).</field>
      <field type="float[6]" name="motor_speed" units="rad/s">Motor (rotor, propeller or wheel) speeds.</field>
      <field type="float[6]" name="thrust" units="N">Thrust along the unit axis (0 in wheel role).</field>
      <field type="uint8_t[6]" name="role" enum="AVVMS_DRIVE_ROLE">Role of each unit.</field>
    </message>
    <message id="46003" name="AVVMS_CONTACT_STATE">
      <description>Ground contact and submersion of the vehicle.</description>
      <field type="uint64_t" name="time_usec" units="us">Timestamp (vehicle time).</field>
      <field type="float[6]" name="normal_force" units="N">Ground normal force at each unit's contact point.</field>
      <field type="uint8_t" name="contact_mask">Bit i set: unit i touches the ground.</field>
      <field type="float" name="submerged_fraction">Submerged fraction of the hull volume, 0..1.</field>
    </message>
    <message id="46004" name="AVVMS_END_EFFECTOR">
      <description>End-effector pose and twist in the local NED frame.</description>
      <field type="uint64_t" name="time_usec" units="us">Timestamp (vehicle time).</field>
      <field type="float[3]" name="position" units="m">Position NED.</field>
      <field type="float[4]" name="q">Attitude quaternion w, x, y, z (end-effector frame to NED).</field>
      <field type="float[3]" name="velocity" units="m/s">Linear velocity NED.</field>
      <field type="float[3]" name="angular_velocity" units="rad/s">Angular velocity NED.</field>
    </message>
    <message id="46005" name="AVVMS_DOMAIN_STATUS">
      <description>Domain (bevel configuration) and transition progress.</description>
      <field type="uint64_t" name="time_usec" units="us">Timestamp (vehicle time).</field>
      <field type="uint8_t" name="domain" enum="AVVMS_DOMAIN">Current domain.</field>
      <field type="uint8_t" name="target_domain" enum="AVVMS_DOMAIN">Domain being transitioned to (= domain when idle).</field>
      <field type="uint8_t" name="state" enum="AVVMS_TRANSITION_STATE">Transition state.</field>
      <field type="float" name="progress">Transition progress 0..1.</field>
    </message>
    <message id="46006" name="AVVMS_FAULT_INJECT">
      <description>A failure injection forwarded by the autopilot to the plant over the HIL link (from
        MAV_CMD_INJECT_FAILURE, PX4's units, types and instance numbering). The plant applies it; the plant sends
        nothing back about it: the autopilot learns of the failure only from its sensors.</description>
      <field type="uint64_t" name="time_usec" units="us">Vehicle time of the command.</field>
      <field type="uint8_t" name="failure_unit" enum="FAILURE_UNIT">Failing unit (drive units: FAILURE_UNIT_SYSTEM_MOTOR / _SERVO; the DVL is FAILURE_UNIT_SENSOR_VIO).</field>
      <field type="uint8_t" name="failure_type" enum="FAILURE_TYPE">Failure type (FAILURE_TYPE_OK clears).</field>
      <field type="uint8_t" name="instance">Instance, 1-based (drive unit 1..6); 0 = every instance.</field>
      <field type="float" name="value">Type-specific value: the thrust fraction a FAILURE_TYPE_WRONG motor still gives (0..1); NaN otherwise.</field>
    </message>
  </messages>
</mavlink>
