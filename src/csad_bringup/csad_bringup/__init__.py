"""csad_bringup: The closed loop: profiles, the offline twin, the thesis campaign."""
