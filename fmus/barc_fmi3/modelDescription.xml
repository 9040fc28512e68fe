<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="BARC_FMI3" instantiationToken="{0a30563a-bbba-4007-9ae6-6d8f85ec59cc}"
  description="BARC 1/10 race car as an FMI 3.0 FMU: the model of fmus/barc (sources/barc.c is that file) behind the FMI 3.0 front end; fixed-step RK4 (co-simulation) or the host's integrator (model exchange)"
  author="testbench" version="1.0" license="MIT" generationTool="hand-written C (testbench)"
  variableNamingConvention="flat">

  <ModelExchange modelIdentifier="BARC_FMI3" needsCompletedIntegratorStep="false" canGetAndSetFMUState="true"
    canSerializeFMUState="true" providesDirectionalDerivatives="false" providesAdjointDerivatives="false"/>

  <CoSimulation modelIdentifier="BARC_FMI3" canHandleVariableCommunicationStepSize="true"
    canGetAndSetFMUState="true" canSerializeFMUState="true" hasEventMode="false" providesIntermediateUpdate="false"
    canReturnEarlyAfterIntermediateUpdate="false" maxOutputDerivativeOrder="0"
    providesDirectionalDerivatives="false" providesAdjointDerivatives="false"/>

  <UnitDefinitions>
    <Unit name="rad"><BaseUnit rad="1"/></Unit>
    <Unit name="rad/s"><BaseUnit s="-1" rad="1"/></Unit>
    <Unit name="rad/s2"><BaseUnit s="-2" rad="1"/></Unit>
    <Unit name="m"><BaseUnit m="1"/></Unit>
    <Unit name="m/s"><BaseUnit m="1" s="-1"/></Unit>
    <Unit name="m/s2"><BaseUnit m="1" s="-2"/></Unit>
    <Unit name="kg"><BaseUnit kg="1"/></Unit>
    <Unit name="kg.m2"><BaseUnit kg="1" m="2"/></Unit>
    <Unit name="N"><BaseUnit kg="1" m="1" s="-2"/></Unit>
    <Unit name="s"><BaseUnit s="1"/></Unit>
  </UnitDefinitions>

  <LogCategories>
    <Category name="logEvents" description="Initialization and reset (debug, off unless enabled)"/>
    <Category name="logStatusError" description="Errors: safe region left, bad values, calls in the wrong state (always logged)"/>
  </LogCategories>

  <DefaultExperiment startTime="0" stopTime="10" stepSize="0.03333333333333333"/>

  <ModelVariables>
    <Float64 name="time" valueReference="31" causality="independent" variability="continuous" unit="s" description="Simulation time"/>
    <Float64 name="delta" valueReference="0" causality="input" variability="continuous" start="0" unit="rad" description="Steering angle (front wheels)"/>
    <Float64 name="a" valueReference="1" causality="input" variability="continuous" start="0" unit="m/s2" description="Longitudinal acceleration command"/>
    <Float64 name="vx" valueReference="2" causality="output" variability="continuous" initial="calculated" unit="m/s" description="Longitudinal velocity (body frame)"/>
    <Float64 name="vy" valueReference="3" causality="output" variability="continuous" initial="calculated" unit="m/s" description="Lateral velocity (body frame)"/>
    <Float64 name="omega" valueReference="4" causality="output" variability="continuous" initial="calculated" unit="rad/s" description="Yaw rate"/>
    <Float64 name="X" valueReference="5" causality="output" variability="continuous" initial="calculated" unit="m" description="Position X (world frame)"/>
    <Float64 name="Y" valueReference="6" causality="output" variability="continuous" initial="calculated" unit="m" description="Position Y (world frame)"/>
    <Float64 name="psi" valueReference="7" causality="output" variability="continuous" initial="calculated" unit="rad" description="Heading (world frame)"/>
    <Float64 name="m" valueReference="8" causality="parameter" variability="tunable" start="1.98" min="0" unit="kg" description="Vehicle mass"/>
    <Float64 name="I" valueReference="9" causality="parameter" variability="tunable" start="0.03" min="0" unit="kg.m2" description="Yaw moment of inertia"/>
    <Float64 name="lf" valueReference="10" causality="parameter" variability="tunable" start="0.125" min="0" unit="m" description="Distance centre of gravity - front axle"/>
    <Float64 name="lr" valueReference="11" causality="parameter" variability="tunable" start="0.125" min="0" unit="m" description="Distance centre of gravity - rear axle"/>
    <Float64 name="b" valueReference="12" causality="parameter" variability="tunable" start="6.0" min="0" description="Tyre stiffness factor B"/>
    <Float64 name="c" valueReference="13" causality="parameter" variability="tunable" start="1.6" min="0" description="Tyre shape factor C"/>
    <Float64 name="d" valueReference="14" causality="parameter" variability="tunable" start="7.76" min="0" unit="N" description="Tyre peak lateral force D (per axle)"/>
    <Float64 name="mu" valueReference="15" causality="parameter" variability="tunable" start="0.1" min="0" description="Rolling resistance coefficient (a deceleration mu*g, not tyre-road friction)"/>
    <Float64 name="g" valueReference="16" causality="parameter" variability="tunable" start="9.81" min="0" unit="m/s2" description="Gravitational acceleration"/>
    <Float64 name="max_internal_step" valueReference="17" causality="parameter" variability="tunable" start="0.001" min="0" unit="s" description="Largest RK4 sub-step inside one communication step"/>
    <Float64 name="vx_low" valueReference="18" causality="parameter" variability="tunable" start="0.05" min="0" unit="m/s" description="Low-speed threshold: below it the slip angles are evaluated at this speed (kinematic limit at standstill)"/>
    <Float64 name="vx0" valueReference="19" causality="parameter" variability="fixed" start="1.0" min="0" unit="m/s" description="Initial longitudinal velocity (&gt;= 0: the car drives forward only)"/>
    <Float64 name="vy0" valueReference="20" causality="parameter" variability="fixed" start="0.0" unit="m/s" description="Initial lateral velocity"/>
    <Float64 name="omega0" valueReference="21" causality="parameter" variability="fixed" start="0.0" unit="rad/s" description="Initial yaw rate"/>
    <Float64 name="X0" valueReference="22" causality="parameter" variability="fixed" start="0.0" unit="m" description="Initial position X"/>
    <Float64 name="Y0" valueReference="23" causality="parameter" variability="fixed" start="0.0" unit="m" description="Initial position Y"/>
    <Float64 name="psi0" valueReference="24" causality="parameter" variability="fixed" start="0.0" unit="rad" description="Initial heading"/>
    <Float64 name="der(vx)" valueReference="25" causality="local" variability="continuous" initial="calculated" unit="m/s2" derivative="2" description="Time derivative of vx (model exchange)"/>
    <Float64 name="der(vy)" valueReference="26" causality="local" variability="continuous" initial="calculated" unit="m/s2" derivative="3" description="Time derivative of vy (model exchange)"/>
    <Float64 name="der(omega)" valueReference="27" causality="local" variability="continuous" initial="calculated" unit="rad/s2" derivative="4" description="Time derivative of omega (model exchange)"/>
    <Float64 name="der(X)" valueReference="28" causality="local" variability="continuous" initial="calculated" unit="m/s" derivative="5" description="Time derivative of X (model exchange)"/>
    <Float64 name="der(Y)" valueReference="29" causality="local" variability="continuous" initial="calculated" unit="m/s" derivative="6" description="Time derivative of Y (model exchange)"/>
    <Float64 name="der(psi)" valueReference="30" causality="local" variability="continuous" initial="calculated" unit="rad/s" derivative="7" description="Time derivative of psi (model exchange)"/>
  </ModelVariables>

  <ModelStructure>
    <Output valueReference="2" dependencies=""/>
    <Output valueReference="3" dependencies=""/>
    <Output valueReference="4" dependencies=""/>
    <Output valueReference="5" dependencies=""/>
    <Output valueReference="6" dependencies=""/>
    <Output valueReference="7" dependencies=""/>
    <ContinuousStateDerivative valueReference="25" dependencies="0 1 2 3 4"/>
    <ContinuousStateDerivative valueReference="26" dependencies="0 2 3 4"/>
    <ContinuousStateDerivative valueReference="27" dependencies="0 2 3 4"/>
    <ContinuousStateDerivative valueReference="28" dependencies="2 3 7"/>
    <ContinuousStateDerivative valueReference="29" dependencies="2 3 7"/>
    <ContinuousStateDerivative valueReference="30" dependencies="4"/>
    <InitialUnknown valueReference="2" dependencies="19"/>
    <InitialUnknown valueReference="3" dependencies="20"/>
    <InitialUnknown valueReference="4" dependencies="21"/>
    <InitialUnknown valueReference="5" dependencies="22"/>
    <InitialUnknown valueReference="6" dependencies="23"/>
    <InitialUnknown valueReference="7" dependencies="24"/>
    <InitialUnknown valueReference="25"/>
    <InitialUnknown valueReference="26"/>
    <InitialUnknown valueReference="27"/>
    <InitialUnknown valueReference="28"/>
    <InitialUnknown valueReference="29"/>
    <InitialUnknown valueReference="30"/>
  </ModelStructure>

</fmiModelDescription>
