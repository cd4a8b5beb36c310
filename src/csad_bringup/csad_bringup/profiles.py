"""Profiles: one ROS 2 parameter file per set-up in ``config/profiles/``, read by the nodes
(``--params-file``) and by the offline twin alike."""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from csad_control.config import ControlConfig
from csad_estimator.config import EstimatorConfig
from csad_guidance.core import GuidanceConfig
from csad_metrics.config import MetricsConfig
from csad_common.paramfile import core_parameters, ros_parameters
from csad_model.config import ConfigError, build, param
from csad_plant.config import PlantConfig

FEEDBACKS = ("estimator", "measured", "truth")


@dataclass(frozen=True)
class PipelineConfig:
    feedback: str = param("estimator", "what the controller is fed: the estimator's output, "
                          "the plant's noisy measurements (thesis simulator), or the truth",
                          choices=FEEDBACKS)


def profile_dirs() -> list[Path]:
    dirs = []
    env = os.environ.get("CSAD_CONFIG_DIR")
    if env:
        dirs.append(Path(env) / "profiles")
    try:
        from ament_index_python.packages import get_package_share_directory
        dirs.append(Path(get_package_share_directory("csad_bringup")) / "config" / "profiles")
    except Exception:  # noqa: BLE001 - not installed, or no AMENT_PREFIX_PATH
        pass
    here = Path(__file__).resolve()
    for parent in here.parents:
        if (parent / "config" / "profiles").is_dir() and (parent / "src").is_dir():
            dirs.append(parent / "config" / "profiles")
            break
    return dirs


def available() -> list[str]:
    names = set()
    for d in profile_dirs():
        if d.is_dir():
            names.update(p.stem for p in d.glob("*.yaml"))
    return sorted(names)


def profile_path(name_or_path: str) -> Path:
    p = Path(name_or_path)
    if p.suffix in (".yaml", ".yml") and p.is_file():
        return p
    for d in profile_dirs():
        cand = d / f"{name_or_path}.yaml"
        if cand.is_file():
            return cand
    raise ConfigError(f"unknown profile '{name_or_path}'; expected one of "
                      f"{', '.join(available()) or '(none found)'} or a .yaml file")


@dataclass(frozen=True)
class Profile:
    name: str
    path: Path
    plant: PlantConfig
    estimator: EstimatorConfig
    controller: ControlConfig
    guidance: GuidanceConfig
    metrics: MetricsConfig
    pipeline: PipelineConfig


def load_profile(name_or_path: str, **overrides) -> Profile:
    """Build every node's config from a profile file; ``overrides`` maps a node name to a dict
    of (dotted) parameters, e.g. ``controller={"law": "npnv"}``, ``plant={"seed": 3}``."""
    path = profile_path(name_or_path)
    parts = {}
    for node, cls in (("plant", PlantConfig), ("estimator", EstimatorConfig),
                      ("controller", ControlConfig), ("guidance", GuidanceConfig),
                      ("metrics", MetricsConfig), ("pipeline", PipelineConfig)):
        values = core_parameters(ros_parameters(path, node))
        values.update(overrides.get(node, {}))
        try:
            parts[node] = build(cls, values)
        except ConfigError as exc:
            raise ConfigError(f"profile {path.name}, node {node}: {exc}") from None
    return Profile(name=path.stem, path=path, **parts)
