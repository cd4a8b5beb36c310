"""csad_guidance: The 4-corner target generator."""
