<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="BARC_HiFi" guid="{47eef3eb-2668-411d-b333-e3d885a62a3f}"
  description="BARC 1/10 race car, higher fidelity: dynamic bicycle model with Pacejka-like tyres plus steering servo (lag and rate limit), motor lag, longitudinal load transfer and a friction ellipse; fixed-step RK4"
  author="testbench" version="1.0" license="MIT" generationTool="hand-written C (testbench)"
  variableNamingConvention="flat" numberOfEventIndicators="0">

  <CoSimulation modelIdentifier="BARC_HiFi" canHandleVariableCommunicationStepSize="true"
    canGetAndSetFMUstate="true" canSerializeFMUstate="true" canNotUseMemoryManagementFunctions="false"
    canBeInstantiatedOnlyOncePerProcess="false" needsExecutionTool="false" canInterpolateInputs="false"
    maxOutputDerivativeOrder="0" providesDirectionalDerivative="false">
    <SourceFiles>
      <File name="barc_hifi.c"/>
      <File name="slave.c"/>
      <File name="fmi2_slave.c"/>
    </SourceFiles>
  </CoSimulation>

  <UnitDefinitions>
    <Unit name="rad"><BaseUnit rad="1"/></Unit>
    <Unit name="rad/s"><BaseUnit s="-1" rad="1"/></Unit>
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
    <ScalarVariable name="steering_cmd" valueReference="0" causality="input" variability="continuous" description="Steering angle command (to the servo)">
      <Real unit="rad" start="0"/>
    </ScalarVariable>
    <!-- index 2 -->
    <ScalarVariable name="accel_cmd" valueReference="1" causality="input" variability="continuous" description="Longitudinal acceleration command (to the motor)">
      <Real unit="m/s2" start="0"/>
    </ScalarVariable>
    <!-- index 3 -->
    <ScalarVariable name="v_long" valueReference="2" causality="output" variability="continuous" initial="calculated" description="Longitudinal velocity (body frame)">
      <Real unit="m/s"/>
    </ScalarVariable>
    <!-- index 4 -->
    <ScalarVariable name="v_lat" valueReference="3" causality="output" variability="continuous" initial="calculated" description="Lateral velocity (body frame)">
      <Real unit="m/s"/>
    </ScalarVariable>
    <!-- index 5 -->
    <ScalarVariable name="yaw_rate" valueReference="4" causality="output" variability="continuous" initial="calculated" description="Yaw rate">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <!-- index 6 -->
    <ScalarVariable name="pos_x" valueReference="5" causality="output" variability="continuous" initial="calculated" description="Position X (world frame)">
      <Real unit="m"/>
    </ScalarVariable>
    <!-- index 7 -->
    <ScalarVariable name="pos_y" valueReference="6" causality="output" variability="continuous" initial="calculated" description="Position Y (world frame)">
      <Real unit="m"/>
    </ScalarVariable>
    <!-- index 8 -->
    <ScalarVariable name="heading" valueReference="7" causality="output" variability="continuous" initial="calculated" description="Heading (world frame)">
      <Real unit="rad"/>
    </ScalarVariable>
    <!-- index 9 -->
    <ScalarVariable name="steering_actual" valueReference="8" causality="output" variability="continuous" initial="calculated" description="Steering angle at the wheels (servo output)">
      <Real unit="rad"/>
    </ScalarVariable>
    <!-- index 10 -->
    <ScalarVariable name="accel_actual" valueReference="9" causality="output" variability="continuous" initial="calculated" description="Acceleration delivered by the motor (lag output)">
      <Real unit="m/s2"/>
    </ScalarVariable>
    <!-- index 11 -->
    <ScalarVariable name="load_front" valueReference="10" causality="output" variability="continuous" initial="calculated" description="Normal load on the front axle">
      <Real unit="N"/>
    </ScalarVariable>
    <!-- index 12 -->
    <ScalarVariable name="load_rear" valueReference="11" causality="output" variability="continuous" initial="calculated" description="Normal load on the rear axle">
      <Real unit="N"/>
    </ScalarVariable>
    <!-- index 13 -->
    <ScalarVariable name="mass" valueReference="12" causality="parameter" variability="tunable" initial="exact" description="Vehicle mass">
      <Real min="0" unit="kg" start="1.98"/>
    </ScalarVariable>
    <!-- index 14 -->
    <ScalarVariable name="yaw_inertia" valueReference="13" causality="parameter" variability="tunable" initial="exact" description="Yaw moment of inertia">
      <Real min="0" unit="kg.m2" start="0.03"/>
    </ScalarVariable>
    <!-- index 15 -->
    <ScalarVariable name="l_front" valueReference="14" causality="parameter" variability="tunable" initial="exact" description="Distance centre of gravity - front axle">
      <Real min="0" unit="m" start="0.125"/>
    </ScalarVariable>
    <!-- index 16 -->
    <ScalarVariable name="l_rear" valueReference="15" causality="parameter" variability="tunable" initial="exact" description="Distance centre of gravity - rear axle">
      <Real min="0" unit="m" start="0.125"/>
    </ScalarVariable>
    <!-- index 17 -->
    <ScalarVariable name="tyre_b" valueReference="16" causality="parameter" variability="tunable" initial="exact" description="Tyre stiffness factor B">
      <Real min="0" start="6.0"/>
    </ScalarVariable>
    <!-- index 18 -->
    <ScalarVariable name="tyre_c" valueReference="17" causality="parameter" variability="tunable" initial="exact" description="Tyre shape factor C">
      <Real min="0" start="1.6"/>
    </ScalarVariable>
    <!-- index 19 -->
    <ScalarVariable name="tyre_d" valueReference="18" causality="parameter" variability="tunable" initial="exact" description="Tyre peak force D per axle at the static normal load">
      <Real min="0" unit="N" start="7.76"/>
    </ScalarVariable>
    <!-- index 20 -->
    <ScalarVariable name="rolling_resistance" valueReference="19" causality="parameter" variability="tunable" initial="exact" description="Rolling resistance coefficient (a deceleration rolling_resistance*gravity, not tyre-road friction)">
      <Real min="0" start="0.1"/>
    </ScalarVariable>
    <!-- index 21 -->
    <ScalarVariable name="gravity" valueReference="20" causality="parameter" variability="tunable" initial="exact" description="Gravitational acceleration">
      <Real min="0" unit="m/s2" start="9.81"/>
    </ScalarVariable>
    <!-- index 22 -->
    <ScalarVariable name="h_cg" valueReference="21" causality="parameter" variability="tunable" initial="exact" description="Height of the centre of gravity (longitudinal load transfer; 0 = none)">
      <Real min="0" unit="m" start="0.05"/>
    </ScalarVariable>
    <!-- index 23 -->
    <ScalarVariable name="tau_steer" valueReference="22" causality="parameter" variability="tunable" initial="exact" description="Steering servo time constant (0 = no lag)">
      <Real min="0" unit="s" start="0.05"/>
    </ScalarVariable>
    <!-- index 24 -->
    <ScalarVariable name="steer_rate_max" valueReference="23" causality="parameter" variability="tunable" initial="exact" description="Steering servo rate limit">
      <Real min="0" unit="rad/s" start="3.0"/>
    </ScalarVariable>
    <!-- index 25 -->
    <ScalarVariable name="tau_motor" valueReference="24" causality="parameter" variability="tunable" initial="exact" description="Motor time constant on the acceleration command (0 = no lag)">
      <Real min="0" unit="s" start="0.1"/>
    </ScalarVariable>
    <!-- index 26 -->
    <ScalarVariable name="drive_split" valueReference="25" causality="parameter" variability="tunable" initial="exact" description="Front share of the drive force (0 = rear drive, 0.5 = 4WD even split, 1 = front drive)">
      <Real min="0" max="1" start="0.5"/>
    </ScalarVariable>
    <!-- index 27 -->
    <ScalarVariable name="combined_slip" valueReference="26" causality="parameter" variability="tunable" initial="exact" description="Friction ellipse: 1 = on (traction limit, lateral force reduced by the drive force), 0 = off">
      <Real min="0" max="1" start="1"/>
    </ScalarVariable>
    <!-- index 28 -->
    <ScalarVariable name="max_internal_step" valueReference="27" causality="parameter" variability="tunable" initial="exact" description="Largest RK4 sub-step inside one communication step">
      <Real min="0" unit="s" start="0.001"/>
    </ScalarVariable>
    <!-- index 29 -->
    <ScalarVariable name="v_long_low" valueReference="28" causality="parameter" variability="tunable" initial="exact" description="Low-speed threshold: below it the slip angles are evaluated at this speed (kinematic limit at standstill)">
      <Real min="0" unit="m/s" start="0.05"/>
    </ScalarVariable>
    <!-- index 30 -->
    <ScalarVariable name="v_long_0" valueReference="29" causality="parameter" variability="fixed" initial="exact" description="Initial longitudinal velocity (>= 0: the car drives forward only)">
      <Real min="0" unit="m/s" start="1.0"/>
    </ScalarVariable>
    <!-- index 31 -->
    <ScalarVariable name="v_lat_0" valueReference="30" causality="parameter" variability="fixed" initial="exact" description="Initial lateral velocity">
      <Real unit="m/s" start="0.0"/>
    </ScalarVariable>
    <!-- index 32 -->
    <ScalarVariable name="yaw_rate_0" valueReference="31" causality="parameter" variability="fixed" initial="exact" description="Initial yaw rate">
      <Real unit="rad/s" start="0.0"/>
    </ScalarVariable>
    <!-- index 33 -->
    <ScalarVariable name="pos_x_0" valueReference="32" causality="parameter" variability="fixed" initial="exact" description="Initial position X">
      <Real unit="m" start="0.0"/>
    </ScalarVariable>
    <!-- index 34 -->
    <ScalarVariable name="pos_y_0" valueReference="33" causality="parameter" variability="fixed" initial="exact" description="Initial position Y">
      <Real unit="m" start="0.0"/>
    </ScalarVariable>
    <!-- index 35 -->
    <ScalarVariable name="heading_0" valueReference="34" causality="parameter" variability="fixed" initial="exact" description="Initial heading">
      <Real unit="rad" start="0.0"/>
    </ScalarVariable>
    <!-- index 36 -->
    <ScalarVariable name="steering_actual_0" valueReference="35" causality="parameter" variability="fixed" initial="exact" description="Initial steering angle at the wheels">
      <Real unit="rad" start="0.0"/>
    </ScalarVariable>
    <!-- index 37 -->
    <ScalarVariable name="accel_actual_0" valueReference="36" causality="parameter" variability="fixed" initial="exact" description="Initial acceleration delivered by the motor">
      <Real unit="m/s2" start="0.0"/>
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
      <Unknown index="9" dependencies=""/>
      <Unknown index="10" dependencies=""/>
      <Unknown index="11" dependencies=""/>
      <Unknown index="12" dependencies=""/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="3" dependencies="30"/>
      <Unknown index="4" dependencies="31"/>
      <Unknown index="5" dependencies="32"/>
      <Unknown index="6" dependencies="33"/>
      <Unknown index="7" dependencies="34"/>
      <Unknown index="8" dependencies="35"/>
      <Unknown index="9" dependencies="36"/>
      <Unknown index="10" dependencies="37"/>
      <Unknown index="11" dependencies="13 15 16 20 21 22 37"/>
      <Unknown index="12" dependencies="13 15 16 20 21 22 37"/>
    </InitialUnknowns>
  </ModelStructure>

</fmiModelDescription>
