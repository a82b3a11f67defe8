<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="APVSEA_Plant_ME" guid="{content-hash: set by fmus.metadata at build time}"
  description="APVSEA actuator (Cheng &amp; Huang), compiled from its bond graph: Model Exchange (sensors sampled at time events, backlash contact edges as state events) and Co-Simulation (linearly implicit midpoint rule). SI units."
  generationTool="apvsea-rfdi codegen/plant_c.py" variableNamingConvention="structured"
  numberOfEventIndicators="4">
  <ModelExchange modelIdentifier="APVSEA_Plant_ME" canGetAndSetFMUstate="true" canNotUseMemoryManagementFunctions="true"/>
  <CoSimulation modelIdentifier="APVSEA_Plant_ME" canHandleVariableCommunicationStepSize="true" canGetAndSetFMUstate="true" canNotUseMemoryManagementFunctions="true"/>
  <UnitDefinitions>
    <Unit name="1/s"/>
    <Unit name="J"/>
    <Unit name="N"/>
    <Unit name="N m"/>
    <Unit name="N m s/rad"/>
    <Unit name="N m s/rad^2"/>
    <Unit name="N m/rad"/>
    <Unit name="N s/m"/>
    <Unit name="N/m"/>
    <Unit name="N/m^3"/>
    <Unit name="kg m^2"/>
    <Unit name="m"/>
    <Unit name="m/rad"/>
    <Unit name="m/s"/>
    <Unit name="rad"/>
    <Unit name="rad/s"/>
    <Unit name="rad/s/s"/>
    <Unit name="s"/>
  </UnitDefinitions>
  <DefaultExperiment startTime="0.0" stopTime="6.0" stepSize="0.001" tolerance="1e-06"/>
  <ModelVariables>
    <ScalarVariable name="J_m" valueReference="0" description="motor-01 side inertia: rotor, pulleys of timing belt 01, ball screw" causality="parameter" variability="fixed" initial="exact">
      <Real unit="kg m^2" min="0.0" max="1.0" start="4e-05"/>
    </ScalarVariable>
    <ScalarVariable name="b_m" valueReference="1" description="motor-side viscous friction (bearings, screw)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="N m s/rad" min="0.0" max="1.0" start="0.0001"/>
    </ScalarVariable>
    <ScalarVariable name="beta" valueReference="2" description="timing belt 01 + ball screw: nut travel per motor radian (lead 4 mm, belt 01 1:1)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m/rad" min="0.0" max="0.1" start="0.0006366197723675814"/>
    </ScalarVariable>
    <ScalarVariable name="alpha" valueReference="3" description="timing belt 02: belt travel per output-link radian (link pulley radius 30 mm)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m/rad" min="0.0" max="1.0" start="0.03"/>
    </ScalarVariable>
    <ScalarVariable name="k" valueReference="4" description="linear stiffness of the series spring" causality="parameter" variability="fixed" initial="exact">
      <Real unit="N/m" min="0.0" max="100000000.0" start="25000.0"/>
    </ScalarVariable>
    <ScalarVariable name="b" valueReference="5" description="viscous damping parallel to the spring" causality="parameter" variability="fixed" initial="exact">
      <Real unit="N s/m" min="0.0" max="1000000.0" start="100.0"/>
    </ScalarVariable>
    <ScalarVariable name="I_o" valueReference="6" description="output-link inertia about its joint, including the reflected moving plant (alpha^2 m_p)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="kg m^2" min="0.0" max="100.0" start="0.025"/>
    </ScalarVariable>
    <ScalarVariable name="b_o" valueReference="7" description="viscous friction of the output-link joint" causality="parameter" variability="fixed" initial="exact">
      <Real unit="N m s/rad" min="0.0" max="100.0" start="0.02"/>
    </ScalarVariable>
    <ScalarVariable name="W" valueReference="8" description="weight of the output link and its load" causality="parameter" variability="fixed" initial="exact">
      <Real unit="N" min="0.0" max="10000.0" start="14.7"/>
    </ScalarVariable>
    <ScalarVariable name="l_c" valueReference="9" description="distance from the joint to the centroid of link and load" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m" min="0.0" max="10.0" start="0.15"/>
    </ScalarVariable>
    <ScalarVariable name="enc_m_cpr" valueReference="10" description="motor-01 encoder counts per revolution (2000 lines, x4)" causality="parameter" variability="fixed" initial="exact">
      <Integer min="1" max="16777216" start="8000"/>
    </ScalarVariable>
    <ScalarVariable name="enc_o_cpr" valueReference="11" description="output-link encoder counts per revolution (4096 lines, x4)" causality="parameter" variability="fixed" initial="exact">
      <Integer min="1" max="16777216" start="16384"/>
    </ScalarVariable>
    <ScalarVariable name="pot_range" valueReference="12" description="potentiometer measuring range, +- this deflection" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m" min="0.0" max="1.0" start="0.01"/>
    </ScalarVariable>
    <ScalarVariable name="pot_bits" valueReference="13" description="ADC resolution of the potentiometer channel" causality="parameter" variability="fixed" initial="exact">
      <Integer min="1" max="32" start="12"/>
    </ScalarVariable>
    <ScalarVariable name="pot_noise" valueReference="14" description="standard deviation of the potentiometer's white noise" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m" min="0.0" max="0.01" start="2e-06"/>
    </ScalarVariable>
    <ScalarVariable name="seed" valueReference="15" description="seed of the sensor noise generator" causality="parameter" variability="fixed" initial="exact">
      <Integer min="0" max="2147483647" start="0"/>
    </ScalarVariable>
    <ScalarVariable name="pot_spike_rate" valueReference="16" description="mean rate of single-sample spikes on the potentiometer reading (0 = off)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="1/s" min="0.0" max="1000.0" start="0.0"/>
    </ScalarVariable>
    <ScalarVariable name="pot_spike_amp" valueReference="17" description="size of a potentiometer spike, added with random sign" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m" min="0.0" max="1.0" start="0.0"/>
    </ScalarVariable>
    <ScalarVariable name="tau_c_link" valueReference="18" description="Coulomb friction torque of the output-link joint (0 = off)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="N m" min="0.0" max="100.0" start="0.0"/>
    </ScalarVariable>
    <ScalarVariable name="F_c_screw" valueReference="19" description="Coulomb friction force at the ball-screw nut (0 = off)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="N" min="0.0" max="10000.0" start="0.0"/>
    </ScalarVariable>
    <ScalarVariable name="omega_s" valueReference="20" description="velocity scale of the smooth sign tanh(omega/omega_s) of Coulomb friction (link-angle equivalent)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="rad/s" min="0.0" max="10.0" start="0.01"/>
    </ScalarVariable>
    <ScalarVariable name="k3" valueReference="21" description="cubic stiffening of the spring, F = k x + k3 x^3 (0 = off)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="N/m^3" min="0.0" max="100000000000000.0" start="0.0"/>
    </ScalarVariable>
    <ScalarVariable name="backlash" valueReference="22" description="total backlash of timing belt 02, in output-link angle (0 = off)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="rad" min="0.0" max="0.5" start="0.0"/>
    </ScalarVariable>
    <ScalarVariable name="k_belt" valueReference="23" description="contact stiffness of timing belt 02 once the backlash is taken up (used only with backlash &gt; 0)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="N/m" min="0.0" max="10000000000.0" start="2000000.0"/>
    </ScalarVariable>
    <ScalarVariable name="pot_delay" valueReference="24" description="delay of the potentiometer channel (0 = off)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="s" min="0.0" max="1.0" start="0.0"/>
    </ScalarVariable>
    <ScalarVariable name="tau_max" valueReference="25" description="motor torque saturation |tau| &lt;= tau_max (0 = off)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="N m" min="0.0" max="100.0" start="0.0"/>
    </ScalarVariable>
    <ScalarVariable name="theta_stop" valueReference="26" description="end stops of the output-link joint at +- theta_stop (0 = hanging down)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="rad" min="0.0" max="10.0" start="2.5"/>
    </ScalarVariable>
    <ScalarVariable name="k_stop" valueReference="27" description="stiffness of an end-stop bumper (link-angle penetration)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="N m/rad" min="0.0" max="10000000.0" start="500.0"/>
    </ScalarVariable>
    <ScalarVariable name="b_stop" valueReference="28" description="Hunt-Crossley damping of an end stop: torque b_stop |penetration| omega_o" causality="parameter" variability="fixed" initial="exact">
      <Real unit="N m s/rad^2" min="0.0" max="1000000000.0" start="500.0"/>
    </ScalarVariable>
    <ScalarVariable name="tau_brake" valueReference="29" description="holding torque of the spring-applied, power-off brake on motor 01 (input brake = 1)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="N m" min="0.0" max="100.0" start="0.318"/>
    </ScalarVariable>
    <ScalarVariable name="k_brake" valueReference="30" description="torsional stiffness of the engaged brake (armature hub, motor shaft) seen by motor 01" causality="parameter" variability="fixed" initial="exact">
      <Real unit="N m/rad" min="0.0" max="10000000.0" start="100.0"/>
    </ScalarVariable>
    <ScalarVariable name="c_brake" valueReference="31" description="damping of the engaged brake's torsional mode" causality="parameter" variability="fixed" initial="exact">
      <Real unit="N m s/rad" min="0.0" max="100.0" start="0.05"/>
    </ScalarVariable>
    <ScalarVariable name="h_int" valueReference="32" description="internal fixed integration sub-step (rounded to divide the step)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="s" min="0.0" max="0.01" start="0.0005"/>
    </ScalarVariable>
    <ScalarVariable name="theta_o_start" valueReference="33" description="initial output-link angle, at static equilibrium" causality="parameter" variability="fixed" initial="exact">
      <Real unit="rad" start="0.0"/>
    </ScalarVariable>
    <ScalarVariable name="sample_period" valueReference="34" description="sensor sampling period of the Model Exchange interface (time events); Co-Simulation samples at every communication point" causality="parameter" variability="fixed" initial="exact">
      <Real unit="s" min="1e-06" max="1.0" start="0.001"/>
    </ScalarVariable>
    <ScalarVariable name="tau_m" valueReference="35" description="motor-01 torque command" causality="input" variability="continuous">
      <Real unit="N m" start="0.0"/>
    </ScalarVariable>
    <ScalarVariable name="tau_h" valueReference="36" description="human torque on the output link" causality="input" variability="continuous">
      <Real unit="N m" start="0.0"/>
    </ScalarVariable>
    <ScalarVariable name="tau_ext" valueReference="37" description="unexpected external torque on the output link" causality="input" variability="continuous">
      <Real unit="N m" start="0.0"/>
    </ScalarVariable>
    <ScalarVariable name="brake" valueReference="38" description="holding brake on motor 01: 0 released, 1 engaged (spring-applied, power-off)" causality="input" variability="discrete">
      <Integer min="0" max="1" start="0"/>
    </ScalarVariable>
    <ScalarVariable name="fault_motor_encoder" valueReference="39" description="fault mode of motor_encoder: 0 healthy; 1 unplugged: no more A/B edges reach the counter, theta_m stays at its last count; 2 decoder reset (power loss): theta_m reads 0 rad from then on" causality="input" variability="discrete">
      <Integer min="0" max="2" start="0"/>
    </ScalarVariable>
    <ScalarVariable name="fault_link_encoder" valueReference="40" description="fault mode of link_encoder: 0 healthy; 1 unplugged: theta_o stays at its last count; 2 decoder reset (power loss): theta_o reads 0 rad from then on" causality="input" variability="discrete">
      <Integer min="0" max="2" start="0"/>
    </ScalarVariable>
    <ScalarVariable name="fault_potentiometer" valueReference="41" description="fault mode of potentiometer: 0 healthy; 1 wiper open: the ADC reads its lower rail, x = -pot_range; 2 seized: x stays at its last reading" causality="input" variability="discrete">
      <Integer min="0" max="2" start="0"/>
    </ScalarVariable>
    <ScalarVariable name="fault_timing_belt" valueReference="42" description="fault mode of timing_belt: 0 healthy; 1 timing belt 02 broken: no force between moving plant and output link; the link swings freely under gravity, the spring relaxes (x -&gt; 0 with time constant b/k), motor and nut run on unloaded; 2 timing belt 01 (motor to screw) broken: motor 01 spins free of the screw; the screw side (screw, nut, moving plant: about 3 % of J_m, kept in J_m) is massless and back-drivable, so the spring sheds its force as with belt 02 and the link swings freely; the motor encoder reads the free motor" causality="input" variability="discrete">
      <Integer min="0" max="2" start="0"/>
    </ScalarVariable>
    <ScalarVariable name="fault_cable" valueReference="43" description="fault mode of cable: 0 healthy; 1 motor power cable broken: the motor produces no torque whatever the command; the sensors keep reading the (now unpowered) mechanism" causality="input" variability="discrete">
      <Integer min="0" max="1" start="0"/>
    </ScalarVariable>
    <ScalarVariable name="theta_m" valueReference="44" description="motor-01 encoder reading" causality="output" variability="discrete" initial="calculated">
      <Real unit="rad"/>
    </ScalarVariable>
    <ScalarVariable name="theta_o" valueReference="45" description="output-link encoder reading" causality="output" variability="discrete" initial="calculated">
      <Real unit="rad"/>
    </ScalarVariable>
    <ScalarVariable name="x" valueReference="46" description="potentiometer reading of the spring compression" causality="output" variability="discrete" initial="calculated">
      <Real unit="m"/>
    </ScalarVariable>
    <ScalarVariable name="theta_m_true" valueReference="47" description="true motor angle" causality="output" variability="continuous" initial="calculated">
      <Real unit="rad"/>
    </ScalarVariable>
    <ScalarVariable name="omega_m_true" valueReference="48" description="true motor speed" causality="output" variability="continuous" initial="calculated">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <ScalarVariable name="theta_o_true" valueReference="49" description="true output-link angle" causality="output" variability="continuous" initial="calculated">
      <Real unit="rad"/>
    </ScalarVariable>
    <ScalarVariable name="omega_o_true" valueReference="50" description="true output-link speed" causality="output" variability="continuous" initial="calculated">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <ScalarVariable name="x_true" valueReference="51" description="true spring compression x = beta theta_m - alpha theta_o" causality="output" variability="continuous" initial="calculated">
      <Real unit="m"/>
    </ScalarVariable>
    <ScalarVariable name="delta_true" valueReference="52" description="true belt-02 contact stretch (backlash variant)" causality="local" variability="continuous" initial="calculated">
      <Real unit="m"/>
    </ScalarVariable>
    <ScalarVariable name="F_true" valueReference="53" description="true spring force k x + k3 x^3 + b dx/dt" causality="output" variability="continuous" initial="calculated">
      <Real unit="N"/>
    </ScalarVariable>
    <ScalarVariable name="tau_act_true" valueReference="54" description="torque actually applied by motor 01 (after cable and saturation)" causality="output" variability="continuous" initial="calculated">
      <Real unit="N m"/>
    </ScalarVariable>
    <ScalarVariable name="energy_true" valueReference="55" description="stored energy: kinetic + spring + gravity" causality="output" variability="continuous" initial="calculated">
      <Real unit="J"/>
    </ScalarVariable>
    <ScalarVariable name="der(theta_m_true)" valueReference="56" description="time derivative of theta_m_true" causality="local" variability="continuous" initial="calculated">
      <Real unit="rad/s" derivative="48"/>
    </ScalarVariable>
    <ScalarVariable name="der(omega_m_true)" valueReference="57" description="time derivative of omega_m_true" causality="local" variability="continuous" initial="calculated">
      <Real unit="rad/s/s" derivative="49"/>
    </ScalarVariable>
    <ScalarVariable name="der(theta_o_true)" valueReference="58" description="time derivative of theta_o_true" causality="local" variability="continuous" initial="calculated">
      <Real unit="rad/s" derivative="50"/>
    </ScalarVariable>
    <ScalarVariable name="der(omega_o_true)" valueReference="59" description="time derivative of omega_o_true" causality="local" variability="continuous" initial="calculated">
      <Real unit="rad/s/s" derivative="51"/>
    </ScalarVariable>
    <ScalarVariable name="der(x_true)" valueReference="60" description="time derivative of x_true" causality="local" variability="continuous" initial="calculated">
      <Real unit="m/s" derivative="52"/>
    </ScalarVariable>
    <ScalarVariable name="der(delta_true)" valueReference="61" description="time derivative of delta_true" causality="local" variability="continuous" initial="calculated">
      <Real unit="m/s" derivative="53"/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="45" dependencies="48"/>
      <Unknown index="46" dependencies="50"/>
      <Unknown index="47" dependencies="52"/>
      <Unknown index="48" dependencies="48"/>
      <Unknown index="49" dependencies="49"/>
      <Unknown index="50" dependencies="50"/>
      <Unknown index="51" dependencies="51"/>
      <Unknown index="52" dependencies="52"/>
      <Unknown index="54" dependencies="48 49 50 51 52 53"/>
      <Unknown index="55" dependencies="36 44"/>
      <Unknown index="56" dependencies="48 49 50 51 52 53"/>
    </Outputs>
    <Derivatives>
      <Unknown index="57"/>
      <Unknown index="58"/>
      <Unknown index="59"/>
      <Unknown index="60"/>
      <Unknown index="61"/>
      <Unknown index="62"/>
    </Derivatives>
    <InitialUnknowns>
      <Unknown index="45"/>
      <Unknown index="46"/>
      <Unknown index="47"/>
      <Unknown index="48"/>
      <Unknown index="49"/>
      <Unknown index="50"/>
      <Unknown index="51"/>
      <Unknown index="52"/>
      <Unknown index="53"/>
      <Unknown index="54"/>
      <Unknown index="55"/>
      <Unknown index="56"/>
      <Unknown index="57"/>
      <Unknown index="58"/>
      <Unknown index="59"/>
      <Unknown index="60"/>
      <Unknown index="61"/>
      <Unknown index="62"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
