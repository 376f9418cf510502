<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="FaultyMass" guid="{flexlambda-test-faulty-mass}"
    description="A point mass driven by a force; from fault_at on (if >= 0) its doStep fails (fault=1), segfaults (2), hangs (3), aborts (4) or exits (5)"
    generationTool="hand-written" variableNamingConvention="flat" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="faulty_mass" canHandleVariableCommunicationStepSize="true"
      canGetAndSetFMUstate="true" canSerializeFMUstate="true">
    <SourceFiles><File name="faulty_mass.c"/></SourceFiles>
  </CoSimulation>
  <UnitDefinitions>
    <Unit name="m"><BaseUnit m="1"/></Unit>
    <Unit name="m/s"><BaseUnit m="1" s="-1"/></Unit>
    <Unit name="N"><BaseUnit kg="1" m="1" s="-2"/></Unit>
    <Unit name="kg"><BaseUnit kg="1"/></Unit>
    <Unit name="s"><BaseUnit s="1"/></Unit>
  </UnitDefinitions>
  <ModelVariables>
    <ScalarVariable name="m" valueReference="0" causality="parameter" variability="fixed" initial="exact"><Real start="1" unit="kg"/></ScalarVariable>
    <ScalarVariable name="x0" valueReference="1" causality="parameter" variability="fixed" initial="exact"><Real start="0" unit="m"/></ScalarVariable>
    <ScalarVariable name="v0" valueReference="2" causality="parameter" variability="fixed" initial="exact"><Real start="0" unit="m/s"/></ScalarVariable>
    <ScalarVariable name="F" valueReference="3" causality="input" variability="continuous"><Real start="0" unit="N"/></ScalarVariable>
    <ScalarVariable name="x" valueReference="4" causality="output" variability="continuous" initial="calculated"><Real unit="m"/></ScalarVariable>
    <ScalarVariable name="v" valueReference="5" causality="output" variability="continuous" initial="calculated"><Real unit="m/s"/></ScalarVariable>
    <ScalarVariable name="fault_at" valueReference="6" causality="parameter" variability="fixed" initial="exact"><Real start="-1" unit="s"/></ScalarVariable>
    <ScalarVariable name="fault" valueReference="0" causality="parameter" variability="fixed" initial="exact"><Integer start="0"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="5" dependencies=""/>
      <Unknown index="6" dependencies=""/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="5" dependencies="2"/>
      <Unknown index="6" dependencies="3"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
