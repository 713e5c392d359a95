"""Control models of ARMAR-6, no Drake systems: the tendon-driven hand (`tendon`), Cartesian
arm control with null-space joint-limit avoidance (`cartesian`), the right arm's reach cone and
pre-touch inverse kinematics (`reach`)."""
