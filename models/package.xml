<?xml version="1.0"?>
<package format="2">
  <name>vhdrake</name>
  <version>0.1.0</version>
  <description>Models for vhdrake: the ARMAR-6 model and the object library.</description>
  <maintainer email="vhdrake@example.com">vhdrake</maintainer>
  <license>BSD-3-Clause</license>
</package>
