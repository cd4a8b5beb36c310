"""CSAD's six azimuth thrusters: configuration, allocation, thruster dynamics, the allocator node."""
