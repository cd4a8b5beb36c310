"""Rolling timing statistics for health reports (pure Python, no rclpy)."""
from __future__ import annotations

import math
from collections import deque


class RollingStats:
    """The last ``n`` values of a timing (s): count, percentiles, mean, standard deviation."""

    def __init__(self, n: int = 6000):
        self.values: deque = deque(maxlen=n)
        self.count = 0

    def add(self, x: float) -> None:
        if math.isfinite(x):
            self.values.append(x)
            self.count += 1

    def percentile(self, q: float) -> float:
        """The q-th percentile (0-100, nearest rank) of the window; NaN when empty."""
        if not self.values:
            return float("nan")
        v = sorted(self.values)
        k = min(len(v) - 1, max(0, math.ceil(q / 100.0 * len(v)) - 1))
        return v[k]

    def std(self) -> float:
        n = len(self.values)
        if n < 2:
            return float("nan")
        m = sum(self.values) / n
        return math.sqrt(sum((x - m) ** 2 for x in self.values) / (n - 1))

    def summary_ms(self, prefix: str) -> dict:
        """p50, p99, max and standard deviation in milliseconds, keys prefixed."""
        if not self.values:
            return {}
        return {f"{prefix}_p50_ms": 1e3 * self.percentile(50.0),
                f"{prefix}_p99_ms": 1e3 * self.percentile(99.0),
                f"{prefix}_max_ms": 1e3 * max(self.values),
                f"{prefix}_std_ms": 1e3 * self.std(),
                f"{prefix}_n": self.count}
