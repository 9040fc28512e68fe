<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="Car" guid="{b2e0f2b0-a95c-4d35-ae1f-5d52829454ed}"
  description="Passenger car: dynamic bicycle model with per-axle Pacejka-like lateral tyre forces, rolling resistance and aerodynamic drag, fixed-step RK4 (co-simulation) or the host's integrator (model exchange)"
  author="testbench" version="1.0" license="MIT" generationTool="hand-written C (testbench)"
  variableNamingConvention="flat" numberOfEventIndicators="0">

  <CoSimulation modelIdentifier="Car" canHandleVariableCommunicationStepSize="true"
    canGetAndSetFMUstate="true" canSerializeFMUstate="true" canNotUseMemoryManagementFunctions="false"
    canBeInstantiatedOnlyOncePerProcess="false" needsExecutionTool="false" canInterpolateInputs="false"
    maxOutputDerivativeOrder="0" providesDirectionalDerivative="false">
    <SourceFiles>
      <File name="car.c"/>
      <File name="slave.c"/>
      <File name="fmi2_slave.c"/>
    </SourceFiles>
  </CoSimulation>

  <ModelExchange modelIdentifier="Car" needsExecutionTool="false" completedIntegratorStepNotNeeded="true"
    canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="false"
    canGetAndSetFMUstate="true" canSerializeFMUstate="true" providesDirectionalDerivative="false">
    <SourceFiles>
      <File name="car.c"/>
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
    <Unit name="m2"><BaseUnit m="2"/></Unit>
    <Unit name="kg/m3"><BaseUnit kg="1" m="-3"/></Unit>
    <Unit name="kg.m2"><BaseUnit kg="1" m="2"/></Unit>
    <Unit name="N"><BaseUnit kg="1" m="1" s="-2"/></Unit>
    <Unit name="s"><BaseUnit s="1"/></Unit>
  </UnitDefinitions>

  <LogCategories>
    <Category name="logEvents" description="Initialization and reset (debug, off unless enabled)"/>
    <Category name="logStatusError" description="Errors: safe region left, bad values, calls in the wrong state (always logged)"/>
  </LogCategories>

  <DefaultExperiment startTime="0" stopTime="10" stepSize="0.05"/>

  <ModelVariables>
    <!-- index 1 -->
    <ScalarVariable name="steer_angle" valueReference="0" causality="input" variability="continuous" description="Front wheel steering angle">
      <Real min="-0.5" max="0.5" unit="rad" start="0"/>
    </ScalarVariable>
    <!-- index 2 -->
    <ScalarVariable name="accel_demand" valueReference="1" causality="input" variability="continuous" description="Longitudinal acceleration demand (drive and brake)">
      <Real min="-8.0" max="3.0" unit="m/s2" start="0"/>
    </ScalarVariable>
    <!-- index 3 -->
    <ScalarVariable name="u_long" valueReference="2" causality="output" variability="continuous" initial="calculated" description="Longitudinal velocity (body frame)">
      <Real unit="m/s"/>
    </ScalarVariable>
    <!-- index 4 -->
    <ScalarVariable name="v_lat" valueReference="3" causality="output" variability="continuous" initial="calculated" description="Lateral velocity (body frame)">
      <Real unit="m/s"/>
    </ScalarVariable>
    <!-- index 5 -->
    <ScalarVariable name="r_yaw" valueReference="4" causality="output" variability="continuous" initial="calculated" description="Yaw rate">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <!-- index 6 -->
    <ScalarVariable name="x_pos" valueReference="5" causality="output" variability="continuous" initial="calculated" description="Position X (world frame)">
      <Real unit="m"/>
    </ScalarVariable>
    <!-- index 7 -->
    <ScalarVariable name="y_pos" valueReference="6" causality="output" variability="continuous" initial="calculated" description="Position Y (world frame)">
      <Real unit="m"/>
    </ScalarVariable>
    <!-- index 8 -->
    <ScalarVariable name="yaw_angle" valueReference="7" causality="output" variability="continuous" initial="calculated" description="Heading (world frame)">
      <Real unit="rad"/>
    </ScalarVariable>
    <!-- index 9 -->
    <ScalarVariable name="mass" valueReference="8" causality="parameter" variability="tunable" initial="exact" description="Vehicle mass">
      <Real min="0" unit="kg" start="1500.0"/>
    </ScalarVariable>
    <!-- index 10 -->
    <ScalarVariable name="yaw_inertia" valueReference="9" causality="parameter" variability="tunable" initial="exact" description="Yaw moment of inertia">
      <Real min="0" unit="kg.m2" start="2500.0"/>
    </ScalarVariable>
    <!-- index 11 -->
    <ScalarVariable name="l_front" valueReference="10" causality="parameter" variability="tunable" initial="exact" description="Distance centre of gravity - front axle">
      <Real min="0" unit="m" start="1.2"/>
    </ScalarVariable>
    <!-- index 12 -->
    <ScalarVariable name="l_rear" valueReference="11" causality="parameter" variability="tunable" initial="exact" description="Distance centre of gravity - rear axle">
      <Real min="0" unit="m" start="1.5"/>
    </ScalarVariable>
    <!-- index 13 -->
    <ScalarVariable name="tyre_b_front" valueReference="12" causality="parameter" variability="tunable" initial="exact" description="Front tyre stiffness factor B">
      <Real min="0" start="10.0"/>
    </ScalarVariable>
    <!-- index 14 -->
    <ScalarVariable name="tyre_b_rear" valueReference="13" causality="parameter" variability="tunable" initial="exact" description="Rear tyre stiffness factor B">
      <Real min="0" start="12.0"/>
    </ScalarVariable>
    <!-- index 15 -->
    <ScalarVariable name="tyre_c" valueReference="14" causality="parameter" variability="tunable" initial="exact" description="Tyre shape factor C">
      <Real min="0" start="1.9"/>
    </ScalarVariable>
    <!-- index 16 -->
    <ScalarVariable name="tyre_mu" valueReference="15" causality="parameter" variability="tunable" initial="exact" description="Tyre-road friction: the peak lateral force D of an axle is tyre_mu times its static load">
      <Real min="0" start="1.0"/>
    </ScalarVariable>
    <!-- index 17 -->
    <ScalarVariable name="c_rr" valueReference="16" causality="parameter" variability="tunable" initial="exact" description="Rolling resistance coefficient (a deceleration c_rr*g)">
      <Real min="0" start="0.012"/>
    </ScalarVariable>
    <!-- index 18 -->
    <ScalarVariable name="cda" valueReference="17" causality="parameter" variability="tunable" initial="exact" description="Drag area: drag coefficient times frontal area">
      <Real min="0" unit="m2" start="0.7"/>
    </ScalarVariable>
    <!-- index 19 -->
    <ScalarVariable name="air_density" valueReference="18" causality="parameter" variability="tunable" initial="exact" description="Air density">
      <Real min="0" unit="kg/m3" start="1.2"/>
    </ScalarVariable>
    <!-- index 20 -->
    <ScalarVariable name="gravity" valueReference="19" causality="parameter" variability="tunable" initial="exact" description="Gravitational acceleration">
      <Real min="0" unit="m/s2" start="9.81"/>
    </ScalarVariable>
    <!-- index 21 -->
    <ScalarVariable name="max_internal_step" valueReference="20" causality="parameter" variability="tunable" initial="exact" description="Largest RK4 sub-step inside one communication step">
      <Real min="0" unit="s" start="0.001"/>
    </ScalarVariable>
    <!-- index 22 -->
    <ScalarVariable name="u_long_low" valueReference="21" causality="parameter" variability="tunable" initial="exact" description="Low-speed threshold: below it the slip angles are evaluated at this speed (kinematic limit at standstill)">
      <Real min="0" unit="m/s" start="0.5"/>
    </ScalarVariable>
    <!-- index 23 -->
    <ScalarVariable name="u_long_0" valueReference="22" causality="parameter" variability="fixed" initial="exact" description="Initial longitudinal velocity (>= 0: the car drives forward only)">
      <Real min="0" unit="m/s" start="15.0"/>
    </ScalarVariable>
    <!-- index 24 -->
    <ScalarVariable name="v_lat_0" valueReference="23" causality="parameter" variability="fixed" initial="exact" description="Initial lateral velocity">
      <Real unit="m/s" start="0.0"/>
    </ScalarVariable>
    <!-- index 25 -->
    <ScalarVariable name="r_yaw_0" valueReference="24" causality="parameter" variability="fixed" initial="exact" description="Initial yaw rate">
      <Real unit="rad/s" start="0.0"/>
    </ScalarVariable>
    <!-- index 26 -->
    <ScalarVariable name="x_pos_0" valueReference="25" causality="parameter" variability="fixed" initial="exact" description="Initial position X">
      <Real unit="m" start="0.0"/>
    </ScalarVariable>
    <!-- index 27 -->
    <ScalarVariable name="y_pos_0" valueReference="26" causality="parameter" variability="fixed" initial="exact" description="Initial position Y">
      <Real unit="m" start="0.0"/>
    </ScalarVariable>
    <!-- index 28 -->
    <ScalarVariable name="yaw_angle_0" valueReference="27" causality="parameter" variability="fixed" initial="exact" description="Initial heading">
      <Real unit="rad" start="0.0"/>
    </ScalarVariable>
    <!-- index 29 -->
    <ScalarVariable name="der(u_long)" valueReference="28" causality="local" variability="continuous" initial="calculated" description="Time derivative of u_long (model exchange)">
      <Real unit="m/s2" derivative="3"/>
    </ScalarVariable>
    <!-- index 30 -->
    <ScalarVariable name="der(v_lat)" valueReference="29" causality="local" variability="continuous" initial="calculated" description="Time derivative of v_lat (model exchange)">
      <Real unit="m/s2" derivative="4"/>
    </ScalarVariable>
    <!-- index 31 -->
    <ScalarVariable name="der(r_yaw)" valueReference="30" causality="local" variability="continuous" initial="calculated" description="Time derivative of r_yaw (model exchange)">
      <Real unit="rad/s2" derivative="5"/>
    </ScalarVariable>
    <!-- index 32 -->
    <ScalarVariable name="der(x_pos)" valueReference="31" causality="local" variability="continuous" initial="calculated" description="Time derivative of x_pos (model exchange)">
      <Real unit="m/s" derivative="6"/>
    </ScalarVariable>
    <!-- index 33 -->
    <ScalarVariable name="der(y_pos)" valueReference="32" causality="local" variability="continuous" initial="calculated" description="Time derivative of y_pos (model exchange)">
      <Real unit="m/s" derivative="7"/>
    </ScalarVariable>
    <!-- index 34 -->
    <ScalarVariable name="der(yaw_angle)" valueReference="33" causality="local" variability="continuous" initial="calculated" description="Time derivative of yaw_angle (model exchange)">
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
      <Unknown index="29" dependencies="1 2 3 4 5"/>
      <Unknown index="30" dependencies="1 3 4 5"/>
      <Unknown index="31" dependencies="1 3 4 5"/>
      <Unknown index="32" dependencies="3 4 8"/>
      <Unknown index="33" dependencies="3 4 8"/>
      <Unknown index="34" dependencies="5"/>
    </Derivatives>
    <InitialUnknowns>
      <Unknown index="3" dependencies="23"/>
      <Unknown index="4" dependencies="24"/>
      <Unknown index="5" dependencies="25"/>
      <Unknown index="6" dependencies="26"/>
      <Unknown index="7" dependencies="27"/>
      <Unknown index="8" dependencies="28"/>
      <Unknown index="29"/>
      <Unknown index="30"/>
      <Unknown index="31"/>
      <Unknown index="32"/>
      <Unknown index="33"/>
      <Unknown index="34"/>
    </InitialUnknowns>
  </ModelStructure>

</fmiModelDescription>
