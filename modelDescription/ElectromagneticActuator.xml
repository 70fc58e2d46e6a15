<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription
  fmiVersion="2.0"
  modelName="ElectromagneticActuator"
  guid="{4211ffd8-4861-902a-2ec0-8444461efffe}"
  description="Moving-coil (Lorentz) actuator for the compliant mechanism's shuttle: V = R i + L di/dt + K_f v, F = K_f i, supply limits +-V_max; driven by a voltage command or by a current amplifier"
  generationTool="compliant_fmu (Rust)"
  version="0.1.0"
  variableNamingConvention="flat"
  numberOfEventIndicators="0">

  <ModelExchange
    modelIdentifier="ElectromagneticActuator"
    needsExecutionTool="false"
    completedIntegratorStepNotNeeded="true"
    canBeInstantiatedOnlyOncePerProcess="false"
    canNotUseMemoryManagementFunctions="true"
    canGetAndSetFMUstate="true"
    canSerializeFMUstate="true"
    providesDirectionalDerivative="false"/>

  <CoSimulation
    modelIdentifier="ElectromagneticActuator"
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
    <Unit name="V"><BaseUnit kg="1" m="2" s="-3" A="-1"/><DisplayUnit name="mV" factor="1e3"/></Unit>
    <Unit name="A"><BaseUnit A="1"/><DisplayUnit name="mA" factor="1e3"/></Unit>
    <Unit name="N"><BaseUnit kg="1" m="1" s="-2"/><DisplayUnit name="µN" factor="1e6"/></Unit>
    <Unit name="W"><BaseUnit kg="1" m="2" s="-3"/><DisplayUnit name="mW" factor="1e3"/></Unit>
    <Unit name="m/s"><BaseUnit m="1" s="-1"/></Unit>
    <Unit name="Ohm"><BaseUnit kg="1" m="2" s="-3" A="-2"/></Unit>
    <Unit name="H"><BaseUnit kg="1" m="2" s="-2" A="-2"/><DisplayUnit name="µH" factor="1e6"/></Unit>
    <Unit name="N/A"><BaseUnit kg="1" m="1" s="-2" A="-1"/></Unit>
    <Unit name="Hz"><BaseUnit s="-1"/><DisplayUnit name="MHz" factor="1e-6"/></Unit>
    <Unit name="A/s"><BaseUnit A="1" s="-1"/></Unit>
  </UnitDefinitions>

  <TypeDefinitions>
    <SimpleType name="Drive" description="What drives the coil">
      <Enumeration>
        <Item name="current_amplifier" value="1" description="a current amplifier takes F_cmd (current F_cmd / K_f) with its own current loop of bandwidth amplifier_bandwidth, within +-V_max"/>
        <Item name="voltage" value="2" description="the voltage V_cmd is applied, clamped to +-V_max"/>
      </Enumeration>
    </SimpleType>
    <SimpleType name="CommandDelay" description="When a command set at a communication point starts to drive the coil">
      <Enumeration>
        <Item name="immediate" value="1" description="over the step that starts at that point"/>
        <Item name="one_step" value="2" description="over the step after it, as a digital controller with a one-sample computation delay (a double-buffered DAC loaded at each sample) applies it; the first step is driven by the first command"/>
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
    <!-- 1 --> <ScalarVariable name="V_cmd" valueReference="1" causality="input" variability="continuous" description="voltage command (drive = voltage), held over each step">
      <Real unit="V" start="0"/></ScalarVariable>
    <!-- 2 --> <ScalarVariable name="F_cmd" valueReference="2" causality="input" variability="continuous" description="force command (drive = current_amplifier): the amplifier's current command is F_cmd / K_f; held over each step">
      <Real unit="N" displayUnit="µN" start="0"/></ScalarVariable>
    <!-- 3 --> <ScalarVariable name="v" valueReference="3" causality="input" variability="continuous" description="shuttle velocity (the plant's output v), for the back-EMF K_f v; held over each step">
      <Real unit="m/s" start="0"/></ScalarVariable>
    <!-- 4 --> <ScalarVariable name="F" valueReference="30" causality="output" variability="continuous" initial="calculated" description="force on the shuttle, K_f i (for the plant's input F); depends on no input directly: the current is a state; its first two time derivatives (fmi2GetRealOutputDerivatives) are those over the next step: of the inputs as set (command_delay = immediate), or of the command set at the previous point and v as set (one_step)">
      <Real unit="N" displayUnit="µN"/></ScalarVariable>
    <!-- 5 --> <ScalarVariable name="i" valueReference="31" causality="output" variability="continuous" initial="calculated" description="coil current (the state; in Model Exchange the continuous state, starting at i0)">
      <Real unit="A" displayUnit="mA"/></ScalarVariable>
    <!-- 6 --> <ScalarVariable name="V" valueReference="32" causality="output" variability="continuous" initial="calculated" description="voltage applied to the coil at this point, after the supply limits">
      <Real unit="V"/></ScalarVariable>
    <!-- 7 --> <ScalarVariable name="P" valueReference="33" causality="output" variability="continuous" initial="calculated" description="electrical power V i taken from the supply at this point">
      <Real unit="W" displayUnit="mW"/></ScalarVariable>
    <!-- 8 --> <ScalarVariable name="R_coil" valueReference="10" causality="parameter" variability="fixed" initial="exact" description="coil resistance (10 Ohm: 1 mN takes 0.1 A and 0.1 W)">
      <Real unit="Ohm" start="10" min="0"/></ScalarVariable>
    <!-- 9 --> <ScalarVariable name="L_coil" valueReference="11" causality="parameter" variability="fixed" initial="exact" description="coil inductance (10 uH: L/R = 1 us)">
      <Real unit="H" displayUnit="µH" start="1e-5" min="0"/></ScalarVariable>
    <!-- 10 --> <ScalarVariable name="K_f" valueReference="12" causality="parameter" variability="fixed" initial="exact" description="force constant, F = K_f i, and back-EMF constant, K_f v (0.01 N/A: 0.2 V at 20 m/s)">
      <Real unit="N/A" start="0.01" min="0"/></ScalarVariable>
    <!-- 11 --> <ScalarVariable name="V_max" valueReference="13" causality="parameter" variability="fixed" initial="exact" description="supply limit: the applied voltage stays within +-V_max">
      <Real unit="V" start="10" min="0"/></ScalarVariable>
    <!-- 12 --> <ScalarVariable name="amplifier_bandwidth" valueReference="14" causality="parameter" variability="fixed" initial="exact" description="bandwidth of the current amplifier's loop (drive = current_amplifier): di/dt = 2 pi amplifier_bandwidth (F_cmd / K_f - i) within the limits">
      <Real unit="Hz" displayUnit="MHz" start="1e6" min="0"/></ScalarVariable>
    <!-- 13 --> <ScalarVariable name="i0" valueReference="15" causality="parameter" variability="fixed" initial="exact" description="initial coil current">
      <Real unit="A" displayUnit="mA" start="0"/></ScalarVariable>
    <!-- 14 --> <ScalarVariable name="drive" valueReference="16" causality="parameter" variability="fixed" initial="exact" description="what drives the coil: 1 current_amplifier (F_cmd), 2 voltage (V_cmd)">
      <Enumeration declaredType="Drive" start="1"/></ScalarVariable>
    <!-- 15 --> <ScalarVariable name="drive_int" valueReference="17" causality="parameter" variability="fixed" initial="exact" description="drive as an Integer, for masters that cannot set an Enumeration (Ecos): the same value, 1 current_amplifier, 2 voltage; setting either sets both">
      <Integer start="1" min="1" max="2"/></ScalarVariable>
    <!-- 16 --> <ScalarVariable name="command_delay" valueReference="18" causality="parameter" variability="fixed" initial="exact" description="when a command (V_cmd or F_cmd) set at a communication point drives the coil: 1 immediate (over the next step), 2 one_step (over the step after it: the outputs and their derivatives at a point then depend on no input set there, which makes a loop exact in FMI 2.0's calling order)">
      <Enumeration declaredType="CommandDelay" start="1"/></ScalarVariable>
    <!-- 17 --> <ScalarVariable name="command_delay_int" valueReference="19" causality="parameter" variability="fixed" initial="exact" description="command_delay as an Integer, for masters that cannot set an Enumeration (Ecos): the same value, 1 immediate, 2 one_step; setting either sets both">
      <Integer start="1" min="1" max="2"/></ScalarVariable>
    <!-- 18 --> <ScalarVariable name="der(i)" valueReference="34" causality="local" variability="continuous" initial="calculated" description="state derivative di/dt = (V - R_coil i - K_f v) / L_coil, V the applied voltage (Model Exchange: the commands act at once, whatever command_delay says, and V_cmd, F_cmd and v are continuous inputs)">
      <Real unit="A/s" derivative="5"/></ScalarVariable>
  </ModelVariables>

  <ModelStructure>
    <Outputs>
      <Unknown index="4" dependencies=""/>
      <Unknown index="5" dependencies=""/>
      <Unknown index="6" dependencies="1 2 3"/>
      <Unknown index="7" dependencies="1 2 3"/>
    </Outputs>
    <Derivatives>
      <Unknown index="18" dependencies="1 2 3 5"/>
    </Derivatives>
    <InitialUnknowns>
      <Unknown index="4" dependencies="10 13"/>
      <Unknown index="5" dependencies="13"/>
      <Unknown index="6" dependencies="1 2 3 8 9 10 11 12 13 14 15 16 17"/>
      <Unknown index="7" dependencies="1 2 3 8 9 10 11 12 13 14 15 16 17"/>
      <Unknown index="18" dependencies="1 2 3 8 9 10 11 12 13 14 15"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
