"""Writes config/foxglove/csad_dp.json, the Foxglove layout of csad-dp (the app's layout
format: configById + layout tree + userNodes). Run (in a shell that sourced .csad_env.sh):
python config/foxglove/make_layout.py"""
import json
from pathlib import Path

from csad_thrusters.config import NAMES

NS = "/csad"
#: CSAD's six thrusters, in the order of the JointState arrays
THRUSTERS = NAMES
ERR = "/studio_script/csad/pose_errors"
HEADER = "headerStamp"
script = r'''// Pose errors of the estimate against the 4-corner target (map_ned): x, y in m, heading in deg.
// Runs in the app, on live data and on a recorded bag alike.
import { Input } from "./types";

export const inputs = ["/csad/state/estimate", "/csad/guidance/target"];
export const output = "/studio_script/csad/pose_errors";

type Output = { x_m: number; y_m: number; psi_deg: number };
type Quat = { x: number; y: number; z: number; w: number };

let target: { x: number; y: number; psi: number } | undefined;

function yaw(q: Quat): number {
  return Math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z));
}

function ssa(a: number): number {
  return Math.atan2(Math.sin(a), Math.cos(a));
}

export default function script(
  event: Input<"/csad/state/estimate"> | Input<"/csad/guidance/target">,
): Output | undefined {
  const msg: any = event.message;
  if (event.topic === "/csad/guidance/target") {
    const tr = msg.points?.[0]?.transforms?.[0];
    if (tr) {
      target = { x: tr.translation.x, y: tr.translation.y, psi: yaw(tr.rotation) };
    }
    return undefined;
  }
  if (target === undefined) {
    return undefined;
  }
  const p = msg.pose.pose;
  return {
    x_m: p.position.x - target.x,
    y_m: p.position.y - target.y,
    psi_deg: (ssa(yaw(p.orientation) - target.psi) * 180) / Math.PI,
  };
}
'''


def series(value, label, color=None, stamp="receiveTime"):
    """A plot series; ``stamp`` "headerStamp" for a message with a header (its own stamp, the
    same live and in a bag, however often /clock ticks), "receiveTime" for one without (the
    bridge's or the recorder's log time: the newest /clock)."""
    s = {"value": value, "enabled": True, "timestampMethod": stamp, "label": label}
    if color:
        s["color"] = color
    return s


def plot(title, paths):
    return {"paths": paths, "showLegend": True, "legendDisplay": "floating",
            "showPlotValuesInLegend": True, "isSynced": True, "xAxisVal": "timestamp",
            "showXAxisLabels": True, "showYAxisLabels": True, "foxglovePanelTitle": title}


cfg = {
    "3D!csad_map": {
        "foxglovePanelTitle": "4-corner test in map_ned (ship outline, path, target, governed reference)",
        "followTf": "map_ned", "followMode": "follow-none",
        "cameraState": {"perspective": False, "distance": 8.0, "phi": 179.0, "thetaOffset": 0.0,
                        "targetOffset": [0.0, 0.0, 0.0], "target": [0.0, 0.0, 0.0],
                        "targetOrientation": [0.0, 0.0, 0.0, 1.0], "fovy": 45.0, "near": 0.01,
                        "far": 1000.0},
        "scene": {"enableStats": False, "labelScaleFactor": 1.0},
        "transforms": {"visible": False},
        "topics": {
            "/csad/live/scene": {"visible": True},
            f"{NS}/state/estimate": {"visible": True, "type": "arrow", "arrowScale": [0.5, 0.08, 0.08],
                                     "color": "#1a73e8ff"},
            f"{NS}/state/truth": {"visible": True, "type": "arrow", "arrowScale": [0.4, 0.05, 0.05],
                                  "color": "#9aa0a6ff"},
            f"{NS}/qualisys/pose": {"visible": True, "type": "axis", "axisScale": 0.2},
        },
        "layers": {"grid": {"layerId": "foxglove.Grid", "visible": True, "frameId": "map_ned",
                            "size": 10, "divisions": 20, "lineWidth": 1, "color": "#248eff50",
                            "position": [0, 0, 0], "rotation": [0, 0, 0], "order": 1}},
        "publish": {"type": "point"},
    },
    "Plot!csad_pose_errors": plot("Pose errors (estimate - target) and the scaled error e", [
        series(f"{ERR}.x_m", "x error (m)"), series(f"{ERR}.y_m", "y error (m)"),
        series(f"{ERR}.psi_deg", "heading error (deg)"),
        series(f"{NS}/metrics.data[0]", "e (scaled)")]),
    "Plot!csad_forces": plot("Generalized forces: desired (law), applied (after MRS), attained "
                             "(what the thrusters gave)", [
        series(f"{NS}/control/tau_desired.wrench.force.x", "X desired (N)", stamp=HEADER),
        series(f"{NS}/control/tau.wrench.force.x", "X applied (N)", stamp=HEADER),
        series(f"{NS}/control/tau_attained.wrench.force.x", "X attained (N)", stamp=HEADER),
        series(f"{NS}/control/tau_desired.wrench.force.y", "Y desired (N)", stamp=HEADER),
        series(f"{NS}/control/tau.wrench.force.y", "Y applied (N)", stamp=HEADER),
        series(f"{NS}/control/tau_attained.wrench.force.y", "Y attained (N)", stamp=HEADER),
        series(f"{NS}/control/tau_desired.wrench.torque.z", "N desired (N m)", stamp=HEADER),
        series(f"{NS}/control/tau.wrench.torque.z", "N applied (N m)", stamp=HEADER),
        series(f"{NS}/control/tau_attained.wrench.torque.z", "N attained (N m)", stamp=HEADER)]),
    # the six in one message each (JointState, effort = thrust): the allocator's command and
    # what the plant's thrusters give (not the per-thruster Wrench topics, which a simulated
    # run may not publish)
    "Plot!csad_thrust_command": plot("Thrust commanded per thruster (N), thrusters/command", [
        series(f"{NS}/thrusters/command.effort[{i}]", f"{i + 1} {name}", stamp=HEADER)
        for i, name in enumerate(THRUSTERS)]),
    "Plot!csad_thrust_state": plot("Thrust given per thruster (N), state/thrusters", [
        series(f"{NS}/state/thrusters.effort[{i}]", f"{i + 1} {name}", stamp=HEADER)
        for i, name in enumerate(THRUSTERS)]),
    "Plot!csad_metrics": plot("Metrics (IAE, IAEW, IADC, energy)", [
        series(f"{NS}/metrics.data[1]", "IAE"), series(f"{NS}/metrics.data[2]", "IAEW"),
        series(f"{NS}/metrics.data[3]", "IADC"), series(f"{NS}/metrics.data[4]", "energy (J)")]),
    "DiagnosticSummary!csad_diag": {"foxglovePanelTitle": "Diagnostics", "minLevel": 0,
                                    "pinnedIds": [], "hardwareIdFilter": "",
                                    "topicToRender": "/diagnostics", "sortByLevel": True},
    "Parameters!csad_params": {"foxglovePanelTitle": "Parameters (e.g. /csad/controller.law)"},
    "CallService!csad_start": {"foxglovePanelTitle": "guidance start",
                               "serviceName": "/csad/guidance/start", "requestPayload": "{}",
                               "layout": "vertical", "buttonText": "start"},
    "CallService!csad_stop": {"foxglovePanelTitle": "guidance stop",
                              "serviceName": "/csad/guidance/stop", "requestPayload": "{}",
                              "layout": "vertical", "buttonText": "stop"},
    "CallService!csad_reset": {"foxglovePanelTitle": "guidance reset",
                               "serviceName": "/csad/guidance/reset", "requestPayload": "{}",
                               "layout": "vertical", "buttonText": "reset"},
}
services = {"direction": "row", "first": "CallService!csad_start",
            "second": {"direction": "row", "first": "CallService!csad_stop",
                       "second": "CallService!csad_reset"}, "splitPercentage": 33}
layout = {
    "direction": "row", "splitPercentage": 45,
    "first": {"direction": "column", "splitPercentage": 80, "first": "3D!csad_map",
              "second": services},
    "second": {"direction": "column", "splitPercentage": 70,
               "first": {"direction": "column", "splitPercentage": 40,
                         "first": {"direction": "column", "first": "Plot!csad_pose_errors",
                                   "second": "Plot!csad_forces"},
                         "second": {"direction": "column", "splitPercentage": 34,
                                    "first": "Plot!csad_metrics",
                                    "second": {"direction": "row",
                                               "first": "Plot!csad_thrust_command",
                                               "second": "Plot!csad_thrust_state"}}},
               "second": {"direction": "row", "first": "DiagnosticSummary!csad_diag",
                          "second": "Parameters!csad_params"}},
}
doc = {"configById": cfg, "globalVariables": {},
       "userNodes": {"csad_pose_errors": {"name": "csad pose errors", "sourceCode": script}},
       "playbackConfig": {"speed": 1.0}, "layout": layout}
with open(Path(__file__).with_name("csad_dp.json"), "w") as f:
    json.dump(doc, f, indent=2)
    f.write("\n")
