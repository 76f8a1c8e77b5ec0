<?xml version="1.0"?>
<!-- quadcbf MAVLink dialect: obstacle states to the vehicle, controller status from it.
     Message ids 44000-44099: a block that all.xml (pymavlink 2.4.50) leaves free;
     tests/test_dialect.py checks that it still is. -->
<mavlink>
  <include>common.xml</include>
  <dialect>44</dialect>
  <enums>
    <enum name="QUADCBF_CONTROLLER">
      <description>Controller flown by the vehicle.</description>
      <entry value="0" name="QUADCBF_CONTROLLER_CBF_EB"><description>Closed-form CBF filter, elliptical boundary.</description></entry>
      <entry value="1" name="QUADCBF_CONTROLLER_CBF_CB"><description>Closed-form CBF filter, circular boundary.</description></entry>
      <entry value="2" name="QUADCBF_CONTROLLER_MPC_DC"><description>NMPC with distance constraints.</description></entry>
      <entry value="3" name="QUADCBF_CONTROLLER_MPC_CBF"><description>NMPC with discrete-time CBF constraints.</description></entry>
      <entry value="4" name="QUADCBF_CONTROLLER_MPC_CBF_CONT"><description>NMPC with continuous CBF constraints.</description></entry>
    </enum>
    <enum name="QUADCBF_SOLVER_STATUS">
      <description>Status of the last controller step (the generated solver's computed status).</description>
      <entry value="0" name="QUADCBF_SOLVER_STATUS_CONVERGED"><description>Converged, or a closed-form step.</description></entry>
      <entry value="1" name="QUADCBF_SOLVER_STATUS_ITERATION_LIMIT"><description>Iteration limit reached (always so in real-time iteration).</description></entry>
      <entry value="2" name="QUADCBF_SOLVER_STATUS_INFEASIBLE"><description>Safety constraints could not be met; fallback flown.</description></entry>
      <entry value="3" name="QUADCBF_SOLVER_STATUS_NUMERICAL_FAILURE"><description>Non-finite or inconsistent solve; fallback flown.</description></entry>
    </enum>
  </enums>
  <messages>
    <message id="44000" name="QUADCBF_OBSTACLE">
      <description>State of one obstacle for the safety controller, local NED. Sent by the ground side; the vehicle keeps the last state of each slot and predicts it at constant acceleration.</description>
      <field type="uint64_t" name="time_usec" units="us">Time of the state (simulation clock).</field>
      <field type="uint8_t" name="target_system">System ID.</field>
      <field type="uint8_t" name="target_component">Component ID.</field>
      <field type="uint8_t" name="slot">Obstacle slot, 0-based.</field>
      <field type="uint8_t" name="active">1: obstacle present; 0: clear the slot.</field>
      <field type="float" name="x" units="m">North.</field>
      <field type="float" name="y" units="m">East.</field>
      <field type="float" name="z" units="m">Down.</field>
      <field type="float" name="vx" units="m/s">North velocity.</field>
      <field type="float" name="vy" units="m/s">East velocity.</field>
      <field type="float" name="vz" units="m/s">Down velocity.</field>
      <field type="float" name="ax" units="m/s/s">North acceleration.</field>
      <field type="float" name="ay" units="m/s/s">East acceleration.</field>
      <field type="float" name="az" units="m/s/s">Down acceleration.</field>
      <field type="float" name="radius" units="m">Radius.</field>
    </message>
    <message id="44001" name="QUADCBF_CONTROLLER_STATUS">
      <description>Onboard status of one controller step.</description>
      <field type="uint64_t" name="time_usec" units="us">Time of the step (simulation clock).</field>
      <field type="float" name="decision_time_us" units="us">Wall time of the generated controller's call (the C function, entered through cffi).</field>
      <field type="float" name="step_time_us" units="us">Wall time of the whole control step in the vehicle loop (obstacle prediction, input checks, the call, latching the command).</field>
      <field type="float" name="h1">Barrier h1 of the closest obstacle (closed form; NaN for the MPCs).</field>
      <field type="uint8_t" name="controller" enum="QUADCBF_CONTROLLER">Controller flown.</field>
      <field type="uint8_t" name="filter_active">1 while the CBF filter modifies the command.</field>
      <field type="uint8_t" name="solver_status" enum="QUADCBF_SOLVER_STATUS">Status of the step.</field>
      <field type="uint8_t" name="solver_iterations">SQP iterations of the step.</field>
      <field type="uint32_t" name="fallback_count">Fallbacks flown since arming.</field>
      <field type="uint32_t" name="deadline_misses">Real-time mode: physics periods started late since boot (0 in lockstep).</field>
    </message>
    <message id="44002" name="QUADCBF_LOCKSTEP">
      <description>Lockstep clock grant. Ground to vehicle: run the simulation clock up to time_usec as fast as the controllers allow, then pause. Vehicle to ground: the clock has reached time_usec and is paused. Ignored in real-time mode.</description>
      <field type="uint64_t" name="time_usec" units="us">Simulation time granted, or reached.</field>
      <field type="uint8_t" name="target_system">System ID (0: broadcast).</field>
      <field type="uint8_t" name="target_component">Component ID (0: broadcast).</field>
    </message>
  </messages>
</mavlink>
