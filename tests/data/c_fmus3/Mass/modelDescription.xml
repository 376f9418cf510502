<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="Mass" instantiationToken="{flexlambda-test-mass-fmi3}"
    description="A point mass driven by a force; fails on purpose after fail_at, asks to terminate at terminate_at (if >= 0); integration: exact or explicit Euler"
    generationTool="hand-written" variableNamingConvention="flat">
  <CoSimulation modelIdentifier="mass3" canHandleVariableCommunicationStepSize="true"
      canGetAndSetFMUState="true" canSerializeFMUState="true" hasEventMode="false"/>
  <UnitDefinitions>
    <Unit name="s"><BaseUnit s="1"/></Unit>
    <Unit name="kg"><BaseUnit kg="1"/></Unit>
    <Unit name="m"><BaseUnit m="1"/></Unit>
    <Unit name="m/s"><BaseUnit m="1" s="-1"/></Unit>
    <Unit name="N"><BaseUnit kg="1" m="1" s="-2"/></Unit>
  </UnitDefinitions>
  <TypeDefinitions>
    <EnumerationType name="Integration">
      <Item name="exact" value="1" description="the held force integrated exactly"/>
      <Item name="explicit_euler" value="2"/>
    </EnumerationType>
  </TypeDefinitions>
  <LogCategories>
    <Category name="logStatusError" description="why a call returned fmi3Error"/>
  </LogCategories>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous" unit="s"/>
    <Float64 name="m" valueReference="1" causality="parameter" variability="fixed" start="1" unit="kg"/>
    <Float64 name="x0" valueReference="2" causality="parameter" variability="fixed" start="0" unit="m"/>
    <Float64 name="v0" valueReference="3" causality="parameter" variability="fixed" start="0" unit="m/s"/>
    <Float64 name="F" valueReference="4" causality="input" variability="continuous" start="0" unit="N"/>
    <Float64 name="x" valueReference="5" causality="output" variability="continuous" initial="calculated" unit="m"/>
    <Float64 name="v" valueReference="6" causality="output" variability="continuous" initial="calculated" unit="m/s"/>
    <Float64 name="fail_at" valueReference="7" causality="parameter" variability="fixed" start="-1" unit="s"/>
    <Float64 name="terminate_at" valueReference="8" causality="parameter" variability="fixed" start="-1" unit="s"/>
    <Enumeration name="integration" valueReference="9" declaredType="Integration" causality="parameter" variability="fixed" start="1"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="5" dependencies=""/>
    <Output valueReference="6" dependencies=""/>
    <InitialUnknown valueReference="5" dependencies="2"/>
    <InitialUnknown valueReference="6" dependencies="3"/>
  </ModelStructure>
</fmiModelDescription>
