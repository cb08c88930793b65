<?xml version="1.0" encoding="UTF-8"?>
<!-- Source of truth for the ClutchActuator FMU's interface. build.rs reads this file, checks it,
     derives the GUID from its content (the guid attribute below is a placeholder it replaces) and
     generates the value-reference tables the FMI layer dispatches on. -->
<fmiModelDescription
  fmiVersion="2.0"
  modelName="ClutchActuator"
  guid="@GUID@"
  description="Electropneumatic truck clutch actuator: piston on the clutch load, chamber air, two on/off valves (supply from PS, exhaust to ambient) with dead time, end stops, optional friction and sensor models. Ideal variant is eq. 2 of Langjord et al. (ECC 2009); the orifice variant uses compressible flow. Integrated accurately across any communication step."
  author="clutch-fmu"
  version="@VERSION@"
  generationTool="clutch-fmu build.rs"
  variableNamingConvention="flat"
  numberOfEventIndicators="4">
  <ModelExchange
    modelIdentifier="ClutchActuator"
    needsExecutionTool="false"
    completedIntegratorStepNotNeeded="true"
    canBeInstantiatedOnlyOncePerProcess="false"
    canNotUseMemoryManagementFunctions="true"
    canGetAndSetFMUstate="true"
    canSerializeFMUstate="true"
    providesDirectionalDerivative="false"/>
  <CoSimulation
    modelIdentifier="ClutchActuator"
    needsExecutionTool="false"
    canHandleVariableCommunicationStepSize="true"
    canInterpolateInputs="false"
    maxOutputDerivativeOrder="0"
    canRunAsynchronuously="false"
    canBeInstantiatedOnlyOncePerProcess="false"
    canNotUseMemoryManagementFunctions="true"
    canGetAndSetFMUstate="true"
    canSerializeFMUstate="true"
    providesDirectionalDerivative="false"/>
  <UnitDefinitions>
    <Unit name="1"/>
    <Unit name="1/s"><BaseUnit s="-1"/></Unit>
    <Unit name="m"><BaseUnit m="1"/></Unit>
    <Unit name="m/s"><BaseUnit m="1" s="-1"/></Unit>
    <Unit name="m/s2"><BaseUnit m="1" s="-2"/></Unit>
    <Unit name="m2"><BaseUnit m="2"/></Unit>
    <Unit name="m3"><BaseUnit m="3"/></Unit>
    <Unit name="s"><BaseUnit s="1"/></Unit>
    <Unit name="kg"><BaseUnit kg="1"/></Unit>
    <Unit name="kg/s"><BaseUnit kg="1" s="-1"/></Unit>
    <Unit name="K"><BaseUnit K="1"/></Unit>
    <Unit name="N"><BaseUnit kg="1" m="1" s="-2"/></Unit>
    <Unit name="N/m"><BaseUnit kg="1" s="-2"/></Unit>
    <Unit name="N.s/m"><BaseUnit kg="1" s="-1"/></Unit>
    <Unit name="1/m"><BaseUnit m="-1"/></Unit>
    <Unit name="Pa"><BaseUnit kg="1" m="-1" s="-2"/></Unit>
    <Unit name="J"><BaseUnit kg="1" m="2" s="-2"/></Unit>
    <Unit name="W"><BaseUnit kg="1" m="2" s="-3"/></Unit>
    <Unit name="J/(kg.K)"><BaseUnit m="2" s="-2" K="-1"/></Unit>
  </UnitDefinitions>
  <LogCategories>
    <Category name="logEvents" description="End-stop contacts, valve events, parameter checks"/>
    <Category name="logStatusWarning" description="Calls that returned fmi2Warning"/>
    <Category name="logStatusError" description="Calls that returned fmi2Error (always reported)"/>
    <Category name="logStatusFatal" description="Calls that returned fmi2Fatal (always reported)"/>
    <Category name="logAll" description="Every call into the FMU"/>
  </LogCategories>
  <DefaultExperiment startTime="0" stopTime="3" stepSize="0.001"/>
  <!-- The event indicators, in the order of the vector fmi2GetEventIndicators fills (FMI 2.0 has
       no element for them; the FMI 3.0 description lists them as ModelStructure/EventIndicator). -->
  <VendorAnnotations>
    <Tool name="clutch-fmu">
      <EventIndicators>
        <EventIndicator name="z_lower_stop"/>
        <EventIndicator name="z_upper_stop"/>
        <EventIndicator name="z_reversal"/>
        <EventIndicator name="z_release"/>
      </EventIndicators>
    </Tool>
  </VendorAnnotations>
  <ModelVariables>
    <ScalarVariable name="valve_supply" valueReference="200" description="Supply valve command: open connects the chamber to the supply PS (effective after valve_delay)" causality="input" variability="discrete"><Boolean start="false"/></ScalarVariable>
    <ScalarVariable name="valve_exhaust" valueReference="201" description="Exhaust valve command: open vents the chamber to ambient P0 (effective after valve_delay)" causality="input" variability="discrete"><Boolean start="false"/></ScalarVariable>
    <ScalarVariable name="position" valueReference="1" description="Piston position as the sensor reports it (quantisation and noise applied if set) [m]" causality="output" variability="continuous" initial="calculated"><Real unit="m"/></ScalarVariable>
    <ScalarVariable name="velocity" valueReference="2" description="Piston velocity x2 [m/s]: continuous state, x1' (reset to 0 at an end stop or a velocity reversal)" causality="output" variability="continuous" initial="calculated"><Real unit="m/s" derivative="8" reinit="true"/></ScalarVariable>
    <ScalarVariable name="pressure" valueReference="3" description="Absolute chamber pressure as the sensor reports it (noise applied if set) [Pa]" causality="output" variability="continuous" initial="calculated"><Real unit="Pa"/></ScalarVariable>
    <ScalarVariable name="x3" valueReference="4" description="Accumulated air x3 = p*V = m*R*T0 [J] (eq. 2): continuous state" causality="output" variability="continuous" initial="calculated"><Real unit="J"/></ScalarVariable>
    <ScalarVariable name="mass_flow" valueReference="5" description="Net mass flow into the chamber [kg/s] (x3' = R*T0*mass_flow)" causality="output" variability="continuous" initial="calculated"><Real unit="kg/s"/></ScalarVariable>
    <ScalarVariable name="position_true" valueReference="6" description="True piston position x1 [m]: continuous state (set to the stop when the piston reaches one)" causality="output" variability="continuous" initial="calculated"><Real unit="m" reinit="true"/></ScalarVariable>
    <ScalarVariable name="pressure_true" valueReference="7" description="True absolute chamber pressure x3/V(x1) [Pa]" causality="output" variability="continuous" initial="calculated"><Real unit="Pa"/></ScalarVariable>
    <ScalarVariable name="A" valueReference="20" description="Actuator piston area [m2] (appendix)" causality="parameter" variability="fixed" initial="exact"><Real unit="m2" start="0.0123" min="0"/></ScalarVariable>
    <ScalarVariable name="P0" valueReference="21" description="Ambient pressure [Pa] (appendix)" causality="parameter" variability="fixed" initial="exact"><Real unit="Pa" start="109500" min="0"/></ScalarVariable>
    <ScalarVariable name="T0" valueReference="22" description="Air temperature, isothermal chamber [K] (appendix)" causality="parameter" variability="fixed" initial="exact"><Real unit="K" start="293" min="0"/></ScalarVariable>
    <ScalarVariable name="R" valueReference="23" description="Gas constant of air [J/(kg.K)] (appendix)" causality="parameter" variability="fixed" initial="exact"><Real unit="J/(kg.K)" start="288" min="0"/></ScalarVariable>
    <ScalarVariable name="M" valueReference="24" description="Piston mass [kg] (appendix)" causality="parameter" variability="fixed" initial="exact"><Real unit="kg" start="10" min="0"/></ScalarVariable>
    <ScalarVariable name="D" valueReference="25" description="Viscous damping [N.s/m] (appendix)" causality="parameter" variability="fixed" initial="exact"><Real unit="N.s/m" start="2000" min="0"/></ScalarVariable>
    <ScalarVariable name="Kl" valueReference="26" description="True clutch load term Kl of fl = Kl*(1 - exp(-Ll*x1)) - Ml*x1 [N] (eq. 17)" causality="parameter" variability="fixed" initial="exact"><Real unit="N" start="4000"/></ScalarVariable>
    <ScalarVariable name="Ll" valueReference="27" description="True clutch load term Ll [1/m] (eq. 17)" causality="parameter" variability="fixed" initial="exact"><Real unit="1/m" start="500"/></ScalarVariable>
    <ScalarVariable name="Ml" valueReference="28" description="True clutch load term Ml [N/m] (eq. 17)" causality="parameter" variability="fixed" initial="exact"><Real unit="N/m" start="20000"/></ScalarVariable>
    <ScalarVariable name="V0" valueReference="29" description="Chamber volume at x1 = 0 [m3] (appendix)" causality="parameter" variability="fixed" initial="exact"><Real unit="m3" start="0.000148" min="0"/></ScalarVariable>
    <ScalarVariable name="Umax" valueReference="30" description="Valve flow of the ideal model (eq. 1) [kg/s] (appendix)" causality="parameter" variability="fixed" initial="exact"><Real unit="kg/s" start="0.003" min="0"/></ScalarVariable>
    <ScalarVariable name="PS" valueReference="31" description="Supply pressure, absolute [Pa] (appendix)" causality="parameter" variability="fixed" initial="exact"><Real unit="Pa" start="950000" min="0"/></ScalarVariable>
    <ScalarVariable name="stroke" valueReference="32" description="Stroke: inelastic end stops at 0 and here [m]" causality="parameter" variability="fixed" initial="exact"><Real unit="m" start="0.025" min="0"/></ScalarVariable>
    <ScalarVariable name="valve_delay" valueReference="33" description="Valve dead time between a command and its effect [s] (section IV.A: about 1 ms)" causality="parameter" variability="fixed" initial="exact"><Real unit="s" start="0.001" min="0"/></ScalarVariable>
    <ScalarVariable name="valve_open_time" valueReference="34" description="Opening time of a valve, linear ramp of the opening [s]; 0 = instantaneous" causality="parameter" variability="fixed" initial="exact"><Real unit="s" start="0" min="0"/></ScalarVariable>
    <ScalarVariable name="valve_close_time" valueReference="35" description="Closing time of a valve, linear ramp [s]; 0 = instantaneous" causality="parameter" variability="fixed" initial="exact"><Real unit="s" start="0" min="0"/></ScalarVariable>
    <ScalarVariable name="supply_capacity" valueReference="36" description="Supply valve capacity: its choked mass flow from upstream PS [kg/s] (orifice model)" causality="parameter" variability="fixed" initial="exact"><Real unit="kg/s" start="0.003" min="0"/></ScalarVariable>
    <ScalarVariable name="exhaust_capacity" valueReference="37" description="Exhaust valve capacity: its choked mass flow at upstream pressure PS [kg/s] (orifice model)" causality="parameter" variability="fixed" initial="exact"><Real unit="kg/s" start="0.003" min="0"/></ScalarVariable>
    <ScalarVariable name="position_start" valueReference="38" description="Start position; the piston starts at rest there, the pressure follows from the equilibrium [m]" causality="parameter" variability="fixed" initial="exact"><Real unit="m" start="0.01" min="0"/></ScalarVariable>
    <ScalarVariable name="coulomb_friction" valueReference="39" description="Coulomb (sliding) friction force on top of D [N]; 0 = off" causality="parameter" variability="fixed" initial="exact"><Real unit="N" start="0" min="0"/></ScalarVariable>
    <ScalarVariable name="static_friction" valueReference="40" description="Static (breakaway) friction force [N]; at least coulomb_friction when friction is on" causality="parameter" variability="fixed" initial="exact"><Real unit="N" start="0" min="0"/></ScalarVariable>
    <ScalarVariable name="position_quantum" valueReference="41" description="Position sensor resolution [m]; 0 = none" causality="parameter" variability="fixed" initial="exact"><Real unit="m" start="0" min="0"/></ScalarVariable>
    <ScalarVariable name="position_noise" valueReference="42" description="Position sensor noise, RMS [m]" causality="parameter" variability="fixed" initial="exact"><Real unit="m" start="0" min="0"/></ScalarVariable>
    <ScalarVariable name="pressure_noise" valueReference="43" description="Pressure sensor noise, RMS [Pa]" causality="parameter" variability="fixed" initial="exact"><Real unit="Pa" start="0" min="0"/></ScalarVariable>
    <ScalarVariable name="sensor_period" valueReference="44" description="Sensor sample period: noise is redrawn once per period [s]" causality="parameter" variability="fixed" initial="exact"><Real unit="s" start="0.001" min="0"/></ScalarVariable>
    <ScalarVariable name="tolerance" valueReference="45" description="Integrator error tolerance per step (adaptive Dormand-Prince 5(4)), relative to the stroke, the stroke per 10 ms and PS*V(stroke); in 1e-12 ... 1e-3" causality="parameter" variability="fixed" initial="exact"><Real unit="1" start="1e-9" min="1e-12" max="1e-3"/></ScalarVariable>
    <ScalarVariable name="flow_model" valueReference="110" description="Valve flow model: 0 ideal (w = +/-Umax, eq. 2), 1 compressible orifice flow" causality="parameter" variability="fixed" initial="exact"><Integer start="1" min="0" max="1"/></ScalarVariable>
    <ScalarVariable name="noise_seed" valueReference="111" description="Seed of the sensor noise (reproducible)" causality="parameter" variability="fixed" initial="exact"><Integer start="0" min="0"/></ScalarVariable>
    <ScalarVariable name="der_x2" valueReference="8" description="Piston acceleration x2' [m/s2] (eq. 2; 0 while the piston is held at a stop or by stiction)" causality="local" variability="continuous" initial="calculated"><Real unit="m/s2" derivative="4"/></ScalarVariable>
    <ScalarVariable name="der_x3" valueReference="9" description="x3' = R*T0*mass_flow [W] (eq. 2)" causality="local" variability="continuous" initial="calculated"><Real unit="W" derivative="6"/></ScalarVariable>
    <ScalarVariable name="z_lower_stop" valueReference="10" description="Event indicator: x1 while moving freely (the piston reaches the lower stop where it turns negative), else 1 [m]" causality="local" variability="continuous" initial="calculated"><Real unit="m"/></ScalarVariable>
    <ScalarVariable name="z_upper_stop" valueReference="11" description="Event indicator: stroke - x1 while moving freely (the upper stop), else 1 [m]" causality="local" variability="continuous" initial="calculated"><Real unit="m"/></ScalarVariable>
    <ScalarVariable name="z_reversal" valueReference="12" description="Event indicator: x2 in the sliding direction while moving with Coulomb friction (the velocity reverses where it turns negative), else 1 [m/s]" causality="local" variability="continuous" initial="calculated"><Real unit="m/s"/></ScalarVariable>
    <ScalarVariable name="z_release" valueReference="13" description="Event indicator: static_friction minus the net force away from the stop (or its magnitude when stuck) while held (the piston is released where it turns negative), else 1 [N]" causality="local" variability="continuous" initial="calculated"><Real unit="N"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <!-- No output depends on an input (no direct feedthrough); in Model Exchange they depend on
         the states x1 (index 8), x2 (4) and x3 (6). -->
    <Outputs>
      <Unknown index="3" dependencies="8"/>
      <Unknown index="4" dependencies="4"/>
      <Unknown index="5" dependencies="6 8"/>
      <Unknown index="6" dependencies="6"/>
      <Unknown index="7" dependencies="6 8"/>
      <Unknown index="8" dependencies="8"/>
      <Unknown index="9" dependencies="6 8"/>
    </Outputs>
    <!-- The order of the state vector: x1, x2, x3. -->
    <Derivatives>
      <Unknown index="4" dependencies="4"/>
      <Unknown index="38" dependencies="4 6 8"/>
      <Unknown index="39" dependencies="6 8"/>
    </Derivatives>
    <InitialUnknowns>
      <Unknown index="3"/>
      <Unknown index="4"/>
      <Unknown index="5"/>
      <Unknown index="6"/>
      <Unknown index="7"/>
      <Unknown index="8"/>
      <Unknown index="9"/>
      <Unknown index="38"/>
      <Unknown index="39"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
