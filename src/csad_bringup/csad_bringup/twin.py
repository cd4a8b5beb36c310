"""The offline twin: the lockstep graph's pipeline, the same cores in the same order, in one
Python loop without DDS.

Per sample k at t_k = k / rate (exactly what the lockstep DDS run does, message for message):

1. the plant emits the measurement at t_k (or nothing, in a drop-out);
2. the estimator answers it (or its watchdog dead-reckons in silence);
3. guidance answers the estimate with the target;
4. the controller answers estimate + target with the applied force;
5. the plant takes the force and integrates to t_{k+1}; metrics add the interval.

The calls are named by the stages of the graph's description
(``csad_bringup.pipeline.STAGES``; ``run(trace=[...])`` records them, and a test holds them to
``pipeline.describe(profile).stages``): which cores run, in which order, is written once.

Headings pass through the quaternion round trip of the messages (:func:`_rt`), so with the same
seed the twin and the DDS run compute the same numbers.
"""
from __future__ import annotations

import math
import time
from array import array
from dataclasses import dataclass, field

import numpy as np

from csad_control.core import Controller, ControllerError, EstimateState, Target
from csad_estimator.core import make_estimator
from csad_guidance.core import Guidance
from csad_metrics.core import Metrics
from csad_model.frames import roundtrip
from csad_plant.core import Plant
from csad_thrusters.allocation import Allocator
from csad_thrusters.dynamics import failed_for_allocation

from . import pipeline as stage
from .profiles import Profile, load_profile

LOG_COLUMNS = ("t", "x", "y", "psi", "u", "v", "r", "x_hat", "y_hat", "psi_hat", "u_hat",
               "v_hat", "r_hat", "x_t", "y_t", "psi_t", "x_ref", "y_ref", "psi_ref",
               "tau_x", "tau_y", "tau_n", "taud_x", "taud_y", "taud_n", "leg", "e", "mode")
MODE_CODES = {"normal": 0, "frozen": 1, "dead_reckoning": 2, "recovering": 3, "lost": 4,
              "init": 5, "measured": 6, "truth": 7, "learning": 8}


@dataclass
class RunResult:
    profile: str
    law: str
    handling: str
    seed: int
    completed: bool
    sim_time_s: float
    wall_time_s: float
    metrics: dict                       # against the target (the headline), estimated pose
    metrics_truth: dict                 # against the target, true pose
    metrics_reference: dict | None      # against the governed reference (with CG)
    leg_switch_steps: list
    log: np.ndarray = field(repr=False)
    faults: list = field(default_factory=list, repr=False)
    estimator: dict = field(default_factory=dict, repr=False)
    controller: dict = field(default_factory=dict, repr=False)

    @property
    def rtf(self) -> float:
        return self.sim_time_s / self.wall_time_s if self.wall_time_s > 0 else float("inf")

    def headline(self) -> dict:
        t = self.metrics["total"]
        return {"iae": t["iae"], "iaew": t["iaew"], "iadc": t["iadc"]}


def _rt(eta):
    """A pose as it comes out of a message (the heading through its quaternion).

    Every pose the twin hands from one core to the next goes through this, because in the DDS
    graph it goes through a message: ``psi -> quaternion -> psi`` changes the last bits of the
    heading, and without the round trip the twin and the DDS run part after a few thousand
    samples (the twin-equality tests hold them to 1e-6; bit for bit in practice). It is the
    only reason ``csad_model.frames.roundtrip`` exists."""
    return (eta[0], eta[1], roundtrip(eta[2]))


def run(profile: Profile | str = "lab2", *, law: str | None = None, handling: str | None = None,
        seed: int | None = None, max_time_s: float | None = None, log: bool = True,
        progress=None, hooks=None, overrides: dict | None = None,
        trace: list | None = None) -> RunResult:
    """Run the full 4-corner test offline and return its metrics and log.

    ``hooks`` maps a sample index to a callable ``f(k, parts)`` run before that sample (for
    tests: switch laws, kill the estimator, ...). ``progress(t_s, leg)`` is called each second.
    ``trace``, a list: ``(k, stage)`` is appended for every call of a core (the names of
    ``csad_bringup.pipeline.STAGES``), in the order made.
    """
    tr = trace.append if trace is not None else None
    overrides = {k: dict(v) for k, v in (overrides or {}).items()}
    if law is not None or handling is not None:
        overrides.setdefault("controller", {}).update(
            {k: v for k, v in (("law", law), ("handling", handling)) if v is not None})
    if seed is not None:
        overrides.setdefault("plant", {})["seed"] = int(seed)
    prof = profile if isinstance(profile, Profile) else load_profile(profile, **overrides)
    if isinstance(profile, Profile) and overrides:
        prof = load_profile(str(profile.path), **overrides)
    plant = Plant(prof.plant)
    # six thrusters (plant thrusters.model six): the allocator between the controller and the
    # plant, configured from the profile's allocator block (and overrides["allocator"]), and
    # reconfigured when the plant reports thrusters failed (as the allocator node does from
    # the plant's csad/thrusters status)
    alloc_cfg = allocator_config(prof.path, overrides.get("allocator"))
    alloc = Allocator(alloc_cfg) if plant.six else None
    failed_seen = ()
    est = make_estimator(prof.estimator)
    ctl = Controller(prof.controller)
    gd = Guidance(prof.guidance)
    # the per-thruster shaft power with the metrics node's propellers (its propeller.* params)
    met, met_truth, met_ref = Metrics(propeller=prof.metrics.propeller), Metrics(), Metrics()
    feedback = prof.pipeline.feedback
    uses_cg = prof.controller.uses_cg
    t_end = max_time_s if max_time_s is not None else prof.metrics.max_time_s
    n_max = int(round(t_end * prof.plant.dynamics.rate_hz))
    # the log: one flat array of doubles, a row of len(LOG_COLUMNS) a step (224 bytes; a list
    # of tuples of float objects costs about 940 a row, and its conversion at the end a pass)
    rows = array("d") if log else None
    put = rows.extend if log else None
    switches = []
    faults = []
    parts = {"plant": plant, "estimator": est, "controller": ctl, "guidance": gd}
    estimator_alive = True
    last_est = None
    g_eta = g_deta = g_ddeta = target = None
    t0 = time.perf_counter()
    next_progress = 1.0
    completed = False
    k = 0
    for k in range(n_max):
        if hooks and k in hooks:
            res = hooks[k](k, parts)
            if isinstance(res, dict):
                estimator_alive = res.get("estimator_alive", estimator_alive)
                if "estimator" in res:
                    est = parts["estimator"] = res["estimator"]
        t = plant.t
        meas, started = plant.measure()
        if tr:
            tr((k, stage.MEASURE))
        for f in started:
            faults.append(f.as_dict())
        truth_eta, truth_nu = plant.eta, plant.nu
        # 1-2: measurement -> estimate
        e_out = None
        if feedback == "truth":
            e_out = (_rt(truth_eta), tuple(truth_nu), "truth")
        elif feedback == "measured":
            if meas is not None:
                nu_m = meas.nu_body if meas.nu_body is not None else tuple(truth_nu)
                e_out = (_rt(meas.eta_ned), nu_m, "measured")
        elif estimator_alive:
            est.set_applied_force(ctl.tau_applied)
            if meas is not None:
                if tr:
                    tr((k, stage.ESTIMATE))
                # In lockstep the watchdog is off: a drop-out answers nothing, the thrust is held
                # and the estimator dead-reckons across the gap when the stream resumes.
                r = est.step(t, _rt(meas.eta_ned))
                if r.answered:      # accepted, or refused for its content (dead-reckoned)
                    e_out = (_rt(r.eta_ned), r.nu_body, r.mode)
        # 3-4: estimate -> target -> force
        if e_out is not None:
            eta_h, nu_h, mode = e_out
            last_est = e_out
            g = gd.step(t, eta_h)
            if tr:
                tr((k, stage.GUIDE))
            if g.switched:
                switches.append(k)
            if g.eta is not g_eta or g.deta is not g_deta or g.ddeta is not g_ddeta:
                target = Target(_rt(g.eta), g.deta, g.ddeta)
                g_eta, g_deta, g_ddeta = g.eta, g.deta, g.ddeta
            # else the very same target objects as the last sample (a step reference holds
            # its corner): the same round trip, the same Target
            out = ctl.command(t, eta_h, nu_h, target, estimate=EstimateState.from_mode(mode))
            if tr:
                tr((k, stage.CONTROL))
            if alloc is not None:
                a = alloc.allocate(out.tau_applied)
                ctl.set_attained(a.tau_attained, t)
                if tr:
                    tr((k, stage.ALLOCATE))
                plant.command_thrusters(a.command_n, a.alpha_rad, t)
            else:
                plant.command(out.tau_applied, t)
            if tr:
                tr((k, stage.ACTUATE))
            tau = out.tau_applied
            ref = out.reference if out.reference is not None else target.eta
            leg = g.leg
            if alloc is not None:   # the allocator's command, as the metrics node joins it
                met.update(t, eta_h, nu_h, target.eta, tau, leg, thrust_n=a.command_n,
                           alpha_rad=a.alpha_rad)
            else:
                met.update(t, eta_h, nu_h, target.eta, tau, leg)
            met_truth.update(t, truth_eta, truth_nu, target.eta, tau, leg)
            if uses_cg:
                met_ref.update(t, eta_h, nu_h, ref, tau, leg)
            if tr:
                tr((k, stage.METRICS))
            if rows is not None:
                put((t, *truth_eta, *truth_nu, *eta_h, *nu_h, *target.eta, *ref, *tau,
                     *out.tau_desired, leg, met.e, MODE_CODES.get(mode, -1)))
            if g.done:
                completed = True
                plant.advance()
                if tr:
                    tr((k, stage.ADVANCE))
                break
        elif rows is not None and last_est is not None:
            # no estimate this sample: the thrust is held
            put((t, *truth_eta, *truth_nu, *last_est[0], *last_est[1],
                 *gd.goal(), *gd.goal(), *ctl.tau_applied, *ctl.tau_desired, gd.leg,
                 met.e, -1))
        plant.advance()
        if tr:
            tr((k, stage.ADVANCE))
        if alloc is not None and plant.thruster_out is not None and (
                plant.thruster_out.active or failed_seen):     # none active: none failed
            failed = failed_for_allocation(plant.thruster_out.active)
            if failed != failed_seen:
                failed_seen = failed
                alloc = Allocator(_with_failed(alloc_cfg, failed), alloc.alpha)
        if progress is not None and plant.t >= next_progress:
            next_progress += 1.0
            progress(plant.t, gd.leg)
    wall = time.perf_counter() - t0
    arr = (np.frombuffer(rows, dtype=float).reshape(-1, len(LOG_COLUMNS)) if rows
           else np.zeros((0, len(LOG_COLUMNS))))
    return RunResult(
        profile=prof.name, law=ctl.config.law, handling=ctl.config.handling,
        seed=prof.plant.seed, completed=completed, sim_time_s=plant.t, wall_time_s=wall,
        metrics=met.summary(), metrics_truth=met_truth.summary(),
        metrics_reference=met_ref.summary() if uses_cg else None,
        leg_switch_steps=switches, log=arr, faults=faults,
        estimator=est.diagnostics() if feedback == "estimator" else {},
        controller=ctl.diagnostics())


def allocator_config(profile_path, overrides=None):
    """The allocator's configuration from a profile file's ``allocator`` block."""
    from csad_common.paramfile import core_parameters, ros_parameters
    from csad_model.config import build
    from csad_thrusters.config import AllocatorConfig
    values = core_parameters(ros_parameters(profile_path, "allocator"))
    values.update(overrides or {})
    return build(AllocatorConfig, values)


def _with_failed(cfg, reported):
    from dataclasses import replace
    return replace(cfg, failed=tuple(sorted(set(int(i) for i in cfg.failed) | set(reported))))


def format_table(results, *, reference=False) -> str:
    """A markdown table of IAE / IAEW / IADC."""
    head = "| controller | completed | time (s) | IAE | IAEW | IADC |"
    if reference:
        head += " IAE vs eta_i | IAEW vs eta_i |"
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    for r in results:
        t = r.metrics["total"]
        line = (f"| {r.law} {r.handling} | {'yes' if r.completed else 'no'} | "
                f"{r.sim_time_s:.1f} | {t['iae']:.1f} | {t['iaew']:.1f} | {t['iadc']:.1f} |")
        if reference:
            if r.metrics_reference:
                rt = r.metrics_reference["total"]
                line += f" {rt['iae']:.1f} | {rt['iaew']:.1f} |"
            else:
                line += " - | - |"
        lines.append(line)
    return "\n".join(lines)


def main(argv=None):
    """``ros2 run csad_bringup twin [--profile P] [--controller L] [--handling H] [--seed N]``"""
    import argparse
    import json
    import sys
    from csad_model.config import ConfigError
    from csad_common.cli import user_args
    ap = argparse.ArgumentParser(prog="twin", description=main.__doc__)
    ap.add_argument("--profile", default="lab2")
    ap.add_argument("--controller", default=None)
    ap.add_argument("--handling", default=None)
    ap.add_argument("--seed", type=int, default=None)
    ap.add_argument("--max-time", type=float, default=None)
    ap.add_argument("--json", action="store_true", help="print the summary as JSON")
    args = ap.parse_args(user_args(argv))

    def prog(t, leg):
        if int(t) % 30 == 0:
            print(f"  t = {t:6.0f} s  leg {leg + 1}", flush=True)
    try:
        r = run(args.profile, law=args.controller, handling=args.handling, seed=args.seed,
                max_time_s=args.max_time, progress=prog)
    except (ConfigError, ControllerError, OSError, ValueError) as exc:
        # a bad profile, law or value: one line, no traceback
        print(f"twin: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps({"metrics": r.metrics, "completed": r.completed,
                          "leg_switch_steps": r.leg_switch_steps}, indent=2))
    else:
        print(format_table([r], reference=r.metrics_reference is not None))
        print(f"simulated {r.sim_time_s:.1f} s in {r.wall_time_s:.2f} s "
              f"(real-time factor {r.rtf:.0f}x)")
    return 0 if r.completed else 3


if __name__ == "__main__":
    raise SystemExit(main())
