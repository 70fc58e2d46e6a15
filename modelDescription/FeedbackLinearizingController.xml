<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription
  fmiVersion="2.0"
  modelName="FeedbackLinearizingController"
  guid="{05f53fba-51ac-a1ec-18f8-9c2250f16e1f}"
  description="State feedback linearization of the compliant folded-beam mechanism with PD(+I) tracking of rotational dwell motions of its slider-crank (Tekes, Sonmez, Guvenc, Mech. Mach. Theory 45 (2010))"
  generationTool="compliant_fmu (Rust)"
  version="0.1.0"
  variableNamingConvention="flat"
  numberOfEventIndicators="0">

  <CoSimulation
    modelIdentifier="FeedbackLinearizingController"
    needsExecutionTool="false"
    canHandleVariableCommunicationStepSize="true"
    canInterpolateInputs="false"
    maxOutputDerivativeOrder="2"
    canRunAsynchronuously="false"
    canBeInstantiatedOnlyOncePerProcess="false"
    canNotUseMemoryManagementFunctions="true"
    canGetAndSetFMUstate="true"
    canSerializeFMUstate="true"
    providesDirectionalDerivative="false"/>

  <UnitDefinitions>
    <Unit name="m"><BaseUnit m="1"/><DisplayUnit name="µm" factor="1e6"/></Unit>
    <Unit name="m/s"><BaseUnit m="1" s="-1"/></Unit>
    <Unit name="rad"><BaseUnit rad="1"/><DisplayUnit name="deg" factor="57.29577951308232"/></Unit>
    <Unit name="N"><BaseUnit kg="1" m="1" s="-2"/><DisplayUnit name="µN" factor="1e6"/></Unit>
    <Unit name="Pa"><BaseUnit kg="1" m="-1" s="-2"/><DisplayUnit name="MPa" factor="1e-6"/></Unit>
    <Unit name="kg"><BaseUnit kg="1"/></Unit>
    <Unit name="N.s/m"><BaseUnit kg="1" s="-1"/></Unit>
    <Unit name="m4"><BaseUnit m="4"/></Unit>
    <Unit name="1"><BaseUnit/></Unit>
    <Unit name="m/s2"><BaseUnit m="1" s="-2"/></Unit>
    <Unit name="1/s"><BaseUnit s="-1"/></Unit>
    <Unit name="1/s2"><BaseUnit s="-2"/></Unit>
    <Unit name="1/s3"><BaseUnit s="-3"/></Unit>
    <Unit name="s"><BaseUnit s="1"/></Unit>
    <Unit name="N/s"><BaseUnit kg="1" m="1" s="-3"/><DisplayUnit name="µN/µs" factor="1"/></Unit>
    <Unit name="N/s2"><BaseUnit kg="1" m="1" s="-4"/></Unit>
    <Unit name="Ohm"><BaseUnit kg="1" m="2" s="-3" A="-2"/></Unit>
    <Unit name="H"><BaseUnit kg="1" m="2" s="-2" A="-2"/><DisplayUnit name="µH" factor="1e6"/></Unit>
    <Unit name="N/A"><BaseUnit kg="1" m="1" s="-2" A="-1"/></Unit>
    <Unit name="A"><BaseUnit A="1"/><DisplayUnit name="mA" factor="1e3"/></Unit>
    <Unit name="V"><BaseUnit kg="1" m="2" s="-3" A="-1"/></Unit>
  </UnitDefinitions>

  <TypeDefinitions>
    <SimpleType name="StiffnessModel" description="Which load-deflection law of one cantilever the suspension uses">
      <Enumeration>
        <Item name="exact" value="1" description="exact inextensible elastica (elliptic integrals)"/>
        <Item name="rational_fit" value="2" description="the paper's rational fit, Eq. 12 (pole near u = 0.92)"/>
        <Item name="linear" value="3" description="small-deflection beam theory, p = 3u"/>
      </Enumeration>
    </SimpleType>
    <SimpleType name="ReferenceSource" description="Where the controller's reference comes from">
      <Enumeration>
        <Item name="profile" value="1" description="the crank dwell profile in the parameter profile"/>
        <Item name="external" value="2" description="the inputs x_ref_in, v_ref_in, a_ref_in"/>
      </Enumeration>
    </SimpleType>
    <SimpleType name="InputHold" description="How the force is shaped over a communication step">
      <Enumeration>
        <Item name="zero_order" value="1" description="F held over the step (the law of sampled_data_compensation)"/>
        <Item name="first_order" value="2" description="F + dF tau: (x, v) at the next point land on the designed error response"/>
        <Item name="second_order" value="3" description="F + dF tau + ddF tau^2/2: the same landing, and x at mid-step on it too"/>
      </Enumeration>
    </SimpleType>
    <SimpleType name="ActuatorModel" description="What the controller assumes between its command and the shuttle">
      <Enumeration>
        <Item name="ideal_force" value="1" description="the force F acts on the shuttle as commanded (the paper's law)"/>
        <Item name="coil" value="2" description="a moving coil driven by the voltage V_cmd (R_coil, L_coil, K_f, V_max): feedback linearization of x, v and the coil current i, relative degree 3"/>
      </Enumeration>
    </SimpleType>
    <SimpleType name="CommandDelay" description="When the actuator applies a voltage the controller outputs at a communication point (the ElectromagneticActuator's command_delay)">
      <Enumeration>
        <Item name="immediate" value="1" description="over the step that starts at that point"/>
        <Item name="one_step" value="2" description="over the step after it (a one-sample computation delay): the controller designs each voltage for the state it predicts one step ahead, through the voltage it gave at the point before"/>
      </Enumeration>
    </SimpleType>
  </TypeDefinitions>

  <LogCategories>
    <Category name="logStatusError" description="calls that returned fmi2Error or fmi2Fatal"/>
    <Category name="logStatusDiscard" description="steps that returned fmi2Discard"/>
    <Category name="logStatusWarning" description="warnings"/>
    <Category name="logCalls" description="every FMI function call"/>
  </LogCategories>

  <DefaultExperiment startTime="0" stopTime="1.5e-4" tolerance="1e-9" stepSize="2e-8"/>

  <ModelVariables>
    <!-- 1 --> <ScalarVariable name="x" valueReference="1" causality="input" variability="continuous" description="measured shuttle displacement (the plant's output x)">
      <Real unit="m" displayUnit="µm" start="0"/></ScalarVariable>
    <!-- 2 --> <ScalarVariable name="v" valueReference="2" causality="input" variability="continuous" description="measured shuttle velocity (the plant's output v)">
      <Real unit="m/s" start="0"/></ScalarVariable>
    <!-- 3 --> <ScalarVariable name="x_ref_in" valueReference="3" causality="input" variability="continuous" description="external shuttle reference position (reference = external)">
      <Real unit="m" displayUnit="µm" start="0"/></ScalarVariable>
    <!-- 4 --> <ScalarVariable name="v_ref_in" valueReference="4" causality="input" variability="continuous" description="external shuttle reference velocity (reference = external)">
      <Real unit="m/s" start="0"/></ScalarVariable>
    <!-- 5 --> <ScalarVariable name="a_ref_in" valueReference="5" causality="input" variability="continuous" description="external shuttle reference acceleration (reference = external)">
      <Real unit="m/s2" start="0"/></ScalarVariable>
    <!-- 6 --> <ScalarVariable name="F" valueReference="30" causality="output" variability="continuous" initial="calculated" description="force command for the plant's input F, held over the next step: from x and v when they were set at this communication point, else from the controller's prediction of them over the last step; the force taken as held over a step is the F first read at its start, else the one output when the step is taken">
      <Real unit="N" displayUnit="µN"/></ScalarVariable>
    <!-- 7 --> <ScalarVariable name="x_ref" valueReference="31" causality="output" variability="continuous" initial="calculated" description="shuttle reference position in force">
      <Real unit="m" displayUnit="µm"/></ScalarVariable>
    <!-- 8 --> <ScalarVariable name="v_ref" valueReference="32" causality="output" variability="continuous" initial="calculated" description="shuttle reference velocity in force">
      <Real unit="m/s"/></ScalarVariable>
    <!-- 9 --> <ScalarVariable name="a_ref" valueReference="33" causality="output" variability="continuous" initial="calculated" description="shuttle reference acceleration in force">
      <Real unit="m/s2"/></ScalarVariable>
    <!-- 10 --> <ScalarVariable name="theta_ref" valueReference="34" causality="output" variability="continuous" initial="calculated" description="crank reference angle">
      <Real unit="rad" displayUnit="deg"/></ScalarVariable>
    <!-- 11 --> <ScalarVariable name="theta" valueReference="35" causality="output" variability="continuous" initial="calculated" description="crank angle of the x the law acts on (the measured x, or its prediction: see F)">
      <Real unit="rad" displayUnit="deg"/></ScalarVariable>
    <!-- 12 --> <ScalarVariable name="e_x" valueReference="36" causality="output" variability="continuous" initial="calculated" description="tracking error x_ref - x">
      <Real unit="m" displayUnit="µm"/></ScalarVariable>
    <!-- 13 --> <ScalarVariable name="e_theta" valueReference="37" causality="output" variability="continuous" initial="calculated" description="crank angle error theta_ref - theta">
      <Real unit="rad" displayUnit="deg"/></ScalarVariable>
    <!-- 14 --> <ScalarVariable name="m" valueReference="10" causality="parameter" variability="fixed" initial="exact" description="shuttle mass (the controller's model of the plant)">
      <Real unit="kg" start="4.025e-12" min="0"/></ScalarVariable>
    <!-- 15 --> <ScalarVariable name="c" valueReference="11" causality="parameter" variability="fixed" initial="exact" description="viscous damping of the shuttle (not in the paper; 1e-7 gives a damping ratio of about 0.014)">
      <Real unit="N.s/m" start="1e-7" min="0"/></ScalarVariable>
    <!-- 16 --> <ScalarVariable name="E" valueReference="12" causality="parameter" variability="fixed" initial="exact" description="Young's modulus (polysilicon)">
      <Real unit="Pa" displayUnit="MPa" start="1.4e11" min="0"/></ScalarVariable>
    <!-- 17 --> <ScalarVariable name="I" valueReference="13" causality="parameter" variability="fixed" initial="exact" description="second moment of area of one beam">
      <Real unit="m4" start="7.1458e-24" min="0"/></ScalarVariable>
    <!-- 18 --> <ScalarVariable name="L" valueReference="14" causality="parameter" variability="fixed" initial="exact" description="length of one cantilever (half of the 250 um arm)">
      <Real unit="m" displayUnit="µm" start="1.25e-4" min="0"/></ScalarVariable>
    <!-- 19 --> <ScalarVariable name="h" valueReference="15" causality="parameter" variability="fixed" initial="exact" description="in-plane beam thickness (for the stress)">
      <Real unit="m" displayUnit="µm" start="3e-6" min="0"/></ScalarVariable>
    <!-- 20 --> <ScalarVariable name="n_series" valueReference="16" causality="parameter" variability="fixed" initial="exact" description="cantilevers in series between frame and shuttle">
      <Integer start="4" min="1"/></ScalarVariable>
    <!-- 21 --> <ScalarVariable name="n_parallel" valueReference="17" causality="parameter" variability="fixed" initial="exact" description="cantilever chains in parallel">
      <Integer start="8" min="1"/></ScalarVariable>
    <!-- 22 --> <ScalarVariable name="stiffness_model" valueReference="18" causality="parameter" variability="fixed" initial="exact" description="load-deflection law: 1 exact, 2 rational_fit, 3 linear">
      <Enumeration declaredType="StiffnessModel" start="1"/></ScalarVariable>
    <!-- 23 --> <ScalarVariable name="r" valueReference="19" causality="parameter" variability="fixed" initial="exact" description="crank length">
      <Real unit="m" displayUnit="µm" start="4e-5" min="0"/></ScalarVariable>
    <!-- 24 --> <ScalarVariable name="l" valueReference="20" causality="parameter" variability="fixed" initial="exact" description="coupler length (not in the paper; 4 r chosen)">
      <Real unit="m" displayUnit="µm" start="1.6e-4" min="0"/></ScalarVariable>
    <!-- 25 --> <ScalarVariable name="theta0" valueReference="21" causality="parameter" variability="fixed" initial="exact" description="crank angle at x = 0 (not in the paper; 30 deg chosen)">
      <Real unit="rad" displayUnit="deg" start="0.5235987755982988" min="0" max="3.141592653589793"/></ScalarVariable>
    <!-- 26 --> <ScalarVariable name="Kp" valueReference="40" causality="parameter" variability="fixed" initial="exact" description="proportional gain: omega_c^2 with omega_c = 2 pi 60 kHz">
      <Real unit="1/s2" start="1.4212230337568676e11" min="0"/></ScalarVariable>
    <!-- 27 --> <ScalarVariable name="Kd" valueReference="41" causality="parameter" variability="fixed" initial="exact" description="derivative gain: 2 zeta omega_c with zeta = 1">
      <Real unit="1/s" start="7.539822368615503e5" min="0"/></ScalarVariable>
    <!-- 28 --> <ScalarVariable name="Ki" valueReference="42" causality="parameter" variability="fixed" initial="exact" description="integral gain (0: the paper's PD); stable for 0 &lt;= Ki &lt; Kp Kd">
      <Real unit="1/s3" start="0" min="0"/></ScalarVariable>
    <!-- 29 --> <ScalarVariable name="F_min" valueReference="43" causality="parameter" variability="fixed" initial="exact" description="lower actuator force limit">
      <Real unit="N" displayUnit="µN" start="-1e-3"/></ScalarVariable>
    <!-- 30 --> <ScalarVariable name="F_max" valueReference="44" causality="parameter" variability="fixed" initial="exact" description="upper actuator force limit">
      <Real unit="N" displayUnit="µN" start="1e-3"/></ScalarVariable>
    <!-- 31 --> <ScalarVariable name="reference" valueReference="45" causality="parameter" variability="fixed" initial="exact" description="where the reference comes from: 1 profile, 2 external inputs">
      <Enumeration declaredType="ReferenceSource" start="1"/></ScalarVariable>
    <!-- 32 --> <ScalarVariable name="profile" valueReference="46" causality="parameter" variability="fixed" initial="exact" description="crank dwell profile: a preset name (case1, case2) or a text in the profile grammar">
      <String start="case1"/></ScalarVariable>
    <!-- 33 --> <ScalarVariable name="sampled_data_compensation" valueReference="47" causality="parameter" variability="fixed" initial="exact" description="true: compensate for the force being held over a step (second order); false: the paper's law at each communication point">
      <Boolean start="true"/></ScalarVariable>
    <!-- 34 --> <ScalarVariable name="T_s" valueReference="48" causality="parameter" variability="fixed" initial="exact" description="step the compensation assumes before the first fmi2DoStep (later: the last step's size)">
      <Real unit="s" start="2e-8" min="0"/></ScalarVariable>
    <!-- 35 --> <ScalarVariable name="profile_duration" valueReference="49" causality="calculatedParameter" variability="fixed" initial="calculated" description="duration of the profile from its start (0 with reference = external): a master's stop time when none is given">
      <Real unit="s"/></ScalarVariable>
    <!-- 36 --> <ScalarVariable name="stiffness_model_int" valueReference="50" causality="parameter" variability="fixed" initial="exact" description="stiffness_model as an Integer, for masters that cannot set an Enumeration (Ecos): the same value, 1 exact, 2 rational_fit, 3 linear; setting either sets both">
      <Integer start="1" min="1" max="3"/></ScalarVariable>
    <!-- 37 --> <ScalarVariable name="reference_int" valueReference="51" causality="parameter" variability="fixed" initial="exact" description="reference as an Integer, for masters that cannot set an Enumeration (Ecos): the same value, 1 profile, 2 external inputs; setting either sets both">
      <Integer start="1" min="1" max="2"/></ScalarVariable>
    <!-- 38 --> <ScalarVariable name="dF" valueReference="38" causality="output" variability="continuous" initial="calculated" description="time derivative of F at this communication point (also fmi2GetRealOutputDerivatives of F, order 1): F + dF tau + ddF tau^2/2 over the next step; 0 with hold = zero_order">
      <Real unit="N/s"/></ScalarVariable>
    <!-- 39 --> <ScalarVariable name="ddF" valueReference="39" causality="output" variability="continuous" initial="calculated" description="second time derivative of F over the next step (also fmi2GetRealOutputDerivatives of F, order 2); 0 unless hold = second_order">
      <Real unit="N/s2"/></ScalarVariable>
    <!-- 40 --> <ScalarVariable name="hold" valueReference="52" causality="parameter" variability="fixed" initial="exact" description="shape of F over a step: 1 zero_order (held), 2 first_order (ramp), 3 second_order (parabola); 2 and 3 need a plant that takes input derivatives (canInterpolateInputs) and a master that passes dF (and ddF)">
      <Enumeration declaredType="InputHold" start="1"/></ScalarVariable>
    <!-- 41 --> <ScalarVariable name="hold_int" valueReference="53" causality="parameter" variability="fixed" initial="exact" description="hold as an Integer, for masters that cannot set an Enumeration (Ecos): the same value, 1 zero_order, 2 first_order, 3 second_order; setting either sets both">
      <Integer start="1" min="1" max="3"/></ScalarVariable>
    <!-- 42 --> <ScalarVariable name="actuator" valueReference="54" causality="parameter" variability="fixed" initial="exact" description="what acts on the shuttle: 1 ideal_force (the force F as commanded, V_cmd 0), 2 coil (a moving coil driven by V_cmd, held over each step; needs hold = zero_order)">
      <Enumeration declaredType="ActuatorModel" start="1"/></ScalarVariable>
    <!-- 43 --> <ScalarVariable name="actuator_int" valueReference="55" causality="parameter" variability="fixed" initial="exact" description="actuator as an Integer, for masters that cannot set an Enumeration (Ecos): the same value, 1 ideal_force, 2 coil; setting either sets both">
      <Integer start="1" min="1" max="2"/></ScalarVariable>
    <!-- 44 --> <ScalarVariable name="R_coil" valueReference="56" causality="parameter" variability="fixed" initial="exact" description="coil resistance (actuator = coil; the controller's model of the ElectromagneticActuator's)">
      <Real unit="Ohm" start="10" min="0"/></ScalarVariable>
    <!-- 45 --> <ScalarVariable name="L_coil" valueReference="57" causality="parameter" variability="fixed" initial="exact" description="coil inductance (actuator = coil; 10 uH: L/R = 1 us)">
      <Real unit="H" displayUnit="µH" start="1e-5" min="0"/></ScalarVariable>
    <!-- 46 --> <ScalarVariable name="K_f" valueReference="58" causality="parameter" variability="fixed" initial="exact" description="force constant F = K_f i and back-EMF constant K_f v (actuator = coil)">
      <Real unit="N/A" start="0.01" min="0"/></ScalarVariable>
    <!-- 47 --> <ScalarVariable name="V_max" valueReference="59" causality="parameter" variability="fixed" initial="exact" description="supply limit: V_cmd stays within +-V_max (actuator = coil)">
      <Real unit="V" start="10" min="0"/></ScalarVariable>
    <!-- 48 --> <ScalarVariable name="i" valueReference="6" causality="input" variability="continuous" description="measured coil current (the actuator's output i; actuator = coil)">
      <Real unit="A" displayUnit="mA" start="0"/></ScalarVariable>
    <!-- 49 --> <ScalarVariable name="V_cmd" valueReference="60" causality="output" variability="continuous" initial="calculated" description="voltage command for the actuator's input V_cmd, held over the next step, within +-V_max (actuator = coil; 0 with ideal_force); taken as held like F: the first F or V_cmd read at a point">
      <Real unit="V"/></ScalarVariable>
    <!-- 50 --> <ScalarVariable name="command_delay" valueReference="61" causality="parameter" variability="fixed" initial="exact" description="when the actuator applies V_cmd (actuator = coil; set it as on the ElectromagneticActuator): 1 immediate, over the next step; 2 one_step, over the step after it, which the controller predicts through (FMI 2.0's calling order is then exact)">
      <Enumeration declaredType="CommandDelay" start="1"/></ScalarVariable>
    <!-- 51 --> <ScalarVariable name="command_delay_int" valueReference="62" causality="parameter" variability="fixed" initial="exact" description="command_delay as an Integer, for masters that cannot set an Enumeration (Ecos): the same value, 1 immediate, 2 one_step; setting either sets both">
      <Integer start="1" min="1" max="2"/></ScalarVariable>
  </ModelVariables>

  <ModelStructure>
    <Outputs>
      <Unknown index="6" dependencies="1 2 3 4 5 48"/>
      <Unknown index="7" dependencies="3"/>
      <Unknown index="8" dependencies="4"/>
      <Unknown index="9" dependencies="5"/>
      <Unknown index="10" dependencies="3"/>
      <Unknown index="11" dependencies="1"/>
      <Unknown index="12" dependencies="1 3"/>
      <Unknown index="13" dependencies="1 3"/>
      <Unknown index="38" dependencies="1 2 3 4 5 48"/>
      <Unknown index="39" dependencies="1 2 3 4 5 48"/>
      <Unknown index="49" dependencies="1 2 3 4 5 48"/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="6" dependencies="1 2 3 4 5 14 15 16 17 18 20 21 22 23 24 25 26 27 28 29 30 31 32 33 34 36 37 40 41 42 43 44 45 46 47 48 50 51"/>
      <Unknown index="7" dependencies="3 14 15 16 17 18 20 21 22 23 24 25 26 27 28 29 30 31 32 33 34 36 37"/>
      <Unknown index="8" dependencies="4 14 15 16 17 18 20 21 22 23 24 25 26 27 28 29 30 31 32 33 34 36 37"/>
      <Unknown index="9" dependencies="5 14 15 16 17 18 20 21 22 23 24 25 26 27 28 29 30 31 32 33 34 36 37"/>
      <Unknown index="10" dependencies="3 14 15 16 17 18 20 21 22 23 24 25 26 27 28 29 30 31 32 33 34 36 37"/>
      <Unknown index="11" dependencies="1 23 24 25"/>
      <Unknown index="12" dependencies="1 3 14 15 16 17 18 20 21 22 23 24 25 26 27 28 29 30 31 32 33 34 36 37"/>
      <Unknown index="13" dependencies="1 3 14 15 16 17 18 20 21 22 23 24 25 26 27 28 29 30 31 32 33 34 36 37"/>
      <Unknown index="35" dependencies="25 31 32 37"/>
      <Unknown index="38" dependencies="1 2 3 4 5 14 15 16 17 18 20 21 22 23 24 25 26 27 28 29 30 31 32 33 34 36 37 40 41 42 43 44 45 46 47 48 50 51"/>
      <Unknown index="39" dependencies="1 2 3 4 5 14 15 16 17 18 20 21 22 23 24 25 26 27 28 29 30 31 32 33 34 36 37 40 41 42 43 44 45 46 47 48 50 51"/>
      <Unknown index="49" dependencies="1 2 3 4 5 14 15 16 17 18 20 21 22 23 24 25 26 27 28 29 30 31 32 33 34 36 37 40 41 42 43 44 45 46 47 48 50 51"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
