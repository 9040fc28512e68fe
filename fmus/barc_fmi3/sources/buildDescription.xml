<?xml version="1.0" encoding="UTF-8"?>
<fmiBuildDescription fmiVersion="3.0">
  <!-- barc.c is fmus/barc/sources/barc.c (a symbolic link in the repository): one model, two FMI front ends -->
  <BuildConfiguration modelIdentifier="BARC_FMI3" description="The BARC model behind the FMI 3.0 front end">
    <SourceFileSet language="C99">
      <SourceFile name="barc.c"/>
      <SourceFile name="slave.c"/>
      <SourceFile name="fmi3_slave.c"/>
    </SourceFileSet>
  </BuildConfiguration>
</fmiBuildDescription>
