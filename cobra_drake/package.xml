<?xml version="1.0"?>
<package format="2">
  <!-- Lets Drake resolve package://cobra_drake/models/sdf/cobra.sdf to this folder. -->
  <name>cobra_drake</name>
  <version>0.1.0</version>
  <description>COBRA tumbling snake robot models for Drake.</description>
  <maintainer email="cobra-drake@example.invalid">cobra_drake developers</maintainer>
  <license>BSD-3-Clause</license>
</package>
