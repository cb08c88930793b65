<?xml version="1.0" encoding="UTF-8"?>
<!-- Source of truth for the ClutchController FMU's interface. build.rs reads this file, checks it,
     derives the GUID from its content (the guid attribute below is a placeholder it replaces) and
     generates the value-reference tables the FMI layer dispatches on. -->
<fmiModelDescription
  fmiVersion="2.0"
  modelName="ClutchController"
  guid="@GUID@"
  description="Dual-mode switched controller (Langjord, Johansen, Bratli, ECC 2009) for an electropneumatic truck clutch actuator with two on/off valves: local backstepping law w1, global law w2, combined on the level set V1 &lt;= eps, with deactivation near the set point. Samples at its own period Ts on the absolute time grid."
  author="clutch-fmu"
  version="@VERSION@"
  generationTool="clutch-fmu build.rs"
  variableNamingConvention="flat"
  numberOfEventIndicators="0">
  <CoSimulation
    modelIdentifier="ClutchController"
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
    <Unit name="1/(m.s)"><BaseUnit m="-1" s="-1"/></Unit>
    <Unit name="s/m"><BaseUnit m="-1" s="1"/></Unit>
    <Unit name="Pa"><BaseUnit kg="1" m="-1" s="-2"/></Unit>
    <Unit name="J"><BaseUnit kg="1" m="2" s="-2"/></Unit>
    <Unit name="J/(kg.K)"><BaseUnit m="2" s="-2" K="-1"/></Unit>
  </UnitDefinitions>
  <LogCategories>
    <Category name="logEvents" description="Mode changes, faults and recoveries, parameter checks"/>
    <Category name="logStatusWarning" description="Calls that returned fmi2Warning"/>
    <Category name="logStatusError" description="Calls that returned fmi2Error (always reported)"/>
    <Category name="logStatusFatal" description="Calls that returned fmi2Fatal (always reported)"/>
    <Category name="logAll" description="Every call into the FMU"/>
  </LogCategories>
  <DefaultExperiment startTime="0" stopTime="3" stepSize="0.001"/>
  <ModelVariables>
    <ScalarVariable name="position_ref" valueReference="1" description="Piston position set point x1* [m]; clamped to [0, stroke] by the controller" causality="input" variability="continuous"><Real unit="m" start="0.01"/></ScalarVariable>
    <ScalarVariable name="position" valueReference="2" description="Measured piston position x1 [m]" causality="input" variability="continuous"><Real unit="m" start="0.01"/></ScalarVariable>
    <ScalarVariable name="pressure" valueReference="3" description="Measured absolute chamber pressure p [Pa]; x3 = p*V(x1) (eq. 15)" causality="input" variability="continuous"><Real unit="Pa" start="416248"/></ScalarVariable>
    <ScalarVariable name="valve_supply" valueReference="200" description="Supply valve open (never together with valve_exhaust)" causality="output" variability="discrete" initial="calculated"><Boolean/></ScalarVariable>
    <ScalarVariable name="valve_exhaust" valueReference="201" description="Exhaust valve open (never together with valve_supply)" causality="output" variability="discrete" initial="calculated"><Boolean/></ScalarVariable>
    <ScalarVariable name="flow_cmd" valueReference="10" description="Commanded mass flow w in {-Umax, 0, +Umax} [kg/s] (eq. 1)" causality="output" variability="discrete" initial="calculated"><Real unit="kg/s"/></ScalarVariable>
    <ScalarVariable name="mode" valueReference="100" description="Active mode: 0 deactivated (w = 0), 1 local law w1, 2 global law w2, 3 fault (safe hold, both valves closed), 4 PWM + PID baseline" causality="output" variability="discrete" initial="calculated"><Integer/></ScalarVariable>
    <ScalarVariable name="V1" valueReference="11" description="Local Lyapunov function V1(z) (eq. 6); mixed units, no single physical unit" causality="output" variability="discrete" initial="calculated"><Real unit="1"/></ScalarVariable>
    <ScalarVariable name="V2" valueReference="12" description="Global Lyapunov function V2(x) (eqs. 12-13, closed form); mixed units" causality="output" variability="discrete" initial="calculated"><Real unit="1"/></ScalarVariable>
    <ScalarVariable name="velocity_est" valueReference="13" description="Piston velocity estimate from the position filter (double pole at -40 rad/s) [m/s]" causality="output" variability="discrete" initial="calculated"><Real unit="m/s"/></ScalarVariable>
    <ScalarVariable name="x3_est" valueReference="14" description="Accumulated air x3 = p*V(x1) from the measurements [J] (eq. 15)" causality="output" variability="discrete" initial="calculated"><Real unit="J"/></ScalarVariable>
    <ScalarVariable name="switch_count" valueReference="101" description="Valve transitions so far (each valve opening or closing counts one)" causality="output" variability="discrete" initial="calculated"><Integer/></ScalarVariable>
    <ScalarVariable name="fault" valueReference="202" description="A sensor or reference fault holds both valves closed" causality="output" variability="discrete" initial="calculated"><Boolean/></ScalarVariable>
    <ScalarVariable name="fault_code" valueReference="102" description="Fault code: 0 none; see documentation/index.html for the others" causality="output" variability="discrete" initial="calculated"><Integer/></ScalarVariable>
    <ScalarVariable name="eps" valueReference="15" description="Level eps(x1*) of the local region Omega1 = {V1 &lt;= eps} at the current set point (the laws' reference: with ref_preview, the previewed x1* on ramps) (eqs. 7-8)" causality="output" variability="discrete" initial="calculated"><Real unit="1"/></ScalarVariable>
    <ScalarVariable name="load_ref" valueReference="16" description="Clutch load fl(x1*) the laws use at the set point (the laws' reference: with ref_preview, the previewed x1* on ramps) [N]: the nominal curve, or the online estimate when adaptive" causality="output" variability="discrete" initial="calculated"><Real unit="N"/></ScalarVariable>
    <ScalarVariable name="learning" valueReference="203" description="The load estimator took the last sample as informative data" causality="output" variability="discrete" initial="calculated"><Boolean/></ScalarVariable>
    <ScalarVariable name="law" valueReference="110" description="Control law: 0 combined (eq. 14), 1 local w1 (eq. 4), 2 global w2 (eq. 10), 3 PWM + PID baseline (the common industrial approach, for comparison)" causality="parameter" variability="fixed" initial="exact"><Integer start="0" min="0" max="3"/></ScalarVariable>
    <ScalarVariable name="deactivation" valueReference="111" description="Deactivation (w = 0 near the set point): 0 none, 1 Lyapunov (V1 &lt;= c1 or V2 &lt;= c2), 2 position (|x1 - x1*| &lt;= band), 3 position with hysteresis (enter within band_enter, leave outside band_leave)" causality="parameter" variability="fixed" initial="exact"><Integer start="3" min="0" max="3"/></ScalarVariable>
    <ScalarVariable name="c1" valueReference="42" description="Lyapunov deactivation threshold on V1 (section IV.A; SI replacement for the paper's 300)" causality="parameter" variability="fixed" initial="exact"><Real unit="1" start="1.76e-3" min="0"/></ScalarVariable>
    <ScalarVariable name="c2" valueReference="43" description="Lyapunov deactivation threshold on V2 (section IV.A; SI replacement for the paper's 20)" causality="parameter" variability="fixed" initial="exact"><Real unit="1" start="0.084" min="0"/></ScalarVariable>
    <ScalarVariable name="band" valueReference="44" description="Position deactivation (deactivation = 2): w = 0 while |x1 - x1*| &lt;= band [m] (section IV.B: 0.04 mm)" causality="parameter" variability="fixed" initial="exact"><Real unit="m" start="4e-5" min="0"/></ScalarVariable>
    <ScalarVariable name="band_enter" valueReference="47" description="Position deactivation with hysteresis (deactivation = 3): the hold is entered once |x1 - x1*| &lt;= band_enter [m]" causality="parameter" variability="fixed" initial="exact"><Real unit="m" start="1e-4" min="0"/></ScalarVariable>
    <ScalarVariable name="band_leave" valueReference="45" description="Position deactivation with hysteresis: the hold is left once |x1 - x1*| &gt; band_leave [m] (at least band_enter)" causality="parameter" variability="fixed" initial="exact"><Real unit="m" start="1.8e-4" min="0"/></ScalarVariable>
    <ScalarVariable name="min_dwell" valueReference="46" description="Minimum time a valve state is held before the next change [s]; 0 = off" causality="parameter" variability="fixed" initial="exact"><Real unit="s" start="0" min="0"/></ScalarVariable>
    <ScalarVariable name="velocity_pole" valueReference="48" description="Double pole of the velocity filter v = s*a^2/(s+a)^2 * x1 [1/s] (section IV.A: 40 rad/s)" causality="parameter" variability="fixed" initial="exact"><Real unit="1/s" start="40" min="0"/></ScalarVariable>
    <ScalarVariable name="pos_margin" valueReference="49" description="Sensor plausibility: the position must lie in [-pos_margin, stroke + pos_margin] [m]" causality="parameter" variability="fixed" initial="exact"><Real unit="m" start="1e-3" min="0"/></ScalarVariable>
    <ScalarVariable name="p_min" valueReference="50" description="Sensor plausibility: lowest believable absolute pressure [Pa]" causality="parameter" variability="fixed" initial="exact"><Real unit="Pa" start="50000"/></ScalarVariable>
    <ScalarVariable name="p_max" valueReference="51" description="Sensor plausibility: highest believable absolute pressure [Pa]" causality="parameter" variability="fixed" initial="exact"><Real unit="Pa" start="1200000"/></ScalarVariable>
    <ScalarVariable name="valve_dead_time" valueReference="52" description="Valve dead time the stuck-sensor detector allows for [s] (section IV.A: about 1 ms)" causality="parameter" variability="fixed" initial="exact"><Real unit="s" start="0.001" min="0"/></ScalarVariable>
    <ScalarVariable name="stuck_samples" valueReference="112" description="Stuck-sensor detector: samples of bit-identical pressure (or position, away from the end stops) with a valve open before a fault; 0 = off" causality="parameter" variability="fixed" initial="exact"><Integer start="20" min="0"/></ScalarVariable>
    <ScalarVariable name="recovery_samples" valueReference="113" description="Consecutive good samples before a fault hold is left" causality="parameter" variability="fixed" initial="exact"><Integer start="10" min="1"/></ScalarVariable>
    <ScalarVariable name="max_position_jump" valueReference="60" description="Sensor plausibility: a position change of more than this in one sample is a spike (fault) [m]; 0 = off" causality="parameter" variability="fixed" initial="exact"><Real unit="m" start="1e-3" min="0"/></ScalarVariable>
    <ScalarVariable name="max_pressure_jump" valueReference="61" description="Sensor plausibility: a pressure change of more than this in one sample is a spike (fault) [Pa]; 0 = off" causality="parameter" variability="fixed" initial="exact"><Real unit="Pa" start="100000" min="0"/></ScalarVariable>
    <ScalarVariable name="stop_margin" valueReference="62" description="Stuck-position detector: not evaluated within this distance of an end stop [m]" causality="parameter" variability="fixed" initial="exact"><Real unit="m" start="5e-4" min="0"/></ScalarVariable>
    <ScalarVariable name="nan_is_sensor_fault" valueReference="207" description="If true, NaN or Inf set into position or pressure is accepted (fmi2Warning) and handled as a sensor fault: valves held closed until the signal recovers. If false (default), such a value is refused with fmi2Error" causality="parameter" variability="fixed" initial="exact"><Boolean start="false"/></ScalarVariable>
    <ScalarVariable name="adaptive" valueReference="204" description="The adaptive controller: learns the clutch load online (at rest and in steady motion) and uses it in x3*, z3, s and V2, with a set-point integral action, a boundary layer and the noise and pulse handling it was tuned with. Setting this alone gives the tuned controller: the advanced parameters (adapt_*, boundary_layer*, x3_average, x3_track, rest_predict, ramp_band_scale, correction_pulse, sp_memory) start at their tuned values and act only while this is true. false = the paper's laws exactly" causality="parameter" variability="fixed" initial="exact"><Boolean start="false"/></ScalarVariable>
    <ScalarVariable name="adapt_gain" valueReference="53" description="Advanced, acts only with adaptive = true: load estimator gain per informative sample, in (0, 1]" causality="parameter" variability="fixed" initial="exact"><Real unit="1" start="0.1" min="0" max="1"/></ScalarVariable>
    <ScalarVariable name="adapt_moving" valueReference="205" description="Advanced, acts only with adaptive = true: the load estimator also learns in steady motion (fl = A*(p - P0) - D*x2)" causality="parameter" variability="fixed" initial="exact"><Boolean start="true"/></ScalarVariable>
    <ScalarVariable name="adapt_integral" valueReference="208" description="Advanced, acts only with adaptive = true: bounded integral action on the load at the set point, learnt from where the piston comes to rest in a hold" causality="parameter" variability="fixed" initial="exact"><Boolean start="true"/></ScalarVariable>
    <ScalarVariable name="adapt_integral_period" valueReference="63" description="Advanced, acts only with adaptive = true: integral action: time between two corrections while the piston rests off the set point [s]" causality="parameter" variability="fixed" initial="exact"><Real unit="s" start="0.025" min="0"/></ScalarVariable>
    <ScalarVariable name="boundary_layer" valueReference="54" description="Advanced, acts only with adaptive = true: boundary layer on the switching function: the valves close when |s| or |z3| is below this [J]; 0 = off" causality="parameter" variability="fixed" initial="exact"><Real unit="J" start="0.3" min="0"/></ScalarVariable>
    <ScalarVariable name="boundary_layer_leave" valueReference="55" description="Advanced, acts only with adaptive = true: boundary layer hysteresis: the valves reopen when |s| or |z3| exceeds this [J]; 0 = same as boundary_layer" causality="parameter" variability="fixed" initial="exact"><Real unit="J" start="0.6" min="0"/></ScalarVariable>
    <ScalarVariable name="x3_average" valueReference="206" description="Advanced, acts only with adaptive = true: with the valves closed, the laws use the mean of x3 = p*V since they closed (x3 is constant then, eq. 2): rejects pressure noise" causality="parameter" variability="fixed" initial="exact"><Boolean start="true"/></ScalarVariable>
    <ScalarVariable name="pwm_period" valueReference="56" description="PWM period of the PWM + PID baseline (law 3) [s]" causality="parameter" variability="fixed" initial="exact"><Real unit="s" start="0.01" min="0"/></ScalarVariable>
    <ScalarVariable name="pid_kp" valueReference="57" description="PWM + PID baseline: proportional gain, duty per metre of position error [1/m]" causality="parameter" variability="fixed" initial="exact"><Real unit="1/m" start="1000" min="0"/></ScalarVariable>
    <ScalarVariable name="pid_ki" valueReference="58" description="PWM + PID baseline: integral gain [1/(m.s)]" causality="parameter" variability="fixed" initial="exact"><Real unit="1/(m.s)" start="0" min="0"/></ScalarVariable>
    <ScalarVariable name="pid_kd" valueReference="59" description="PWM + PID baseline: derivative gain on the velocity estimate [s/m]" causality="parameter" variability="fixed" initial="exact"><Real unit="s/m" start="10" min="0"/></ScalarVariable>
    <ScalarVariable name="Ts" valueReference="20" description="Sample period [s] (section IV.A: 1 ms)" causality="parameter" variability="fixed" initial="exact"><Real unit="s" start="0.001" min="1e-6" max="1"/></ScalarVariable>
    <ScalarVariable name="delta" valueReference="21" description="Enlargement of the local region: Omega1 inside {|a(z)| &lt;= R*T0*Umax*delta} (eqs. 7-8 and section IV.B); 1 is the paper's literal region" causality="parameter" variability="fixed" initial="exact"><Real unit="1" start="300" min="0"/></ScalarVariable>
    <ScalarVariable name="k" valueReference="22" description="Backstepping gain k (eq. 5); the appendix's '382/10' read as 38^2/10 (reading I4)" causality="parameter" variability="fixed" initial="exact"><Real unit="1/s" start="144.4" min="0"/></ScalarVariable>
    <ScalarVariable name="b" valueReference="23" description="Backstepping parameter b (eq. 9)" causality="parameter" variability="fixed" initial="exact"><Real unit="1/s" start="10" min="0"/></ScalarVariable>
    <ScalarVariable name="alpha1" valueReference="24" description="Weight of z1 in V1 (eq. 6)" causality="parameter" variability="fixed" initial="exact"><Real unit="1" start="400" min="0"/></ScalarVariable>
    <ScalarVariable name="beta1" valueReference="25" description="Weight of z2 in V1 (eq. 6)" causality="parameter" variability="fixed" initial="exact"><Real unit="1" start="0.000675" min="0"/></ScalarVariable>
    <ScalarVariable name="lambda1" valueReference="26" description="Weight of z3 in V1 (eq. 6)" causality="parameter" variability="fixed" initial="exact"><Real unit="1" start="0.01" min="0"/></ScalarVariable>
    <ScalarVariable name="alpha2" valueReference="27" description="Weight of the position term in V2 (eq. 12); stability needs alpha2/lambda2 &lt;= 3.839" causality="parameter" variability="fixed" initial="exact"><Real unit="1" start="3.839" min="0"/></ScalarVariable>
    <ScalarVariable name="beta2" valueReference="28" description="Weight of x2 in V2 (eq. 12); the closed form needs beta2 = alpha2" causality="parameter" variability="fixed" initial="exact"><Real unit="1" start="3.839" min="0"/></ScalarVariable>
    <ScalarVariable name="lambda2" valueReference="29" description="Weight of x3 error in V2 and s (eqs. 11-12)" causality="parameter" variability="fixed" initial="exact"><Real unit="1" start="1" min="0"/></ScalarVariable>
    <ScalarVariable name="A" valueReference="30" description="Actuator piston area, as the controller assumes [m2] (appendix)" causality="parameter" variability="fixed" initial="exact"><Real unit="m2" start="0.0123" min="0"/></ScalarVariable>
    <ScalarVariable name="P0" valueReference="31" description="Ambient pressure [Pa] (appendix)" causality="parameter" variability="fixed" initial="exact"><Real unit="Pa" start="109500" min="0"/></ScalarVariable>
    <ScalarVariable name="T0" valueReference="32" description="Air temperature [K] (appendix)" causality="parameter" variability="fixed" initial="exact"><Real unit="K" start="293" min="0"/></ScalarVariable>
    <ScalarVariable name="R" valueReference="33" description="Gas constant of air [J/(kg.K)] (appendix)" causality="parameter" variability="fixed" initial="exact"><Real unit="J/(kg.K)" start="288" min="0"/></ScalarVariable>
    <ScalarVariable name="M" valueReference="34" description="Piston mass [kg] (appendix)" causality="parameter" variability="fixed" initial="exact"><Real unit="kg" start="10" min="0"/></ScalarVariable>
    <ScalarVariable name="D" valueReference="35" description="Viscous damping [N.s/m] (appendix)" causality="parameter" variability="fixed" initial="exact"><Real unit="N.s/m" start="2000" min="0"/></ScalarVariable>
    <ScalarVariable name="Kl" valueReference="36" description="Clutch load term Kl of fl = Kl*(1 - exp(-Ll*x1)) - Ml*x1 [N] (eq. 17), as the controller assumes" causality="parameter" variability="fixed" initial="exact"><Real unit="N" start="4000"/></ScalarVariable>
    <ScalarVariable name="Ll" valueReference="37" description="Clutch load term Ll [1/m] (eq. 17), as the controller assumes" causality="parameter" variability="fixed" initial="exact"><Real unit="1/m" start="500"/></ScalarVariable>
    <ScalarVariable name="Ml" valueReference="38" description="Clutch load term Ml [N/m] (eq. 17), as the controller assumes" causality="parameter" variability="fixed" initial="exact"><Real unit="N/m" start="20000"/></ScalarVariable>
    <ScalarVariable name="V0" valueReference="39" description="Chamber volume at x1 = 0 [m3] (appendix)" causality="parameter" variability="fixed" initial="exact"><Real unit="m3" start="0.000148" min="0"/></ScalarVariable>
    <ScalarVariable name="Umax" valueReference="40" description="Valve mass flow capacity [kg/s] (eq. 1, appendix)" causality="parameter" variability="fixed" initial="exact"><Real unit="kg/s" start="0.003" min="0"/></ScalarVariable>
    <ScalarVariable name="stroke" valueReference="41" description="Piston stroke [m]: the set point is clamped to [0, stroke]" causality="parameter" variability="fixed" initial="exact"><Real unit="m" start="0.025" min="0"/></ScalarVariable>
    <ScalarVariable name="precision" valueReference="114" description="Float type the controller computes in: 0 double (f64), 1 single (f32, the arithmetic of the Cortex-M4F ECU firmware, which then makes the same decisions bit for bit)" causality="parameter" variability="fixed" initial="exact"><Integer start="0" min="0" max="1"/></ScalarVariable>
    <ScalarVariable name="adapt_move_v_max" valueReference="64" description="Advanced, acts only with adaptive = true: steady-motion learning (adapt_moving): largest |velocity estimate| at which a sample with one valve state held long enough updates the load estimate [m/s]" causality="parameter" variability="fixed" initial="exact"><Real unit="m/s" start="0.1" min="0"/></ScalarVariable>
    <ScalarVariable name="adapt_param" valueReference="209" description="Advanced, acts only with adaptive = true: load estimator: also fit three smooth basis functions of the whole stroke (weighted least squares with forgetting) to every learning sample; the knots learn what the fit leaves" causality="parameter" variability="fixed" initial="exact"><Boolean start="true"/></ScalarVariable>
    <ScalarVariable name="adapt_forget" valueReference="65" description="Advanced, acts only with adaptive = true: load estimator (adapt_param): forgetting factor of the parametric fit per learning sample, in (0, 1]" causality="parameter" variability="fixed" initial="exact"><Real unit="1" start="0.9995" min="0" max="1"/></ScalarVariable>
    <ScalarVariable name="adapt_stop_tol" valueReference="66" description="Advanced, acts only with adaptive = true: load estimator: a rest counts as at an end stop only within this distance of it [m]; rests further in learn as free rests" causality="parameter" variability="fixed" initial="exact"><Real unit="m" start="5e-05" min="0"/></ScalarVariable>
    <ScalarVariable name="ramp_band_scale" valueReference="67" description="Advanced, acts only with adaptive = true: hysteresis rule: factor on band_enter and band_leave while the set point moves (a ramp), in (0, 1]" causality="parameter" variability="fixed" initial="exact"><Real unit="1" start="0.5" min="0" max="1"/></ScalarVariable>
    <ScalarVariable name="rest_predict" valueReference="210" description="Advanced, acts only with adaptive = true: position rules: while the valves are closed (longer than the dead time) and the piston still moves, judge its predicted closed-valve rest position (where x3 = x3*) instead of its position" causality="parameter" variability="fixed" initial="exact"><Boolean start="true"/></ScalarVariable>
    <ScalarVariable name="adapt_integral_force" valueReference="211" description="Advanced, acts only with adaptive = true: integral action: step the set-point load to the force measured at the rest position, A*(x3/V(x1) - P0), carried to the set point along the estimated load slope, instead of the rest stiffness times the offset" causality="parameter" variability="fixed" initial="exact"><Boolean start="true"/></ScalarVariable>
    <ScalarVariable name="correction_pulse" valueReference="212" description="Advanced, acts only with adaptive = true: a valve opening from a closed-valve hold with the predicted rest within 1 mm of the set point is held open for the samples that move the averaged x3 to x3* at the choked valve flow, then closed (needs rest_predict)" causality="parameter" variability="fixed" initial="exact"><Boolean start="true"/></ScalarVariable>
    <ScalarVariable name="sp_memory" valueReference="214" description="Advanced, acts only with adaptive = true: (with adapt_integral) remember the load estimate at the last 4 set points where the piston rested, when each hold ends, and start the set-point integral offset from it when a later step of the set point lands within 20 um of one" causality="parameter" variability="fixed" initial="exact"><Boolean start="true"/></ScalarVariable>
    <ScalarVariable name="x3_track" valueReference="216" description="Advanced, acts only with adaptive = true: while one valve has been open longer than the dead time, the laws take x3 from a straight line fitted (exponentially weighted, about 16 samples) to this opening's measured x3 instead of the newest sample, so the closing decision at the end of a move is not taken on pressure noise" causality="parameter" variability="fixed" initial="exact"><Boolean start="true"/></ScalarVariable>
    <ScalarVariable name="position_ref_preview" valueReference="4" description="Reference preview: the piston position set point x1* [m] at ref_preview ahead of this instant; used only when ref_preview &gt; 0, and then only while x1* moves by ramp steps" causality="input" variability="continuous"><Real unit="m" start="0.01"/></ScalarVariable>
    <ScalarVariable name="ref_preview" valueReference="68" description="Reference preview horizon [s] (rounded up to whole samples; 0 = off): while x1* moves by ramp steps (at most 50 um per 1 ms sample) the laws track position_ref_preview, at most this many ramp steps ahead and in the ramp's direction, so the ramp's end is reached this much earlier and the hold after it starts settled; a step inside the horizon is not anticipated (the laws' reference waits at the last ramp point shown). Needs position_ref_preview connected and a communication step of Ts (a held x1* is a staircase, not a ramp); 0.03 measured best with the adaptive controller" causality="parameter" variability="fixed" initial="exact"><Real unit="s" start="0" min="0"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="4" dependencies=""/>
      <Unknown index="5" dependencies=""/>
      <Unknown index="6" dependencies=""/>
      <Unknown index="7" dependencies=""/>
      <Unknown index="8" dependencies=""/>
      <Unknown index="9" dependencies=""/>
      <Unknown index="10" dependencies=""/>
      <Unknown index="11" dependencies=""/>
      <Unknown index="12" dependencies=""/>
      <Unknown index="13" dependencies=""/>
      <Unknown index="14" dependencies=""/>
      <Unknown index="15" dependencies=""/>
      <Unknown index="16" dependencies=""/>
      <Unknown index="17" dependencies=""/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="4"/>
      <Unknown index="5"/>
      <Unknown index="6"/>
      <Unknown index="7"/>
      <Unknown index="8"/>
      <Unknown index="9"/>
      <Unknown index="10"/>
      <Unknown index="11"/>
      <Unknown index="12"/>
      <Unknown index="13"/>
      <Unknown index="14"/>
      <Unknown index="15"/>
      <Unknown index="16"/>
      <Unknown index="17"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
