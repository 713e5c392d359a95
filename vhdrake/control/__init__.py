"""Pure control models (no Drake): tendon-driven hand (`tendon`), Cartesian arm control."""
