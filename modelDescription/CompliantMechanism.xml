<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription
  fmiVersion="2.0"
  modelName="CompliantMechanism"
  guid="{551cc4e7-d8d8-5fdf-0ec3-738d12301e44}"
  description="MEMS compliant folded-beam (double parallel arm) suspension with exact elastica stiffness, lumped mass-damper shuttle and slider-crank output (Tekes, Sonmez, Guvenc, Mech. Mach. Theory 45 (2010))"
  generationTool="compliant_fmu (Rust)"
  version="0.1.0"
  variableNamingConvention="flat"
  numberOfEventIndicators="0">

  <ModelExchange
    modelIdentifier="CompliantMechanism"
    needsExecutionTool="false"
    completedIntegratorStepNotNeeded="false"
    canBeInstantiatedOnlyOncePerProcess="false"
    canNotUseMemoryManagementFunctions="true"
    canGetAndSetFMUstate="true"
    canSerializeFMUstate="true"
    providesDirectionalDerivative="true"/>

  <CoSimulation
    modelIdentifier="CompliantMechanism"
    needsExecutionTool="false"
    canHandleVariableCommunicationStepSize="true"
    canInterpolateInputs="true"
    maxOutputDerivativeOrder="0"
    canRunAsynchronuously="false"
    canBeInstantiatedOnlyOncePerProcess="false"
    canNotUseMemoryManagementFunctions="true"
    canGetAndSetFMUstate="true"
    canSerializeFMUstate="true"
    providesDirectionalDerivative="true"/>

  <UnitDefinitions>
    <Unit name="m"><BaseUnit m="1"/><DisplayUnit name="µm" factor="1e6"/></Unit>
    <Unit name="m/s"><BaseUnit m="1" s="-1"/></Unit>
    <Unit name="m/s2"><BaseUnit m="1" s="-2"/></Unit>
    <Unit name="rad"><BaseUnit rad="1"/><DisplayUnit name="deg" factor="57.29577951308232"/></Unit>
    <Unit name="N"><BaseUnit kg="1" m="1" s="-2"/><DisplayUnit name="µN" factor="1e6"/></Unit>
    <Unit name="Pa"><BaseUnit kg="1" m="-1" s="-2"/><DisplayUnit name="MPa" factor="1e-6"/></Unit>
    <Unit name="kg"><BaseUnit kg="1"/></Unit>
    <Unit name="N.s/m"><BaseUnit kg="1" s="-1"/></Unit>
    <Unit name="m4"><BaseUnit m="4"/></Unit>
    <Unit name="1"><BaseUnit/></Unit>
  </UnitDefinitions>

  <TypeDefinitions>
    <SimpleType name="StiffnessModel" description="Which load-deflection law of one cantilever the suspension uses">
      <Enumeration>
        <Item name="exact" value="1" description="exact inextensible elastica (elliptic integrals)"/>
        <Item name="rational_fit" value="2" description="the paper's rational fit, Eq. 12 (pole near u = 0.92)"/>
        <Item name="linear" value="3" description="small-deflection beam theory, p = 3u"/>
      </Enumeration>
    </SimpleType>
  </TypeDefinitions>

  <LogCategories>
    <Category name="logStatusError" description="calls that returned fmi2Error or fmi2Fatal"/>
    <Category name="logStatusDiscard" description="steps that returned fmi2Discard"/>
    <Category name="logStatusWarning" description="warnings, e.g. bending stress beyond sigma_ult"/>
    <Category name="logCalls" description="every FMI function call"/>
  </LogCategories>

  <DefaultExperiment startTime="0" stopTime="1e-4" tolerance="1e-9" stepSize="2e-8"/>

  <ModelVariables>
    <!-- 1 --> <ScalarVariable name="F" valueReference="1" causality="input" variability="continuous" description="actuator force on the shuttle; in Co-Simulation its derivatives of orders 1 and 2 (fmi2SetRealInputDerivatives) at a communication point make it F + dF tau + ddF tau^2/2 over the next step, integrated exactly; they apply to that step only (zero again after fmi2DoStep)">
      <Real unit="N" displayUnit="µN" start="0"/></ScalarVariable>
    <!-- 2 --> <ScalarVariable name="x" valueReference="2" causality="output" variability="continuous" initial="calculated" description="shuttle displacement from the unloaded position">
      <Real unit="m" displayUnit="µm"/></ScalarVariable>
    <!-- 3 --> <ScalarVariable name="v" valueReference="3" causality="output" variability="continuous" initial="calculated" description="shuttle velocity">
      <Real unit="m/s"/></ScalarVariable>
    <!-- 4 --> <ScalarVariable name="theta" valueReference="4" causality="output" variability="continuous" initial="calculated" description="crank angle from top dead centre, in [0, pi]">
      <Real unit="rad" displayUnit="deg"/></ScalarVariable>
    <!-- 5 --> <ScalarVariable name="F_spring" valueReference="5" causality="output" variability="continuous" initial="calculated" description="suspension restoring force k_NF(x)">
      <Real unit="N" displayUnit="µN"/></ScalarVariable>
    <!-- 6 --> <ScalarVariable name="u_beam" valueReference="6" causality="output" variability="continuous" initial="calculated" description="normalized deflection dy/L of one cantilever">
      <Real unit="1"/></ScalarVariable>
    <!-- 7 --> <ScalarVariable name="sigma" valueReference="7" causality="output" variability="continuous" initial="calculated" description="peak bending stress at the cantilever clamp (Eq. 34)">
      <Real unit="Pa" displayUnit="MPa"/></ScalarVariable>
    <!-- 8 --> <ScalarVariable name="m" valueReference="10" causality="parameter" variability="fixed" initial="exact" description="shuttle mass">
      <Real unit="kg" start="4.025e-12" min="0"/></ScalarVariable>
    <!-- 9 --> <ScalarVariable name="c" valueReference="11" causality="parameter" variability="fixed" initial="exact" description="viscous damping of the shuttle (not in the paper; 1e-7 gives a damping ratio of about 0.014; refused beyond a damping ratio of 1e4)">
      <Real unit="N.s/m" start="1e-7" min="0"/></ScalarVariable>
    <!-- 10 --> <ScalarVariable name="E" valueReference="12" causality="parameter" variability="fixed" initial="exact" description="Young's modulus (polysilicon)">
      <Real unit="Pa" displayUnit="MPa" start="1.4e11" min="0"/></ScalarVariable>
    <!-- 11 --> <ScalarVariable name="I" valueReference="13" causality="parameter" variability="fixed" initial="exact" description="second moment of area of one beam">
      <Real unit="m4" start="7.1458e-24" min="0"/></ScalarVariable>
    <!-- 12 --> <ScalarVariable name="L" valueReference="14" causality="parameter" variability="fixed" initial="exact" description="length of one cantilever (half of the 250 um arm)">
      <Real unit="m" displayUnit="µm" start="1.25e-4" min="0"/></ScalarVariable>
    <!-- 13 --> <ScalarVariable name="h" valueReference="15" causality="parameter" variability="fixed" initial="exact" description="in-plane beam thickness (for the stress)">
      <Real unit="m" displayUnit="µm" start="3e-6" min="0"/></ScalarVariable>
    <!-- 14 --> <ScalarVariable name="n_series" valueReference="16" causality="parameter" variability="fixed" initial="exact" description="cantilevers in series between frame and shuttle">
      <Integer start="4" min="1"/></ScalarVariable>
    <!-- 15 --> <ScalarVariable name="n_parallel" valueReference="17" causality="parameter" variability="fixed" initial="exact" description="cantilever chains in parallel">
      <Integer start="8" min="1"/></ScalarVariable>
    <!-- 16 --> <ScalarVariable name="stiffness_model" valueReference="18" causality="parameter" variability="fixed" initial="exact" description="load-deflection law: 1 exact, 2 rational_fit, 3 linear">
      <Enumeration declaredType="StiffnessModel" start="1"/></ScalarVariable>
    <!-- 17 --> <ScalarVariable name="r" valueReference="19" causality="parameter" variability="fixed" initial="exact" description="crank length">
      <Real unit="m" displayUnit="µm" start="4e-5" min="0"/></ScalarVariable>
    <!-- 18 --> <ScalarVariable name="l" valueReference="20" causality="parameter" variability="fixed" initial="exact" description="coupler length (not in the paper; 4 r chosen)">
      <Real unit="m" displayUnit="µm" start="1.6e-4" min="0"/></ScalarVariable>
    <!-- 19 --> <ScalarVariable name="theta0" valueReference="21" causality="parameter" variability="fixed" initial="exact" description="crank angle at x = 0 (not in the paper; 30 deg chosen)">
      <Real unit="rad" displayUnit="deg" start="0.5235987755982988" min="0" max="3.141592653589793"/></ScalarVariable>
    <!-- 20 --> <ScalarVariable name="x0" valueReference="22" causality="parameter" variability="fixed" initial="exact" description="initial shuttle displacement">
      <Real unit="m" displayUnit="µm" start="0"/></ScalarVariable>
    <!-- 21 --> <ScalarVariable name="v0" valueReference="23" causality="parameter" variability="fixed" initial="exact" description="initial shuttle velocity">
      <Real unit="m/s" start="0"/></ScalarVariable>
    <!-- 22 --> <ScalarVariable name="sigma_ult" valueReference="24" causality="parameter" variability="fixed" initial="exact" description="ultimate tensile strength (polysilicon); a warning is logged beyond it">
      <Real unit="Pa" displayUnit="MPa" start="9.3e8" min="0"/></ScalarVariable>
    <!-- 23 --> <ScalarVariable name="der(x)" valueReference="8" causality="local" variability="continuous" initial="calculated" description="state derivative dx/dt = v (Model Exchange)">
      <Real unit="m/s" derivative="2"/></ScalarVariable>
    <!-- 24 --> <ScalarVariable name="der(v)" valueReference="9" causality="local" variability="continuous" initial="calculated" description="state derivative dv/dt = (F - c v - F_spring(x)) / m (Model Exchange)">
      <Real unit="m/s2" derivative="3"/></ScalarVariable>
    <!-- 25 --> <ScalarVariable name="stiffness_model_int" valueReference="25" causality="parameter" variability="fixed" initial="exact" description="stiffness_model as an Integer, for masters that cannot set an Enumeration (Ecos): the same value, 1 exact, 2 rational_fit, 3 linear; setting either sets both">
      <Integer start="1" min="1" max="3"/></ScalarVariable>
  </ModelVariables>

  <ModelStructure>
    <Outputs>
      <Unknown index="2" dependencies="2"/>
      <Unknown index="3" dependencies="3"/>
      <Unknown index="4" dependencies="2"/>
      <Unknown index="5" dependencies="2"/>
      <Unknown index="6" dependencies="2"/>
      <Unknown index="7" dependencies="2"/>
    </Outputs>
    <Derivatives>
      <Unknown index="23" dependencies="3"/>
      <Unknown index="24" dependencies="1 2 3"/>
    </Derivatives>
    <InitialUnknowns>
      <Unknown index="2" dependencies="20"/>
      <Unknown index="3" dependencies="21"/>
      <Unknown index="4" dependencies="17 18 19 20"/>
      <Unknown index="5" dependencies="10 11 12 14 15 16 20 25"/>
      <Unknown index="6" dependencies="12 14 20"/>
      <Unknown index="7" dependencies="10 12 13 14 16 20 25"/>
      <Unknown index="23" dependencies="21"/>
      <Unknown index="24" dependencies="1 8 9 10 11 12 14 15 16 20 21 25"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
