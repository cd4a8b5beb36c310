"""Joining the graph's streams by stamp and feeding the metrics core (pure, no rclpy).

The live node and ``evaluate`` (a recorded bag) both use :class:`MetricsJoin`, so they compute
the same numbers from the same messages. A sample is complete when the estimate, the target and
the applied force with its stamp are there (and the truth / governed reference / per-thruster
command when expected). The per-thruster command (``thrusters/command``, stamped with the force
it answers) feeds the headline metrics' per-thruster figures (csad_metrics.core).

Given the clock (``now_ns``: the live node's clock at receipt, or a bag's log time: the
recorder's clock at receipt, or on simulated time the stamp within the recorder's window ahead
of it, csad_metrics.logtime), a message stamped more than ``max_future_ns`` ahead of it is
refused and counted (csad_common.stamps, the one stamp policy): taken, it would become the
latest processed stamp and every true sample after it would be ignored as old. A message older
than the last processed stamp is ignored (as for every stream); a per-thruster command that is
not six finite thrusts and azimuths is refused and counted (``refused_invalid``).
"""
from __future__ import annotations

import json
import math
import tempfile
from array import array
from dataclasses import dataclass, field
from pathlib import Path

from csad_common.atomic import write_whole
from csad_common.stamps import DEFAULT_MAX_FUTURE_S, FUTURE, check_stamp, s_to_ns
from csad_model.timebase import ns_to_s
from csad_thrusters.config import N_THRUSTERS, PropellerConfig

from .core import LABELS, Metrics


@dataclass
class Sample:
    eta: tuple | None = None
    nu: tuple | None = None
    target: tuple | None = None
    leg: int = 0
    done: bool = False
    tau: tuple | None = None
    truth: tuple | None = None          # (eta, nu)
    reference: tuple | None = None
    thrusters: tuple | None = None      # (thrust_n, alpha_rad), six each


class RowSpool:
    """The metrics rows of a run (``metrics.csv``), spooled to an unnamed temporary file as
    doubles: the live node's memory stays flat over a run of any length (a list of row tuples
    grew about 100 MB per 1000 s simulated at 100 Hz with six thrusters). Rows read back are
    the same floats, bit for bit. Supports what the join's users ask of a row list: ``len``,
    truth value, ``[0]`` / ``[-1]`` and iteration."""

    _CHUNK_ROWS = 4096

    def __init__(self):
        self._file = tempfile.TemporaryFile()
        self._n = 0
        self._width = None
        self._first = self._last = None

    def append(self, row):
        values = array("d", row)
        if self._width is None:
            self._width = len(values)
        elif len(values) != self._width:
            raise ValueError(f"a metrics row of {len(values)} values, not {self._width}")
        values.tofile(self._file)
        self._n += 1
        if self._first is None:
            self._first = tuple(values)
        self._last = tuple(values)

    def __len__(self):
        return self._n

    def __bool__(self):
        return self._n > 0

    def __getitem__(self, i):
        if self._n and i in (0, -self._n):
            return self._first
        if self._n and i in (-1, self._n - 1):
            return self._last
        raise IndexError("a RowSpool gives its first and last row only; iterate for the rest")

    def __iter__(self):
        f = self._file
        f.flush()
        end = f.tell()
        f.seek(0)
        try:
            left = self._n
            while left > 0:
                k = min(left, self._CHUNK_ROWS)
                chunk = array("d")
                chunk.fromfile(f, k * self._width)
                for j in range(k):
                    yield tuple(chunk[j * self._width:(j + 1) * self._width])
                left -= k
        finally:
            f.seek(end)

    def close(self):
        self._file.close()


@dataclass
class MetricsJoin:
    expect_truth: bool = False
    expect_reference: bool = False
    expect_thrusters: bool = False
    max_pending: int = 2000
    target: Metrics = field(default_factory=Metrics)
    truth: Metrics = field(default_factory=Metrics)
    reference: Metrics = field(default_factory=Metrics)
    pending: dict = field(default_factory=dict)
    done: bool = False
    done_ns: int | None = None
    last_ns: int = -1
    leg: int = 0
    leg_switch_ns: list = field(default_factory=list)
    rows: list = field(default_factory=list)
    dropped: int = 0
    max_future_ns: int = s_to_ns(DEFAULT_MAX_FUTURE_S)
    refused_future: dict = field(default_factory=dict)     # stream -> stamps refused
    last_refusal: str = ""
    refused_invalid: dict = field(default_factory=dict)    # stream -> messages refused
    propeller: PropellerConfig | None = None    # of the per-thruster shaft power (None: default)

    def __post_init__(self):
        if self.propeller is not None:
            self.target.propeller = self.propeller

    def refuse_invalid(self, stream: str, reason: str):
        """Count a message refused for its content (the node's decoding, or the join's
        check); ``reason`` becomes ``last_refusal``."""
        self.refused_invalid[stream] = self.refused_invalid.get(stream, 0) + 1
        self.last_refusal = f"{stream}: {reason}"

    @property
    def refused_invalid_total(self) -> int:
        return sum(self.refused_invalid.values())

    def _future(self, stream: str, ns: int, now_ns: int | None) -> bool:
        """True (counted) if ``ns`` is further ahead of the clock ``now_ns`` than allowed."""
        if now_ns is None or check_stamp(ns, now_ns, max_future_ns=self.max_future_ns) != FUTURE:
            return False
        self.refused_future[stream] = self.refused_future.get(stream, 0) + 1
        self.last_refusal = f"{stream} stamped {ns_to_s(ns - now_ns):.3f} s ahead of the clock"
        return True

    @property
    def refused_future_total(self) -> int:
        return sum(self.refused_future.values())

    def _get(self, ns) -> Sample:
        s = self.pending.get(ns)
        if s is None:
            s = self.pending[ns] = Sample()
            if len(self.pending) > self.max_pending:
                oldest = min(self.pending)
                del self.pending[oldest]
                self.dropped += 1
        return s

    def add_estimate(self, ns, eta, nu, now_ns=None):
        if ns <= self.last_ns or self._future("estimate", ns, now_ns):
            return []
        s = self._get(ns)
        s.eta, s.nu = eta, nu
        return self._flush()

    def add_target(self, ns, eta, leg, done, now_ns=None):
        if ns <= self.last_ns or self._future("target", ns, now_ns):
            return []
        s = self._get(ns)
        s.target, s.leg, s.done = eta, leg, done
        return self._flush()

    def add_tau(self, ns, tau, now_ns=None):
        if ns <= self.last_ns or self._future("tau", ns, now_ns):
            return []
        self._get(ns).tau = tau
        return self._flush()

    def add_truth(self, ns, eta, nu, now_ns=None):
        if ns <= self.last_ns or self._future("truth", ns, now_ns):
            return []
        self._get(ns).truth = (eta, nu)
        return self._flush()

    def add_reference(self, ns, eta, now_ns=None):
        if ns <= self.last_ns or self._future("reference", ns, now_ns):
            return []
        self._get(ns).reference = eta
        return self._flush()

    def add_thrusters(self, ns, thrust_n, alpha_rad, now_ns=None):
        """The allocator's per-thruster command at the stamp of the force it answers."""
        if ns <= self.last_ns or self._future("thrusters", ns, now_ns):
            return []
        if len(thrust_n) != N_THRUSTERS or len(alpha_rad) != N_THRUSTERS:
            self.refuse_invalid("thrusters", f"expected {N_THRUSTERS} thrusts and azimuths, "
                                f"got {len(thrust_n)} and {len(alpha_rad)}")
            return []
        thrust, alpha = tuple(float(x) for x in thrust_n), tuple(float(x) for x in alpha_rad)
        if not all(math.isfinite(x) for x in thrust + alpha):
            self.refuse_invalid("thrusters", "non-finite thrust or azimuth")
            return []
        self._get(ns).thrusters = (thrust, alpha)
        return self._flush()

    def missing(self) -> list[str]:
        """The inputs the oldest waiting sample still lacks (empty when none waits)."""
        if not self.pending:
            return []
        s = self.pending[min(self.pending)]
        need = [("estimate", s.eta), ("target", s.target), ("tau", s.tau)]
        if self.expect_truth:
            need.append(("truth", s.truth))
        if self.expect_reference:
            need.append(("reference", s.reference))
        if self.expect_thrusters:
            need.append(("thrusters", s.thrusters))
        return [name for name, v in need if v is None]

    def _complete(self, s: Sample) -> bool:
        return (s.eta is not None and s.target is not None and s.tau is not None
                and (not self.expect_truth or s.truth is not None)
                and (not self.expect_reference or s.reference is not None)
                and (not self.expect_thrusters or s.thrusters is not None))

    def _flush(self):
        """Process complete samples in stamp order; returns the stamps processed."""
        if self.done:
            return []
        done = []
        for ns in sorted(self.pending):
            s = self.pending[ns]
            if not self._complete(s):
                # a later complete sample means this one will never complete (no answer)
                later = [k for k in self.pending if k > ns and self._complete(self.pending[k])]
                if later:
                    del self.pending[ns]
                    self.dropped += 1
                    continue
                break
            del self.pending[ns]
            self._process(ns, s)
            done.append(ns)
            if self.done:
                break
        return done

    def _process(self, ns, s: Sample):
        t = ns_to_s(ns)
        if s.leg != self.leg:
            self.leg = s.leg
            self.leg_switch_ns.append(ns)
        if s.thrusters is not None:     # the per-thruster figures: headline metrics only
            self.target.update(t, s.eta, s.nu, s.target, s.tau, s.leg, thrust_n=s.thrusters[0],
                               alpha_rad=s.thrusters[1])
        else:
            self.target.update(t, s.eta, s.nu, s.target, s.tau, s.leg)
        if s.truth is not None:
            self.truth.update(t, s.truth[0], s.truth[1], s.target, s.tau, s.leg)
        if s.reference is not None:
            self.reference.update(t, s.eta, s.nu, s.reference, s.tau, s.leg)
        self.last_ns = ns
        self.rows.append((t, *self.target.vector(s.leg)))
        if s.done:
            self.done = True
            self.done_ns = ns

    def summary(self) -> dict:
        out = {"completed": self.done,
               "t_end_s": self.rows[-1][0] if self.rows else 0.0,
               "leg_switch_s": [ns_to_s(n) for n in self.leg_switch_ns],
               "metrics": self.target.summary()}
        if self.truth.samples:
            out["metrics_truth"] = self.truth.summary()
        if self.reference.samples:
            out["metrics_reference"] = self.reference.summary()
        out["unanswered_samples"] = self.dropped
        out["refused_future_stamps"] = self.refused_future_total
        if self.expect_thrusters or self.refused_invalid:
            out["refused_invalid_messages"] = self.refused_invalid_total
        return out

    def write(self, run_dir: str | Path, extra: dict | None = None):
        run_dir = Path(run_dir)
        run_dir.mkdir(parents=True, exist_ok=True)
        summary = self.summary()
        if extra:
            summary.update(extra)
        # summary.json last, each file under its name only when whole (csad_common.atomic: a
        # temporary file, then os.replace): summary.json there means the run's files are
        # complete (run_4corner.sh stops the graph when it appears)
        def csv(f):
            f.write("t_s," + ",".join(self.target.labels()) + "\n")
            for r in self.rows:
                f.write(",".join(repr(float(x)) for x in r) + "\n")
        write_whole(run_dir / "metrics.csv", csv)
        write_whole(run_dir / "summary.json", lambda f: f.write(json.dumps(summary, indent=2)))
        return summary
