<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="PI_Controller" guid="{5c2ea59b-eefa-4c36-908a-832f51a8f264}"
  description="The bench's PI speed and yaw-rate controller (testbench/controller/pi.py) in C: an example controller FMU"
  author="testbench" version="1.0" license="MIT" generationTool="hand-written C (testbench)"
  variableNamingConvention="flat" numberOfEventIndicators="0">

  <CoSimulation modelIdentifier="PI_Controller" canHandleVariableCommunicationStepSize="true"
    canGetAndSetFMUstate="true" canSerializeFMUstate="true" canNotUseMemoryManagementFunctions="false"
    canBeInstantiatedOnlyOncePerProcess="false" needsExecutionTool="false" canInterpolateInputs="false"
    maxOutputDerivativeOrder="0" providesDirectionalDerivative="false">
    <SourceFiles>
      <File name="pi_controller.c"/>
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
    <Unit name="s"><BaseUnit s="1"/></Unit>
  </UnitDefinitions>

  <LogCategories>
    <Category name="logEvents" description="Initialization and reset (debug, off unless enabled)"/>
    <Category name="logStatusError" description="Errors: bad values, calls in the wrong state (always logged)"/>
  </LogCategories>

  <DefaultExperiment startTime="0" stopTime="10" stepSize="0.03333333333333333"/>

  <ModelVariables>
    <!-- index 1 -->
    <ScalarVariable name="vx_hat" valueReference="0" causality="input" variability="continuous" description="Estimated longitudinal velocity">
      <Real unit="m/s" start="1.0"/>
    </ScalarVariable>
    <!-- index 2 -->
    <ScalarVariable name="omega_hat" valueReference="1" causality="input" variability="continuous" description="Estimated yaw rate">
      <Real unit="rad/s" start="0.0"/>
    </ScalarVariable>
    <!-- index 3 -->
    <ScalarVariable name="vx_ref" valueReference="2" causality="input" variability="continuous" description="Reference longitudinal velocity (first preview row)">
      <Real unit="m/s" start="1.0"/>
    </ScalarVariable>
    <!-- index 4 -->
    <ScalarVariable name="omega_ref" valueReference="3" causality="input" variability="continuous" description="Reference yaw rate (first preview row)">
      <Real unit="rad/s" start="0.0"/>
    </ScalarVariable>
    <!-- index 5 -->
    <ScalarVariable name="delta" valueReference="4" causality="output" variability="discrete" initial="calculated" description="Steering command (computed from the inputs when read)">
      <Real unit="rad"/>
    </ScalarVariable>
    <!-- index 6 -->
    <ScalarVariable name="a" valueReference="5" causality="output" variability="discrete" initial="calculated" description="Acceleration command (computed from the inputs when read)">
      <Real unit="m/s2"/>
    </ScalarVariable>
    <!-- index 7 -->
    <ScalarVariable name="integral_yaw" valueReference="6" causality="local" variability="discrete" initial="exact" description="Integral of the yaw-rate error">
      <Real unit="rad" start="0.0"/>
    </ScalarVariable>
    <!-- index 8 -->
    <ScalarVariable name="integral_speed" valueReference="7" causality="local" variability="discrete" initial="exact" description="Integral of the speed error">
      <Real unit="m" start="0.0"/>
    </ScalarVariable>
    <!-- index 9 -->
    <ScalarVariable name="delta_prev" valueReference="8" causality="local" variability="discrete" initial="exact" description="Previous steering command (rate bound)">
      <Real unit="rad" start="0.0"/>
    </ScalarVariable>
    <!-- index 10 -->
    <ScalarVariable name="a_prev" valueReference="9" causality="local" variability="discrete" initial="exact" description="Previous acceleration command (rate bound)">
      <Real unit="m/s2" start="0.0"/>
    </ScalarVariable>
    <!-- index 11 -->
    <ScalarVariable name="kp_speed" valueReference="10" causality="parameter" variability="tunable" initial="exact" description="Proportional gain of the speed loop [(m/s2)/(m/s)]">
      <Real start="2.0"/>
    </ScalarVariable>
    <!-- index 12 -->
    <ScalarVariable name="ki_speed" valueReference="11" causality="parameter" variability="tunable" initial="exact" description="Integral gain of the speed loop [(m/s2)/m]">
      <Real start="1.0"/>
    </ScalarVariable>
    <!-- index 13 -->
    <ScalarVariable name="kp_yaw" valueReference="12" causality="parameter" variability="tunable" initial="exact" description="Proportional gain of the yaw-rate loop [rad/(rad/s)]">
      <Real start="0.05"/>
    </ScalarVariable>
    <!-- index 14 -->
    <ScalarVariable name="ki_yaw" valueReference="13" causality="parameter" variability="tunable" initial="exact" description="Integral gain of the yaw-rate loop [rad/rad]">
      <Real start="0.5"/>
    </ScalarVariable>
    <!-- index 15 -->
    <ScalarVariable name="friction_ff" valueReference="14" causality="parameter" variability="tunable" initial="exact" description="Feed-forward acceleration (mu*g)">
      <Real unit="m/s2" start="0.981"/>
    </ScalarVariable>
    <!-- index 16 -->
    <ScalarVariable name="wheelbase" valueReference="15" causality="parameter" variability="tunable" initial="exact" description="lf + lr, for the kinematic steering feed-forward">
      <Real unit="m" start="0.25"/>
    </ScalarVariable>
    <!-- index 17 -->
    <ScalarVariable name="sample_time" valueReference="16" causality="parameter" variability="tunable" initial="exact" description="The loop step (the integral includes the current error over it)">
      <Real unit="s" start="0.03333333333333333"/>
    </ScalarVariable>
    <!-- index 18 -->
    <ScalarVariable name="vx_floor" valueReference="17" causality="parameter" variability="tunable" initial="exact" description="Smallest vx in the steering feed-forward">
      <Real unit="m/s" start="0.1"/>
    </ScalarVariable>
    <!-- index 19 -->
    <ScalarVariable name="delta_max" valueReference="18" causality="parameter" variability="tunable" initial="exact" description="Steering bound: |delta| at most delta_max">
      <Real unit="rad" start="0.249"/>
    </ScalarVariable>
    <!-- index 20 -->
    <ScalarVariable name="a_min" valueReference="19" causality="parameter" variability="tunable" initial="exact" description="Lower acceleration bound">
      <Real unit="m/s2" start="-1.0"/>
    </ScalarVariable>
    <!-- index 21 -->
    <ScalarVariable name="a_max" valueReference="20" causality="parameter" variability="tunable" initial="exact" description="Upper acceleration bound">
      <Real unit="m/s2" start="4.0"/>
    </ScalarVariable>
    <!-- index 22 -->
    <ScalarVariable name="ddelta_max" valueReference="21" causality="parameter" variability="tunable" initial="exact" description="Largest steering change per step">
      <Real unit="rad" start="0.05"/>
    </ScalarVariable>
    <!-- index 23 -->
    <ScalarVariable name="da_max" valueReference="22" causality="parameter" variability="tunable" initial="exact" description="Largest acceleration change per step">
      <Real unit="m/s2" start="0.5"/>
    </ScalarVariable>
  </ModelVariables>

  <ModelStructure>
    <Outputs>
      <Unknown index="5" dependencies="1 2 4"/>
      <Unknown index="6" dependencies="1 3"/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="5"/>
      <Unknown index="6"/>
    </InitialUnknowns>
  </ModelStructure>

</fmiModelDescription>
