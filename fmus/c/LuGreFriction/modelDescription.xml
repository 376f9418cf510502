<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription
  fmiVersion="2.0"
  modelName="LuGreFriction"
  guid="{f84f829d-73c7-4fc9-9f44-1dde5ee94562}"
  description="LuGre friction (Olsson et al. 1998) of two prismatic drives. The bristle states are advanced exactly for the velocities held over a step; after a step the outputs are the mean force on each cart over that step (before the first step, the instantaneous force)."
  generationTool="flexlambda (hand-written C)"
  variableNamingConvention="flat"
  numberOfEventIndicators="0">

  <CoSimulation
    modelIdentifier="LuGreFriction"
    canHandleVariableCommunicationStepSize="true"
    canInterpolateInputs="false"
    maxOutputDerivativeOrder="0"
    canGetAndSetFMUstate="true"
    canSerializeFMUstate="true"
    providesDirectionalDerivative="false">
    <SourceFiles>
      <File name="fmi2_lugre.c"/>
      <File name="lugre.c"/>
    </SourceFiles>
  </CoSimulation>

  <UnitDefinitions>
    <Unit name="m"><BaseUnit m="1"/></Unit>
    <Unit name="m/s"><BaseUnit m="1" s="-1"/></Unit>
    <Unit name="N"><BaseUnit kg="1" m="1" s="-2"/></Unit>
    <Unit name="N/m"><BaseUnit kg="1" s="-2"/></Unit>
    <Unit name="N.s/m"><BaseUnit kg="1" s="-1"/></Unit>
  </UnitDefinitions>

  <LogCategories>
    <Category name="logStatusError" description="errors, always reported"/>
  </LogCategories>

  <DefaultExperiment startTime="0" stopTime="0.9" stepSize="0.001"/>

  <ModelVariables>
    <!-- index 1 --> <ScalarVariable name="v1" valueReference="1" causality="input" variability="continuous"
                      description="velocity of drive 1, held over a step">
      <Real unit="m/s" start="0"/></ScalarVariable>
    <!-- index 2 --> <ScalarVariable name="v2" valueReference="2" causality="input" variability="continuous"
                      description="velocity of drive 2, held over a step">
      <Real unit="m/s" start="0"/></ScalarVariable>
    <!-- index 3 --> <ScalarVariable name="F_fric1" valueReference="3" causality="output" variability="continuous"
                      initial="calculated" description="friction force on cart 1 (opposing the motion), mean over the last step">
      <Real unit="N"/></ScalarVariable>
    <!-- index 4 --> <ScalarVariable name="F_fric2" valueReference="4" causality="output" variability="continuous"
                      initial="calculated" description="friction force on cart 2 (opposing the motion), mean over the last step">
      <Real unit="N"/></ScalarVariable>
    <!-- index 5 --> <ScalarVariable name="sigma0" valueReference="5" causality="parameter" variability="fixed"
                      initial="exact" description="bristle stiffness">
      <Real unit="N/m" start="1e5" min="0"/></ScalarVariable>
    <!-- index 6 --> <ScalarVariable name="sigma1" valueReference="6" causality="parameter" variability="fixed"
                      initial="exact" description="bristle damping">
      <Real unit="N.s/m" start="300" min="0"/></ScalarVariable>
    <!-- index 7 --> <ScalarVariable name="sigma2" valueReference="7" causality="parameter" variability="fixed"
                      initial="exact" description="viscous friction coefficient">
      <Real unit="N.s/m" start="15" min="0"/></ScalarVariable>
    <!-- index 8 --> <ScalarVariable name="Fc" valueReference="8" causality="parameter" variability="fixed"
                      initial="exact" description="Coulomb friction force">
      <Real unit="N" start="8" min="0"/></ScalarVariable>
    <!-- index 9 --> <ScalarVariable name="Fs" valueReference="9" causality="parameter" variability="fixed"
                      initial="exact" description="static (stiction) force, at least Fc">
      <Real unit="N" start="12" min="0"/></ScalarVariable>
    <!-- index 10 --> <ScalarVariable name="vs" valueReference="10" causality="parameter" variability="fixed"
                      initial="exact" description="Stribeck velocity">
      <Real unit="m/s" start="0.01" min="0"/></ScalarVariable>
    <!-- index 11 --> <ScalarVariable name="enabled" valueReference="11" causality="parameter" variability="fixed"
                      initial="exact" description="false: no friction (zero force)">
      <Boolean start="true"/></ScalarVariable>
    <!-- index 12 --> <ScalarVariable name="z1" valueReference="12" causality="local" variability="continuous"
                      initial="calculated" description="bristle deflection of drive 1">
      <Real unit="m"/></ScalarVariable>
    <!-- index 13 --> <ScalarVariable name="z2" valueReference="13" causality="local" variability="continuous"
                      initial="calculated" description="bristle deflection of drive 2">
      <Real unit="m"/></ScalarVariable>
  </ModelVariables>

  <ModelStructure>
    <!-- In step mode the outputs are the means over the step just taken: no direct feedthrough. -->
    <Outputs>
      <Unknown index="3" dependencies=""/>
      <Unknown index="4" dependencies=""/>
    </Outputs>
    <!-- Before the first step they are the instantaneous force, which depends on the input. -->
    <InitialUnknowns>
      <Unknown index="3" dependencies="1 5 6 7 8 9 10 11"/>
      <Unknown index="4" dependencies="2 5 6 7 8 9 10 11"/>
    </InitialUnknowns>
  </ModelStructure>

</fmiModelDescription>
