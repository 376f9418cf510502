<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="SpringDamper" instantiationToken="{flexlambda-test-spring-damper-fmi3}"
    description="F1 = -k (x1 - x2 - l0) - d (v1 - v2), F2 = -F1"
    generationTool="hand-written" variableNamingConvention="flat">
  <CoSimulation modelIdentifier="spring_damper3" canHandleVariableCommunicationStepSize="true"
      canGetAndSetFMUState="true" canSerializeFMUState="true" hasEventMode="false"/>
  <UnitDefinitions>
    <Unit name="s"><BaseUnit s="1"/></Unit>
    <Unit name="m"><BaseUnit m="1"/></Unit>
    <Unit name="m/s"><BaseUnit m="1" s="-1"/></Unit>
    <Unit name="N"><BaseUnit kg="1" m="1" s="-2"/></Unit>
    <Unit name="N/m"><BaseUnit kg="1" s="-2"/></Unit>
    <Unit name="N.s/m"><BaseUnit kg="1" s="-1"/></Unit>
  </UnitDefinitions>
  <LogCategories>
    <Category name="logStatusError" description="why a call returned fmi3Error"/>
  </LogCategories>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous" unit="s"/>
    <Float64 name="k" valueReference="1" causality="parameter" variability="fixed" start="1" unit="N/m"/>
    <Float64 name="d" valueReference="2" causality="parameter" variability="fixed" start="0" unit="N.s/m"/>
    <Float64 name="l0" valueReference="3" causality="parameter" variability="fixed" start="0" unit="m"/>
    <Float64 name="x1" valueReference="4" causality="input" variability="continuous" start="0" unit="m"/>
    <Float64 name="v1" valueReference="5" causality="input" variability="continuous" start="0" unit="m/s"/>
    <Float64 name="x2" valueReference="6" causality="input" variability="continuous" start="0" unit="m"/>
    <Float64 name="v2" valueReference="7" causality="input" variability="continuous" start="0" unit="m/s"/>
    <Float64 name="F1" valueReference="8" causality="output" variability="continuous" initial="calculated" unit="N"/>
    <Float64 name="F2" valueReference="9" causality="output" variability="continuous" initial="calculated" unit="N"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="8" dependencies="4 5 6 7"/>
    <Output valueReference="9" dependencies="4 5 6 7"/>
    <InitialUnknown valueReference="8" dependencies="1 2 3 4 5 6 7"/>
    <InitialUnknown valueReference="9" dependencies="1 2 3 4 5 6 7"/>
  </ModelStructure>
</fmiModelDescription>
