<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="SpringDamper" guid="{flexlambda-test-spring-damper}"
    description="F1 = -k (x1 - x2 - l0) - d (v1 - v2), F2 = -F1"
    generationTool="hand-written" variableNamingConvention="flat" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="spring_damper" canHandleVariableCommunicationStepSize="true"
      canGetAndSetFMUstate="true" canSerializeFMUstate="true">
    <SourceFiles><File name="spring_damper.c"/></SourceFiles>
  </CoSimulation>
  <UnitDefinitions>
    <Unit name="m"><BaseUnit m="1"/></Unit>
    <Unit name="m/s"><BaseUnit m="1" s="-1"/></Unit>
    <Unit name="N"><BaseUnit kg="1" m="1" s="-2"/></Unit>
    <Unit name="N/m"><BaseUnit kg="1" s="-2"/></Unit>
    <Unit name="N.s/m"><BaseUnit kg="1" s="-1"/></Unit>
  </UnitDefinitions>
  <ModelVariables>
    <ScalarVariable name="k" valueReference="0" causality="parameter" variability="fixed" initial="exact"><Real start="1" unit="N/m"/></ScalarVariable>
    <ScalarVariable name="d" valueReference="1" causality="parameter" variability="fixed" initial="exact"><Real start="0" unit="N.s/m"/></ScalarVariable>
    <ScalarVariable name="x1" valueReference="2" causality="input" variability="continuous"><Real start="0" unit="m"/></ScalarVariable>
    <ScalarVariable name="v1" valueReference="3" causality="input" variability="continuous"><Real start="0" unit="m/s"/></ScalarVariable>
    <ScalarVariable name="x2" valueReference="4" causality="input" variability="continuous"><Real start="0" unit="m"/></ScalarVariable>
    <ScalarVariable name="v2" valueReference="5" causality="input" variability="continuous"><Real start="0" unit="m/s"/></ScalarVariable>
    <ScalarVariable name="F1" valueReference="6" causality="output" variability="continuous" initial="calculated"><Real unit="N"/></ScalarVariable>
    <ScalarVariable name="F2" valueReference="7" causality="output" variability="continuous" initial="calculated"><Real unit="N"/></ScalarVariable>
    <ScalarVariable name="l0" valueReference="8" causality="parameter" variability="fixed" initial="exact"><Real start="0" unit="m"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="7" dependencies="1 2 3 4 5 6 9"/>
      <Unknown index="8" dependencies="1 2 3 4 5 6 9"/>
    </Outputs>
  </ModelStructure>
</fmiModelDescription>
