"""Control models of ARMAR-6, no Drake systems: the tendon-driven hand (`tendon`), Cartesian
arm control with null-space joint-limit avoidance (`cartesian`), the right arm's reach cone and
pre-touch inverse kinematics (`reach`), the coordinated grasp trajectory of fingers, thumb and
wrist and the naive close (`grasp_trajectory`)."""
