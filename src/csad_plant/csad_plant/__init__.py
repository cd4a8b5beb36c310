"""csad_plant: The noisy CSAD plant standing in for Qualisys and the thrusters."""
