"""LeafSystems that draw a diagram's signals in Meshcat (the drawing: vhdrake.visualization)."""
