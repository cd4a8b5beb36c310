"""Metrics recorder configuration."""
from dataclasses import dataclass

from csad_model.config import param
from csad_thrusters.config import PropellerConfig


@dataclass(frozen=True)
class MetricsConfig:
    max_time_s: float = param(900.0, "end the test (incomplete) after this much time (s)",
                              lo=1.0, hi=1e6)
    run_dir: str = param("", "directory for summary.json and metrics.csv ('' = none)")
    publish_every: int = param(10, "publish live metrics every N samples", lo=1, hi=100000)
    #: the propellers of the per-thruster shaft power (csad_metrics.core.shaft_power_w); the
    #: thrusters' own defaults (csad_thrusters.config), a copy of the allocator's
    #: thrusters.propeller (parameters are per node, and this node runs on the shore host):
    #: tests/metrics/test_thruster_metrics.py holds the two equal in every profile
    propeller: PropellerConfig = PropellerConfig()
