"""Plant configuration: dynamics, thrusters, environment and the Qualisys emulation."""
from __future__ import annotations

from dataclasses import dataclass

from csad_common.stamps import DEFAULT_MAX_FUTURE_S
from csad_model.config import ConfigError, param
from csad_thrusters.config import ThrusterModelConfig

#: Scripted fault type codes (FaultConfig.scripted).
FAULT_CODES = {1: "freeze", 2: "jump", 3: "dropout", 4: "heading", 5: "quat_zero",
               6: "quat_nonunit"}
#: The force no thrust command can exceed, limit or no limit (N, N, N m): about 30 times the
#: thrust that holds the CSAD's measured top speeds (Section 4.3.2). A larger command is clamped
#: and counted; below it the RK4 integration of the model at 100 Hz stays finite.
MAX_FORCE = (100.0, 100.0, 100.0)


@dataclass(frozen=True)
class DynamicsConfig:
    """The vessel with the uncertainty of eq. (3.1)."""

    vessel: str = param("lab2", "vessel parameter set of the plant (the 'real' ship)")
    delta: float = param(1.0, "inertia and Coriolis factor, M* = delta M (Table 3.1: 1.5)",
                         lo=0.1, hi=10.0)
    sigma: float = param(1.0, "damping factor, D* = sigma D (Table 3.1: 2)", lo=0.1, hi=10.0)
    rho: float = param(1.0, "thrust factor, tau* = rho tau (Table 3.1: 0.8)", lo=0.1, hi=10.0)
    rate_hz: float = param(100.0, "integration and publication rate (Hz)", lo=1.0, hi=2000.0)
    substeps: int = param(1, "RK4 substeps per step", lo=1, hi=100)
    method: str = param("rk4", "integration method", choices=("rk4", "euler"))
    initial_pose: tuple = param((0.0, 0.0, 0.0), "initial x, y (m), psi (deg)")


@dataclass(frozen=True)
class ThrusterConfig:
    """The commanded force is held between commands, limited, optionally lagged; or, with
    ``model: six``, CSAD's six azimuths (``PlantConfig.azimuths``, csad_thrusters): the plant
    takes per-thruster commands and integrates the thrusters' tau = B(alpha) f."""

    model: str = param("generalized", "thrusters: generalized (the force per DOF, limited and "
                       "lagged, as the thesis profiles) or six (CSAD's six azimuths: "
                       "per-thruster commands, propeller and azimuth dynamics, losses, "
                       "failures; csad_thrusters)", choices=("generalized", "six"))

    limit: tuple = param((3.436, 1.979, 1.728),
                         "largest force per DOF (N, N, N m): the thrust that holds the measured "
                         "top speeds of Section 4.3.2 on lab2; 0 = unlimited", lo=0.0)
    lag_s: float = param(0.0, "first-order thrust lag time constant (s); 0 = none",
                         lo=0.0, hi=10.0)
    timeout_s: float = param(1.0, "no command for this long: thrust goes to zero (s)",
                             lo=0.01, hi=60.0)
    max_force: tuple = param(MAX_FORCE, "physical bound on any command per DOF (N, N, N m), "
                             "also without a limit: larger commands are clamped and counted",
                             lo=0.0, lo_open=True, hi=1e4)


@dataclass(frozen=True)
class DisturbanceConfig:
    """NED disturbance force: constant plus first-order Gauss-Markov."""

    constant: tuple = param((0.0, 0.0, 0.0), "constant NED force [N, N, N m]")
    gm_sigma: tuple = param((0.0, 0.0, 0.0), "stationary std of the Gauss-Markov part", lo=0.0)
    gm_tau_s: float = param(60.0, "Gauss-Markov correlation time (s)", lo=0.1, hi=1e5)


@dataclass(frozen=True)
class NoiseConfig:
    """Measurement noise of Section 3.1: band-passed white noise plus weaker white noise.

    Powers as in Simulink's band-limited white noise (variance = power / sample time).
    """

    pos_filtered: tuple = param((1.5e-7, 6.0e-7, 1.5e-7), "power of the band-passed noise on "
                                "x, y, psi (Table 3.1 'eta filtered')", lo=0.0)
    pos_added: tuple = param((0.75e-7, 3.0e-7, 0.75e-7), "power of the white noise on x, y, psi "
                             "(Table 3.1 'eta added')", lo=0.0)
    vel_filtered: tuple = param((0.1e-6, 0.24e-6, 0.48e-6), "power of the band-passed noise on "
                                "u, v, r (Table 3.1)", lo=0.0)
    vel_added: tuple = param((0.05e-7, 0.05e-7, 0.25e-7), "power of the white noise on u, v, r",
                             lo=0.0)
    band_hz: float = param(20.0, "centre of the band-pass (Hz)", lo=0.1, hi=1000.0)
    band_q: float = param(1.0, "quality factor of the band-pass", lo=0.1, hi=100.0)


@dataclass(frozen=True)
class FaultConfig:
    """Qualisys faults on a seeded random schedule (rates per second of capture) or scripted."""

    freeze_rate: float = param(0.0, "frozen stretches per second", lo=0.0, hi=10.0)
    freeze_min_s: float = param(0.1, "shortest freeze (s)", lo=0.0, hi=60.0)
    freeze_max_s: float = param(3.0, "longest freeze (s)", lo=0.0, hi=60.0)
    freeze_distribution: str = param(
        "uniform", "freeze lengths between min and max: uniform, or pareto (density ~ 1/d^2: "
        "mostly a capture or two, seldom the longest, as in the 2017 logs)",
        choices=("uniform", "pareto"))
    jump_rate: float = param(0.0, "reflection-shadow jumps per second", lo=0.0, hi=10.0)
    jump_size_m: float = param(0.02, "jump size (m), Section 4.3.1: about 2 cm", lo=0.0, hi=1.0)
    jump_frames: int = param(1, "capture frames a jump lasts", lo=1, hi=100)
    dropout_rate: float = param(0.0, "drop-outs (no message at all) per second", lo=0.0, hi=10.0)
    dropout_min_s: float = param(0.05, "shortest drop-out (s)", lo=0.0, hi=60.0)
    dropout_max_s: float = param(0.5, "longest drop-out (s)", lo=0.0, hi=60.0)
    heading_rate: float = param(0.0, "heading glitches per second: the captured heading off by "
                                "heading_size_rad (random sign) for heading_frames captures",
                                lo=0.0, hi=10.0)
    heading_size_rad: float = param(0.1, "heading glitch size (rad)", lo=0.0, hi=3.14159)
    heading_frames: int = param(1, "capture frames a heading glitch lasts", lo=1, hi=100)
    quat_zero_rate: float = param(0.0, "zero quaternions (0, 0, 0, 0) per second", lo=0.0,
                                  hi=10.0)
    quat_nonunit_rate: float = param(0.0, "non-unit quaternions per second: the true one "
                                     "scaled by quat_nonunit_scale", lo=0.0, hi=10.0)
    quat_nonunit_scale: float = param(1.5, "norm of a non-unit quaternion", lo=0.0, hi=1e3)
    quat_frames: int = param(1, "capture frames a quaternion fault lasts", lo=1, hi=100)
    scripted: tuple = param((), "scripted faults: flat list of (type code, start s, duration s, "
                            "size); type codes 1 freeze, 2 jump (size m), 3 dropout, 4 heading "
                            "glitch (size rad, signed), 5 zero quaternion, 6 non-unit quaternion "
                            "(size: its norm)", length=None)

    def validate(self):
        for a, b in (("freeze_min_s", "freeze_max_s"), ("dropout_min_s", "dropout_max_s")):
            if getattr(self, a) > getattr(self, b):
                raise ConfigError(f"{a} ({getattr(self, a)}) must not exceed {b} "
                                  f"({getattr(self, b)})")
        if self.freeze_distribution == "pareto" and self.freeze_min_s <= 0.0:
            raise ConfigError("freeze_distribution pareto needs freeze_min_s > 0")
        if len(self.scripted) % 4:
            raise ConfigError("scripted: expected groups of 4 values (type, start_s, duration_s, "
                              f"size_m), got {len(self.scripted)} values")
        for i in range(0, len(self.scripted), 4):
            if int(self.scripted[i]) not in FAULT_CODES or self.scripted[i] != int(
                    self.scripted[i]):
                raise ConfigError(f"scripted[{i}]: unknown fault type {self.scripted[i]}; "
                                  "expected 1 (freeze), 2 (jump), 3 (dropout), 4 (heading), "
                                  "5 (zero quaternion) or 6 (non-unit quaternion)")


@dataclass(frozen=True)
class MocapConfig:
    """Qualisys as the vessel computer sees it."""

    capture_rate_hz: float = param(20.0, "capture rate; samples held in between (Hz): 20 as in "
                                   "the thesis, 50 as in the 2017 logs", lo=0.1, hi=1000.0)
    delay_s: float = param(0.0, "transport delay (s)", lo=0.0, hi=5.0)
    noise_enabled: bool = param(True, "add measurement noise")
    noise: NoiseConfig = NoiseConfig()
    faults: FaultConfig = FaultConfig()
    velocity_measurement: bool = param(False, "also publish a noisy velocity measurement (the "
                                       "thesis simulator's feedback, Table 3.1)")


@dataclass(frozen=True)
class PlantConfig:
    seed: int = param(1, "seed of every random stream (noise, faults, disturbance)", lo=0,
                      hi=2**31 - 1)
    dynamics: DynamicsConfig = DynamicsConfig()
    thrusters: ThrusterConfig = ThrusterConfig()
    azimuths: ThrusterModelConfig = ThrusterModelConfig()
    disturbance: DisturbanceConfig = DisturbanceConfig()
    mocap: MocapConfig = MocapConfig()


@dataclass(frozen=True)
class PlantNodeConfig:
    """The node's settings (ROS parameters ``node.*``): mode and the timings of the lockstep
    protocol (csad_plant.lockstep, docs/LOCKSTEP.md). Wall-time limits bound how long the plant
    waits for others; none changes a number of a run that is answered in time."""

    mode: str = param("lockstep", "lockstep (simulated time, waits for the graph) or realtime "
                      "(wall clock)", choices=("lockstep", "realtime"))
    lockstep_timeout_s: float = param(2.0, "wall time to wait for the answer to a sample (s)",
                                      lo=0.001, hi=600.0)
    lockstep_wait: str = param("on_pose", "wait for an answer to every sample with a "
                               "measurement (on_pose) or to every sample (every_step, when the "
                               "truth is the feedback)", choices=("on_pose", "every_step"))
    startup_timeout_s: float = param(30.0, "start barrier: wait at most this long (wall time) "
                                     "for an answerer, the recorder and the ready nodes before "
                                     "step 0 (s)", lo=0.0, hi=600.0)
    start_settle_s: float = param(0.3, "start barrier: after it, spin this long (wall time) for "
                                  "the links the plant cannot see, e.g. controller -> recorder "
                                  "(s)", lo=0.0, hi=60.0)
    run_time_s: float = param(0.0, "stop after this much simulated time; 0 = run until shut "
                              "down (s)", lo=0.0, hi=1e7)
    diagnostics_period_s: float = param(1.0, "period of the health status (s, simulated)",
                                        lo=0.01, hi=60.0)
    progress_period_s: float = param(10.0, "lockstep: log the simulated time and the "
                                     "real-time factor every this much simulated time; 0 = "
                                     "never (s)", lo=0.0, hi=1e6)
    clock_period_s: float = param(0.1, "lockstep: publish /clock only at the first sample at "
                                  "or after each multiple of this much simulated time, at t = "
                                  "0 and at the last sample of node.run_time_s; at most the "
                                  "step (1 / dynamics.rate_hz): at every sample. Every data "
                                  "message carries its sample's stamp; the other nodes' clocks "
                                  "(timers, stamp checks) then lag the samples by less than "
                                  "this: keep it below their node.max_future_s (0.5 s) (s, "
                                  "simulated)", lo=0.0, hi=0.25)
    wait_ready: str = param("", "before step 0, wait for these nodes (comma-separated names) "
                            "to announce on /csad/ready that their inputs are connected; empty "
                            "= every announcer discovered")
    max_future_s: float = param(DEFAULT_MAX_FUTURE_S, "a control/tau stamped further ahead "
                                "of the plant's clock than this is refused and counted (s; "
                                "csad_common.stamps); in lockstep the plant's clock is the "
                                "sample time", lo=0.0, hi=60.0)
    max_recorder_lag_s: float = param(2.0, "in lockstep, wait while a recorder "
                                      "(/recorder/progress) is further behind than this (s, "
                                      "simulated); 0 = never wait", lo=0.0, hi=3600.0)
    recorder_wait_max_s: float = param(10.0, "in lockstep, wait at most this long (wall time) "
                                       "for a lagging recorder before a sample, then publish "
                                       "it anyway and count it (s)", lo=0.0, hi=3600.0)
    realtime_warmup_s: float = param(1.0, "realtime: the latency and loop-period statistics "
                                     "start after this much of the run (s)", lo=0.0, hi=3600.0)
    max_force_age_s: float = param(0.1, "realtime: a force (control/tau or thrusters/command) "
                                   "whose stamp, the sample it answers, is older than this on "
                                   "the plant's clock when it arrives is refused, never "
                                   "applied, and counted (refused_stale, WARN); a sample not "
                                   "answered within it counts as lost (samples_lost). 0.1 s: "
                                   "ten loop periods, one control period of the thesis' "
                                   "controller (s)", lo=0.001, hi=10.0)
    realtime_loop: str = param("thread", "realtime: the 100 Hz loop: thread (a dedicated thread "
                               "sleeping to absolute CLOCK_MONOTONIC deadlines, the health "
                               "report half a period after the sample) or timer (an rclpy wall "
                               "timer in the executor, the loop before issue 15)",
                               choices=("thread", "timer"))
    realtime_priority: int = param(0, "realtime, loop thread: run the loop thread under "
                                   "SCHED_FIFO at this priority (1..98; needs CAP_SYS_NICE or "
                                   "an rtprio limit, refused with a warning otherwise); 0 = as "
                                   "the process (csad_common.realtime, CSAD_RT_PRIORITY)",
                                   lo=0, hi=98)
