"""csad_control: The switchable NP-NV / NP-LV / L1 / I&I controller with MRS and command governor."""
