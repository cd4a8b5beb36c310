"""csad_estimator: Frozen-signal-aware velocity estimator, lab-style bags and bag replay."""
