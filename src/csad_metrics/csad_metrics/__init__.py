"""csad_metrics: IAE / IAEW / IADC metrics, the MCAP recorder, evaluation and plots."""
