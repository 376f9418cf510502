<?xml version="1.0" encoding="UTF-8"?>
<!-- How to build the binary from these sources (FMI 2.0.4 adopts FMI 3.0's build description).
     The FMI 2 headers come from the importing tool, as the standard says. -->
<fmiBuildDescription fmiVersion="3.0">
  <BuildConfiguration modelIdentifier="LuGreFriction" description="C99 shared library">
    <SourceFileSet language="C99">
      <SourceFile name="fmi2_lugre.c"/>
      <SourceFile name="lugre.c"/>
    </SourceFileSet>
    <Library name="m" description="libm (exp, expm1, copysign) on POSIX systems"/>
  </BuildConfiguration>
</fmiBuildDescription>
