<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="RFDI_Supervisor_C" guid="{2451cd58-2ccd-9c26-1a5e-a97263f560bd}" generationTool="apvsea-rfdi codegen/supervisor_c.py" variableNamingConvention="structured" description="RFDI + FTC supervisor of the APVSEA (Cheng &amp; Huang): bond-graph residuals, adaptive thresholds, doubt index / CUSUM, fault isolation, nominal / zero-gravity / stop control. SI units. Compiled C, no Python." author="apvsea-rfdi">
  <CoSimulation needsExecutionTool="false" canHandleVariableCommunicationStepSize="true" canInterpolateInputs="false" canBeInstantiatedOnlyOncePerProcess="false" canGetAndSetFMUstate="false" canSerializeFMUstate="false" modelIdentifier="RFDI_Supervisor_C" canNotUseMemoryManagementFunctions="true">
    <SourceFiles>
      <File name="rfdi_sup_fmi2.c" />
    </SourceFiles>
  </CoSimulation>
  <LogCategories>
    <Category name="logStatusWarning" description="Log messages with fmi2Warning status." />
    <Category name="logStatusDiscard" description="Log messages with fmi2Discard status." />
    <Category name="logStatusError" description="Log messages with fmi2Error status." />
    <Category name="logStatusFatal" description="Log messages with fmi2Fatal status." />
    <Category name="logAll" description="Log all messages." />
  </LogCategories>
  <DefaultExperiment startTime="0.0" stopTime="6.0" stepSize="0.001" />
  <ModelVariables>
    <ScalarVariable name="J_m" valueReference="0" description="motor-01 side inertia: rotor, pulleys of timing belt 01, ball screw [kg m^2]" causality="parameter" variability="fixed">
      <Real start="4e-05" />
    </ScalarVariable>
    <ScalarVariable name="b_m" valueReference="1" description="motor-side viscous friction (bearings, screw) [N m s/rad]" causality="parameter" variability="fixed">
      <Real start="0.0001" />
    </ScalarVariable>
    <ScalarVariable name="beta" valueReference="2" description="timing belt 01 + ball screw: nut travel per motor radian (lead 4 mm, belt 01 1:1) [m/rad]" causality="parameter" variability="fixed">
      <Real start="0.0006366197723675814" />
    </ScalarVariable>
    <ScalarVariable name="alpha" valueReference="3" description="timing belt 02: belt travel per output-link radian (link pulley radius 30 mm) [m/rad]" causality="parameter" variability="fixed">
      <Real start="0.03" />
    </ScalarVariable>
    <ScalarVariable name="k" valueReference="4" description="linear stiffness of the series spring [N/m]" causality="parameter" variability="fixed">
      <Real start="25000" />
    </ScalarVariable>
    <ScalarVariable name="b" valueReference="5" description="viscous damping parallel to the spring [N s/m]" causality="parameter" variability="fixed">
      <Real start="100" />
    </ScalarVariable>
    <ScalarVariable name="I_o" valueReference="6" description="output-link inertia about its joint, including the reflected moving plant (alpha^2 m_p) [kg m^2]" causality="parameter" variability="fixed">
      <Real start="0.025" />
    </ScalarVariable>
    <ScalarVariable name="b_o" valueReference="7" description="viscous friction of the output-link joint [N m s/rad]" causality="parameter" variability="fixed">
      <Real start="0.02" />
    </ScalarVariable>
    <ScalarVariable name="W" valueReference="8" description="weight of the output link and its load [N]" causality="parameter" variability="fixed">
      <Real start="14.7" />
    </ScalarVariable>
    <ScalarVariable name="l_c" valueReference="9" description="distance from the joint to the centroid of link and load [m]" causality="parameter" variability="fixed">
      <Real start="0.15" />
    </ScalarVariable>
    <ScalarVariable name="enc_m_cpr" valueReference="10" description="motor-01 encoder counts per revolution (2000 lines, x4) [1/rev]" causality="parameter" variability="fixed">
      <Integer start="8000" />
    </ScalarVariable>
    <ScalarVariable name="enc_o_cpr" valueReference="11" description="output-link encoder counts per revolution (4096 lines, x4) [1/rev]" causality="parameter" variability="fixed">
      <Integer start="16384" />
    </ScalarVariable>
    <ScalarVariable name="pot_range" valueReference="12" description="potentiometer measuring range, +- this deflection [m]" causality="parameter" variability="fixed">
      <Real start="0.01" />
    </ScalarVariable>
    <ScalarVariable name="pot_bits" valueReference="13" description="ADC resolution of the potentiometer channel [1]" causality="parameter" variability="fixed">
      <Integer start="12" />
    </ScalarVariable>
    <ScalarVariable name="pot_noise" valueReference="14" description="standard deviation of the potentiometer's white noise [m]" causality="parameter" variability="fixed">
      <Real start="2e-06" />
    </ScalarVariable>
    <ScalarVariable name="pot_spike_rate" valueReference="15" description="mean rate of single-sample spikes on the potentiometer reading (0 = off) [1/s]" causality="parameter" variability="fixed">
      <Real start="0" />
    </ScalarVariable>
    <ScalarVariable name="pot_spike_amp" valueReference="16" description="size of a potentiometer spike, added with random sign [m]" causality="parameter" variability="fixed">
      <Real start="0" />
    </ScalarVariable>
    <ScalarVariable name="policy" valueReference="17" description="decision policy: 0 constant, 1 adaptive, 2 adaptive + doubt index, 3 adaptive + CUSUM [1]" causality="parameter" variability="fixed">
      <Integer start="3" />
    </ScalarVariable>
    <ScalarVariable name="delta_J_m" valueReference="18" description="relative uncertainty of J_m [1]" causality="parameter" variability="fixed">
      <Real start="0.2" />
    </ScalarVariable>
    <ScalarVariable name="delta_b_m" valueReference="19" description="relative uncertainty of b_m [1]" causality="parameter" variability="fixed">
      <Real start="0.5" />
    </ScalarVariable>
    <ScalarVariable name="delta_beta" valueReference="20" description="relative uncertainty of beta [1]" causality="parameter" variability="fixed">
      <Real start="0.001" />
    </ScalarVariable>
    <ScalarVariable name="delta_alpha" valueReference="21" description="relative uncertainty of alpha [1]" causality="parameter" variability="fixed">
      <Real start="0.002" />
    </ScalarVariable>
    <ScalarVariable name="delta_k" valueReference="22" description="relative uncertainty of k [1]" causality="parameter" variability="fixed">
      <Real start="0.05" />
    </ScalarVariable>
    <ScalarVariable name="delta_b" valueReference="23" description="relative uncertainty of b [1]" causality="parameter" variability="fixed">
      <Real start="0.3" />
    </ScalarVariable>
    <ScalarVariable name="delta_I_o" valueReference="24" description="relative uncertainty of I_o [1]" causality="parameter" variability="fixed">
      <Real start="0.1" />
    </ScalarVariable>
    <ScalarVariable name="delta_b_o" valueReference="25" description="relative uncertainty of b_o [1]" causality="parameter" variability="fixed">
      <Real start="0.5" />
    </ScalarVariable>
    <ScalarVariable name="delta_W" valueReference="26" description="relative uncertainty of W [1]" causality="parameter" variability="fixed">
      <Real start="0.02" />
    </ScalarVariable>
    <ScalarVariable name="delta_l_c" valueReference="27" description="relative uncertainty of l_c [1]" causality="parameter" variability="fixed">
      <Real start="0.02" />
    </ScalarVariable>
    <ScalarVariable name="delta_g_tau" valueReference="28" description="relative uncertainty of the motor torque gain (Kt, driver) [1]" causality="parameter" variability="fixed">
      <Real start="0.05" />
    </ScalarVariable>
    <ScalarVariable name="tau_h_max" valueReference="29" description="bound on the human interaction torque on the link (ARR1) [N m]" causality="parameter" variability="fixed">
      <Real start="0.3" />
    </ScalarVariable>
    <ScalarVariable name="tau_f_max" valueReference="30" description="bound on the link joint's friction that the model lacks (Coulomb: bearings, seals), added to ARR1's band like tau_h_max [N m]" causality="parameter" variability="fixed">
      <Real start="0" />
    </ScalarVariable>
    <ScalarVariable name="x_max" valueReference="31" description="largest spring compression in fault-free use (ARR3 band x_max/beta) [m]" causality="parameter" variability="fixed">
      <Real start="0.004" />
    </ScalarVariable>
    <ScalarVariable name="noise_sigmas" valueReference="32" description="potentiometer noise bound in standard deviations [1]" causality="parameter" variability="fixed">
      <Real start="5" />
    </ScalarVariable>
    <ScalarVariable name="thr_const1" valueReference="33" description="constant threshold of ARR1 (policy 0) [N m]" causality="parameter" variability="fixed">
      <Real start="0.45" />
    </ScalarVariable>
    <ScalarVariable name="thr_const2" valueReference="34" description="constant threshold of ARR2 (policy 0) [N]" causality="parameter" variability="fixed">
      <Real start="1.7" />
    </ScalarVariable>
    <ScalarVariable name="thr_const3" valueReference="35" description="constant threshold of ARR3 (policy 0) [rad]" causality="parameter" variability="fixed">
      <Real start="6.4" />
    </ScalarVariable>
    <ScalarVariable name="thr_const4" valueReference="36" description="constant threshold of ARR4 (policy 0) [N m]" causality="parameter" variability="fixed">
      <Real start="0.0075" />
    </ScalarVariable>
    <ScalarVariable name="doubt_limit" valueReference="37" description="doubt index alarm limit (policy 2): D &gt;= limit, samples [1]" causality="parameter" variability="fixed">
      <Real start="100" />
    </ScalarVariable>
    <ScalarVariable name="cusum_drift" valueReference="38" description="CUSUM drift nu on |r|/a (policy 3) [1]" causality="parameter" variability="fixed">
      <Real start="1" />
    </ScalarVariable>
    <ScalarVariable name="cusum_h" valueReference="39" description="CUSUM alarm level h on sum(|r|/a - nu) (policy 3) [1]" causality="parameter" variability="fixed">
      <Real start="4" />
    </ScalarVariable>
    <ScalarVariable name="cusum_cap" valueReference="40" description="largest |r|/a one sample adds to the CUSUM (policy 3; 0 = no cap): with nu + h/2 no single outlying sample can alarm [1]" causality="parameter" variability="fixed">
      <Real start="3" />
    </ScalarVariable>
    <ScalarVariable name="isolation_window" valueReference="41" description="least time after the first alarm before a single consistent candidate is isolated (its fault model tested on the samples since the onset) [s]" causality="parameter" variability="fixed">
      <Real start="0.01" />
    </ScalarVariable>
    <ScalarVariable name="isolation_wait" valueReference="42" description="longest wait for the fault models to separate the candidates; then the best one, an emergency-stop candidate first (safe side) [s]" causality="parameter" variability="fixed">
      <Real start="0.15" />
    </ScalarVariable>
    <ScalarVariable name="frozen_samples" valueReference="43" description="a potentiometer reading unchanged for this many samples is not a healthy noisy one (rules out the timing belt) [1]" causality="parameter" variability="fixed">
      <Integer start="25" />
    </ScalarVariable>
    <ScalarVariable name="fdi_cutoff" valueReference="44" description="cut-off of the residuals' filter H(s) = (wc/(s+wc))^3 [rad/s]" causality="parameter" variability="fixed">
      <Real start="62.83185307179586" />
    </ScalarVariable>
    <ScalarVariable name="ctrl_cutoff" valueReference="45" description="cut-off of the controllers' velocity filter (wc/(s+wc))^2 [rad/s]" causality="parameter" variability="fixed">
      <Real start="502.6548245743669" />
    </ScalarVariable>
    <ScalarVariable name="control_period" valueReference="46" description="sampling period the supervisor is made for: its filters, thresholds and gains; the FMU refuses another communication step [s]" causality="parameter" variability="fixed">
      <Real start="0.001" />
    </ScalarVariable>
    <ScalarVariable name="monitor_only" valueReference="47" description="1: the host's own controller drives the plant; ARR4 uses the input tau_applied, outputs tau_m and mode are the supervisor's recommendation [1]" causality="parameter" variability="fixed">
      <Integer start="0" />
    </ScalarVariable>
    <ScalarVariable name="torque_delay" valueReference="48" description="samples between a torque command and its application (0: Gauss-Seidel / in-process, 1: Jacobi master) [1]" causality="parameter" variability="fixed">
      <Integer start="0" />
    </ScalarVariable>
    <ScalarVariable name="tau_limit" valueReference="49" description="motor torque command limit |tau_m| &lt;= tau_limit [N m]" causality="parameter" variability="fixed">
      <Real start="0.5" />
    </ScalarVariable>
    <ScalarVariable name="kp_link" valueReference="50" description="nominal controller: link position gain [N m/rad]" causality="parameter" variability="fixed">
      <Real start="6" />
    </ScalarVariable>
    <ScalarVariable name="kd_link" valueReference="51" description="nominal controller: link velocity gain [N m s/rad]" causality="parameter" variability="fixed">
      <Real start="0.5" />
    </ScalarVariable>
    <ScalarVariable name="kp_x" valueReference="52" description="spring-compression PID: proportional gain (nominal and ZGC) [N m/m]" causality="parameter" variability="fixed">
      <Real start="400" />
    </ScalarVariable>
    <ScalarVariable name="ki_x" valueReference="53" description="spring-compression PID: integral gain [N m/(m s)]" causality="parameter" variability="fixed">
      <Real start="4000" />
    </ScalarVariable>
    <ScalarVariable name="kd_x" valueReference="54" description="spring-compression PID: derivative gain (on the measured rate) [N m s/m]" causality="parameter" variability="fixed">
      <Real start="6" />
    </ScalarVariable>
    <ScalarVariable name="zgc_damping" valueReference="55" description="virtual damping of zero-gravity control (0 = the paper's pure gravity compensation) [N m s/rad]" causality="parameter" variability="fixed">
      <Real start="0.1" />
    </ScalarVariable>
    <ScalarVariable name="omega_safe" valueReference="56" description="speed bound of the link under ZGC and with the motor off: beyond SPEED_ONSET omega_safe a speed-limiting damping opposes the motion (zgc_speed_gain) [rad/s]" causality="parameter" variability="fixed">
      <Real start="2" />
    </ScalarVariable>
    <ScalarVariable name="omega_stop" valueReference="57" description="link speed beyond which ZGC (or the motor off) ends in the emergency stop with the brake engaged [rad/s]" causality="parameter" variability="fixed">
      <Real start="3" />
    </ScalarVariable>
    <ScalarVariable name="zgc_speed_gain" valueReference="58" description="speed-limiting damping of ZGC on the link speed beyond SPEED_ONSET omega_safe [N m s/rad]" causality="parameter" variability="fixed">
      <Real start="2" />
    </ScalarVariable>
    <ScalarVariable name="overspeed_time" valueReference="59" description="how long the link may stay beyond omega_stop (the limiter braking it) before the emergency stop [s]" causality="parameter" variability="fixed">
      <Real start="0.05" />
    </ScalarVariable>
    <ScalarVariable name="ref_internal" valueReference="60" description="1: follow the internal sine reference, ignore input theta_ref [1]" causality="parameter" variability="fixed">
      <Integer start="0" />
    </ScalarVariable>
    <ScalarVariable name="ref_amplitude" valueReference="61" description="internal sine reference: amplitude [rad]" causality="parameter" variability="fixed">
      <Real start="0.5" />
    </ScalarVariable>
    <ScalarVariable name="ref_frequency" valueReference="62" description="internal sine reference: frequency [Hz]" causality="parameter" variability="fixed">
      <Real start="0.5" />
    </ScalarVariable>
    <ScalarVariable name="ref_ramp" valueReference="63" description="internal sine reference: soft-start time (0 = plain sine) [s]" causality="parameter" variability="fixed">
      <Real start="0.5" />
    </ScalarVariable>
    <ScalarVariable name="theta_m" valueReference="64" description="motor-01 encoder reading [rad]" causality="input" variability="continuous">
      <Real start="0" />
    </ScalarVariable>
    <ScalarVariable name="theta_o" valueReference="65" description="output-link encoder reading [rad]" causality="input" variability="continuous">
      <Real start="0" />
    </ScalarVariable>
    <ScalarVariable name="x" valueReference="66" description="potentiometer reading of the spring compression [m]" causality="input" variability="continuous">
      <Real start="0" />
    </ScalarVariable>
    <ScalarVariable name="theta_ref" valueReference="67" description="output-link reference angle [rad] (ignored when ref_internal = 1)" causality="input" variability="continuous">
      <Real start="0" />
    </ScalarVariable>
    <ScalarVariable name="tau_applied" valueReference="68" description="motor torque the host's controller commands over the coming step [N m] (used by ARR4 when monitor_only = 1)" causality="input" variability="continuous">
      <Real start="0" />
    </ScalarVariable>
    <ScalarVariable name="command" valueReference="69" description="operator command: 0 run the task, 1 motor off and brake released (the user moves the link), 2 hand guiding under ZGC" causality="input" variability="discrete">
      <Integer start="0" />
    </ScalarVariable>
    <ScalarVariable name="tau_m" valueReference="70" description="motor-01 torque command [N m]" causality="output" variability="continuous" initial="exact">
      <Real start="0" />
    </ScalarVariable>
    <ScalarVariable name="theta_ref_used" valueReference="71" description="reference the link controller follows (the input or the internal sine) [rad]" causality="output" variability="continuous" initial="exact">
      <Real start="0" />
    </ScalarVariable>
    <ScalarVariable name="mode" valueReference="72" description="supervisor mode: 0 normal, 1 zgc, 2 estop" causality="output" variability="discrete" initial="exact">
      <Integer start="0" />
    </ScalarVariable>
    <ScalarVariable name="isolated" valueReference="73" description="isolated component: 0 none, 1 motor_encoder, 2 link_encoder, 3 potentiometer, 4 timing_belt, 5 cable, 6 external_force, -1 unmatched pattern" causality="output" variability="discrete" initial="exact">
      <Integer start="0" />
    </ScalarVariable>
    <ScalarVariable name="candidates" valueReference="74" description="components still consistent with the evidence, bitmask: bit i-1 set = component i of 'isolated' (1 motor_encoder ... 6 external_force); 0 before an alarm" causality="output" variability="discrete" initial="exact">
      <Integer start="0" />
    </ScalarVariable>
    <ScalarVariable name="brake" valueReference="75" description="holding brake command to the plant: 1 engaged (emergency stop), 0 released" causality="output" variability="discrete" initial="exact">
      <Integer start="0" />
    </ScalarVariable>
    <ScalarVariable name="r1" valueReference="76" description="residual of ARR1 [N m]" causality="output" variability="continuous" initial="exact">
      <Real start="0" />
    </ScalarVariable>
    <ScalarVariable name="thr1" valueReference="77" description="threshold of ARR1 (active policy) [N m]" causality="output" variability="continuous" initial="exact">
      <Real start="0.3214359418821327" />
    </ScalarVariable>
    <ScalarVariable name="alarm1" valueReference="78" description="alarm of ARR1 (0/1)" causality="output" variability="discrete" initial="exact">
      <Integer start="0" />
    </ScalarVariable>
    <ScalarVariable name="doubt1" valueReference="79" description="doubt index of ARR1 (eq. 18) [samples]" causality="output" variability="discrete" initial="exact">
      <Real start="0" />
    </ScalarVariable>
    <ScalarVariable name="cusum1" valueReference="80" description="CUSUM statistic of ARR1 on |r|/a [1]" causality="output" variability="discrete" initial="exact">
      <Real start="0" />
    </ScalarVariable>
    <ScalarVariable name="r2" valueReference="81" description="residual of ARR2 [N]" causality="output" variability="continuous" initial="exact">
      <Real start="0" />
    </ScalarVariable>
    <ScalarVariable name="thr2" valueReference="82" description="threshold of ARR2 (active policy) [N]" causality="output" variability="continuous" initial="exact">
      <Real start="0.4610958551142789" />
    </ScalarVariable>
    <ScalarVariable name="alarm2" valueReference="83" description="alarm of ARR2 (0/1)" causality="output" variability="discrete" initial="exact">
      <Integer start="0" />
    </ScalarVariable>
    <ScalarVariable name="doubt2" valueReference="84" description="doubt index of ARR2 (eq. 18) [samples]" causality="output" variability="discrete" initial="exact">
      <Real start="0" />
    </ScalarVariable>
    <ScalarVariable name="cusum2" valueReference="85" description="CUSUM statistic of ARR2 on |r|/a [1]" causality="output" variability="discrete" initial="exact">
      <Real start="0" />
    </ScalarVariable>
    <ScalarVariable name="r3" valueReference="86" description="residual of ARR3 [rad]" causality="output" variability="continuous" initial="exact">
      <Real start="0" />
    </ScalarVariable>
    <ScalarVariable name="thr3" valueReference="87" description="threshold of ARR3 (active policy) [rad]" causality="output" variability="continuous" initial="exact">
      <Real start="6.292613898962478" />
    </ScalarVariable>
    <ScalarVariable name="alarm3" valueReference="88" description="alarm of ARR3 (0/1)" causality="output" variability="discrete" initial="exact">
      <Integer start="0" />
    </ScalarVariable>
    <ScalarVariable name="doubt3" valueReference="89" description="doubt index of ARR3 (eq. 18) [samples]" causality="output" variability="discrete" initial="exact">
      <Real start="0" />
    </ScalarVariable>
    <ScalarVariable name="cusum3" valueReference="90" description="CUSUM statistic of ARR3 on |r|/a [1]" causality="output" variability="discrete" initial="exact">
      <Real start="0" />
    </ScalarVariable>
    <ScalarVariable name="r4" valueReference="91" description="residual of ARR4 [N m]" causality="output" variability="continuous" initial="exact">
      <Real start="0" />
    </ScalarVariable>
    <ScalarVariable name="thr4" valueReference="92" description="threshold of ARR4 (active policy) [N m]" causality="output" variability="continuous" initial="exact">
      <Real start="0.0002359893628591312" />
    </ScalarVariable>
    <ScalarVariable name="alarm4" valueReference="93" description="alarm of ARR4 (0/1)" causality="output" variability="discrete" initial="exact">
      <Integer start="0" />
    </ScalarVariable>
    <ScalarVariable name="doubt4" valueReference="94" description="doubt index of ARR4 (eq. 18) [samples]" causality="output" variability="discrete" initial="exact">
      <Real start="0" />
    </ScalarVariable>
    <ScalarVariable name="cusum4" valueReference="95" description="CUSUM statistic of ARR4 on |r|/a [1]" causality="output" variability="discrete" initial="exact">
      <Real start="0" />
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="71" />
      <Unknown index="72" />
      <Unknown index="73" />
      <Unknown index="74" />
      <Unknown index="75" />
      <Unknown index="76" />
      <Unknown index="77" />
      <Unknown index="78" />
      <Unknown index="79" />
      <Unknown index="80" />
      <Unknown index="81" />
      <Unknown index="82" />
      <Unknown index="83" />
      <Unknown index="84" />
      <Unknown index="85" />
      <Unknown index="86" />
      <Unknown index="87" />
      <Unknown index="88" />
      <Unknown index="89" />
      <Unknown index="90" />
      <Unknown index="91" />
      <Unknown index="92" />
      <Unknown index="93" />
      <Unknown index="94" />
      <Unknown index="95" />
      <Unknown index="96" />
    </Outputs>
  </ModelStructure>
</fmiModelDescription>
