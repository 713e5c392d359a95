"""vhdrake: visuo-haptic grasping of unknown objects on Drake."""

__version__ = "0.1.0"
