<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="BARC" guid="{0a30563a-bbba-4007-9ae6-6d8f85ec59cc}"
  description="BARC 1/10 race car: dynamic bicycle model with Pacejka-like lateral tyre forces (Alcala et al., TS-MPC for autonomous vehicle using a learning approach), fixed-step RK4 (co-simulation) or the host's integrator (model exchange)"
  author="testbench" version="1.0" license="MIT" generationTool="hand-written C (testbench)"
  variableNamingConvention="flat" numberOfEventIndicators="0">

  <CoSimulation modelIdentifier="BARC" canHandleVariableCommunicationStepSize="true"
    canGetAndSetFMUstate="true" canSerializeFMUstate="true" canNotUseMemoryManagementFunctions="false"
    canBeInstantiatedOnlyOncePerProcess="false" needsExecutionTool="false" canInterpolateInputs="false"
    maxOutputDerivativeOrder="0" providesDirectionalDerivative="false">
    <SourceFiles>
      <File name="barc.c"/>
      <File name="slave.c"/>
      <File name="fmi2_slave.c"/>
    </SourceFiles>
  </CoSimulation>

  <ModelExchange modelIdentifier="BARC" needsExecutionTool="false" completedIntegratorStepNotNeeded="true"
    canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="false"
    canGetAndSetFMUstate="true" canSerializeFMUstate="true" providesDirectionalDerivative="false">
    <SourceFiles>
      <File name="barc.c"/>
      <File name="slave.c"/>
      <File name="fmi2_slave.c"/>
    </SourceFiles>
  </ModelExchange>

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
    <!-- index 1 -->
    <ScalarVariable name="delta" valueReference="0" causality="input" variability="continuous" description="Steering angle (front wheels)">
      <Real unit="rad" start="0"/>
    </ScalarVariable>
    <!-- index 2 -->
    <ScalarVariable name="a" valueReference="1" causality="input" variability="continuous" description="Longitudinal acceleration command">
      <Real unit="m/s2" start="0"/>
    </ScalarVariable>
    <!-- index 3 -->
    <ScalarVariable name="vx" valueReference="2" causality="output" variability="continuous" initial="calculated" description="Longitudinal velocity (body frame)">
      <Real unit="m/s"/>
    </ScalarVariable>
    <!-- index 4 -->
    <ScalarVariable name="vy" valueReference="3" causality="output" variability="continuous" initial="calculated" description="Lateral velocity (body frame)">
      <Real unit="m/s"/>
    </ScalarVariable>
    <!-- index 5 -->
    <ScalarVariable name="omega" valueReference="4" causality="output" variability="continuous" initial="calculated" description="Yaw rate">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <!-- index 6 -->
    <ScalarVariable name="X" valueReference="5" causality="output" variability="continuous" initial="calculated" description="Position X (world frame)">
      <Real unit="m"/>
    </ScalarVariable>
    <!-- index 7 -->
    <ScalarVariable name="Y" valueReference="6" causality="output" variability="continuous" initial="calculated" description="Position Y (world frame)">
      <Real unit="m"/>
    </ScalarVariable>
    <!-- index 8 -->
    <ScalarVariable name="psi" valueReference="7" causality="output" variability="continuous" initial="calculated" description="Heading (world frame)">
      <Real unit="rad"/>
    </ScalarVariable>
    <!-- index 9 -->
    <ScalarVariable name="m" valueReference="8" causality="parameter" variability="tunable" initial="exact" description="Vehicle mass">
      <Real min="0" unit="kg" start="1.98"/>
    </ScalarVariable>
    <!-- index 10 -->
    <ScalarVariable name="I" valueReference="9" causality="parameter" variability="tunable" initial="exact" description="Yaw moment of inertia">
      <Real min="0" unit="kg.m2" start="0.03"/>
    </ScalarVariable>
    <!-- index 11 -->
    <ScalarVariable name="lf" valueReference="10" causality="parameter" variability="tunable" initial="exact" description="Distance centre of gravity - front axle">
      <Real min="0" unit="m" start="0.125"/>
    </ScalarVariable>
    <!-- index 12 -->
    <ScalarVariable name="lr" valueReference="11" causality="parameter" variability="tunable" initial="exact" description="Distance centre of gravity - rear axle">
      <Real min="0" unit="m" start="0.125"/>
    </ScalarVariable>
    <!-- index 13 -->
    <ScalarVariable name="b" valueReference="12" causality="parameter" variability="tunable" initial="exact" description="Tyre stiffness factor B">
      <Real min="0" start="6.0"/>
    </ScalarVariable>
    <!-- index 14 -->
    <ScalarVariable name="c" valueReference="13" causality="parameter" variability="tunable" initial="exact" description="Tyre shape factor C">
      <Real min="0" start="1.6"/>
    </ScalarVariable>
    <!-- index 15 -->
    <ScalarVariable name="d" valueReference="14" causality="parameter" variability="tunable" initial="exact" description="Tyre peak lateral force D (per axle)">
      <Real min="0" unit="N" start="7.76"/>
    </ScalarVariable>
    <!-- index 16 -->
    <ScalarVariable name="mu" valueReference="15" causality="parameter" variability="tunable" initial="exact" description="Rolling resistance coefficient (a deceleration mu*g, not tyre-road friction)">
      <Real min="0" start="0.1"/>
    </ScalarVariable>
    <!-- index 17 -->
    <ScalarVariable name="g" valueReference="16" causality="parameter" variability="tunable" initial="exact" description="Gravitational acceleration">
      <Real min="0" unit="m/s2" start="9.81"/>
    </ScalarVariable>
    <!-- index 18 -->
    <ScalarVariable name="max_internal_step" valueReference="17" causality="parameter" variability="tunable" initial="exact" description="Largest RK4 sub-step inside one communication step">
      <Real min="0" unit="s" start="0.001"/>
    </ScalarVariable>
    <!-- index 19 -->
    <ScalarVariable name="vx_low" valueReference="18" causality="parameter" variability="tunable" initial="exact" description="Low-speed threshold: below it the slip angles are evaluated at this speed (kinematic limit at standstill)">
      <Real min="0" unit="m/s" start="0.05"/>
    </ScalarVariable>
    <!-- index 20 -->
    <ScalarVariable name="vx0" valueReference="19" causality="parameter" variability="fixed" initial="exact" description="Initial longitudinal velocity (>= 0: the car drives forward only)">
      <Real min="0" unit="m/s" start="1.0"/>
    </ScalarVariable>
    <!-- index 21 -->
    <ScalarVariable name="vy0" valueReference="20" causality="parameter" variability="fixed" initial="exact" description="Initial lateral velocity">
      <Real unit="m/s" start="0.0"/>
    </ScalarVariable>
    <!-- index 22 -->
    <ScalarVariable name="omega0" valueReference="21" causality="parameter" variability="fixed" initial="exact" description="Initial yaw rate">
      <Real unit="rad/s" start="0.0"/>
    </ScalarVariable>
    <!-- index 23 -->
    <ScalarVariable name="X0" valueReference="22" causality="parameter" variability="fixed" initial="exact" description="Initial position X">
      <Real unit="m" start="0.0"/>
    </ScalarVariable>
    <!-- index 24 -->
    <ScalarVariable name="Y0" valueReference="23" causality="parameter" variability="fixed" initial="exact" description="Initial position Y">
      <Real unit="m" start="0.0"/>
    </ScalarVariable>
    <!-- index 25 -->
    <ScalarVariable name="psi0" valueReference="24" causality="parameter" variability="fixed" initial="exact" description="Initial heading">
      <Real unit="rad" start="0.0"/>
    </ScalarVariable>
    <!-- index 26 -->
    <ScalarVariable name="der(vx)" valueReference="25" causality="local" variability="continuous" initial="calculated" description="Time derivative of vx (model exchange)">
      <Real unit="m/s2" derivative="3"/>
    </ScalarVariable>
    <!-- index 27 -->
    <ScalarVariable name="der(vy)" valueReference="26" causality="local" variability="continuous" initial="calculated" description="Time derivative of vy (model exchange)">
      <Real unit="m/s2" derivative="4"/>
    </ScalarVariable>
    <!-- index 28 -->
    <ScalarVariable name="der(omega)" valueReference="27" causality="local" variability="continuous" initial="calculated" description="Time derivative of omega (model exchange)">
      <Real unit="rad/s2" derivative="5"/>
    </ScalarVariable>
    <!-- index 29 -->
    <ScalarVariable name="der(X)" valueReference="28" causality="local" variability="continuous" initial="calculated" description="Time derivative of X (model exchange)">
      <Real unit="m/s" derivative="6"/>
    </ScalarVariable>
    <!-- index 30 -->
    <ScalarVariable name="der(Y)" valueReference="29" causality="local" variability="continuous" initial="calculated" description="Time derivative of Y (model exchange)">
      <Real unit="m/s" derivative="7"/>
    </ScalarVariable>
    <!-- index 31 -->
    <ScalarVariable name="der(psi)" valueReference="30" causality="local" variability="continuous" initial="calculated" description="Time derivative of psi (model exchange)">
      <Real unit="rad/s" derivative="8"/>
    </ScalarVariable>
  </ModelVariables>

  <ModelStructure>
    <Outputs>
      <Unknown index="3" dependencies=""/>
      <Unknown index="4" dependencies=""/>
      <Unknown index="5" dependencies=""/>
      <Unknown index="6" dependencies=""/>
      <Unknown index="7" dependencies=""/>
      <Unknown index="8" dependencies=""/>
    </Outputs>
    <Derivatives>
      <Unknown index="26" dependencies="1 2 3 4 5"/>
      <Unknown index="27" dependencies="1 3 4 5"/>
      <Unknown index="28" dependencies="1 3 4 5"/>
      <Unknown index="29" dependencies="3 4 8"/>
      <Unknown index="30" dependencies="3 4 8"/>
      <Unknown index="31" dependencies="5"/>
    </Derivatives>
    <InitialUnknowns>
      <Unknown index="3" dependencies="20"/>
      <Unknown index="4" dependencies="21"/>
      <Unknown index="5" dependencies="22"/>
      <Unknown index="6" dependencies="23"/>
      <Unknown index="7" dependencies="24"/>
      <Unknown index="8" dependencies="25"/>
      <Unknown index="26"/>
      <Unknown index="27"/>
      <Unknown index="28"/>
      <Unknown index="29"/>
      <Unknown index="30"/>
      <Unknown index="31"/>
    </InitialUnknowns>
  </ModelStructure>

</fmiModelDescription>
