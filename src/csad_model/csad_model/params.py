"""Loading vessel parameter sets from the YAML files of ``config/vessel/``."""
from __future__ import annotations

import math
import os
from pathlib import Path

import yaml

from .errors import ModelError
from .model import VesselModel, VesselParams, build

_FLAGS = ("symmetrize_added_mass", "munk")


def config_dirs() -> list[Path]:
    """Where parameter sets are looked up, in order.

    ``$CSAD_CONFIG_DIR/vessel``, the installed share directory of csad_model
    (``share/csad_model/config/vessel``), and the source tree's ``config/vessel``.
    """
    dirs = []
    env = os.environ.get("CSAD_CONFIG_DIR")
    if env:
        dirs.append(Path(env) / "vessel")
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
        try:
            dirs.append(Path(get_package_share_directory("csad_model")) / "config" / "vessel")
        except (PackageNotFoundError, OSError):  # not installed, or no AMENT_PREFIX_PATH
            pass
    except ImportError:  # pragma: no cover - plain python without ROS
        pass
    here = Path(__file__).resolve()
    for parent in here.parents:
        cand = parent / "config" / "vessel"
        if cand.is_dir() and (parent / "src").is_dir():
            dirs.append(cand)
            break
    return dirs


def available() -> list[str]:
    """Names of the parameter sets that :func:`load` finds."""
    names = set()
    for d in config_dirs():
        if d.is_dir():
            names.update(p.stem for p in d.glob("*.yaml"))
    return sorted(names)


def params_from_mapping(data: dict, name: str = "?") -> VesselParams:
    """Validate a mapping of coefficients and return :class:`VesselParams`."""
    if not isinstance(data, dict):
        raise ModelError(f"set '{name}': expected a mapping of coefficients, got {type(data).__name__}")
    required = VesselParams.coefficient_names()
    missing = [k for k in required if k not in data]
    if missing:
        raise ModelError(f"set '{name}': missing coefficient(s) {', '.join(missing)}")
    known = set(required) | set(_FLAGS) | {"name", "source"}
    unknown = sorted(set(data) - known)
    if unknown:
        raise ModelError(f"set '{name}': unknown key(s) {', '.join(unknown)}")
    values = {}
    for k in required:
        val = data[k]
        if isinstance(val, bool) or not isinstance(val, (int, float)) or not math.isfinite(val):
            raise ModelError(f"set '{name}': coefficient {k} must be a finite number, got {val!r}")
        values[k] = float(val)
    for k in ("m", "I_z"):
        if values[k] <= 0.0:
            raise ModelError(f"set '{name}': {k} must be positive, got {values[k]}")
    flags = {}
    for k in _FLAGS:
        if k in data:
            if not isinstance(data[k], bool):
                raise ModelError(f"set '{name}': {k} must be true or false, got {data[k]!r}")
            flags[k] = data[k]
    return VesselParams(name=str(data.get("name", name)), source=str(data.get("source", "")),
                        **values, **flags)


def _find(name: str) -> Path:
    for d in config_dirs():
        cand = d / f"{name}.yaml"
        if cand.is_file():
            return cand
    raise ModelError(f"unknown parameter set '{name}'; expected one of "
                     f"{', '.join(available()) or '(none found)'}")


def _read(path: Path, depth: int = 0) -> dict:
    """A set file's mapping; ``base: NAME`` takes every key of set NAME not given here."""
    try:
        data = yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise ModelError(f"parameter file {path} does not exist") from None
    except yaml.YAMLError as exc:
        raise ModelError(f"parameter file {path} is not valid YAML: {exc}") from None
    if isinstance(data, dict) and "base" in data:
        if depth > 4:
            raise ModelError(f"parameter file {path}: 'base' nested too deeply")
        base = data.pop("base")
        if not isinstance(base, str):
            raise ModelError(f"parameter file {path}: base must be a set name, got {base!r}")
        data = {**_read(_find(base), depth + 1), **data}
    return data


def load(name: str = "lab2", path: str | os.PathLike | None = None, *, warn: bool = True,
         plant: bool = False, **overrides) -> VesselModel:
    """Load a vessel model by set name (``lab2``, ``lab2_table44``, ``lab1``, ``towing``) or file.

    Parameters
    ----------
    name : str
        Parameter set, looked up in :func:`config_dirs`. Ignored when ``path`` is given.
    path : path-like, optional
        A YAML file of coefficients.
    warn : bool
        Warn (``ModelWarning``) when the damping is not dissipative in the operating envelope.
    plant : bool
        The model of a plant: a set with ``symmetrize_added_mass: false`` whose M is not
        symmetric (Appendix A.3 as printed, Y_rd != N_vd) is accepted. A controller's or
        observer's model (the default) must be symmetric and such a set is refused.
    **overrides : float
        Coefficients replaced after loading, e.g. ``m=131.0, x_g=0.04`` for today's loading.

    A set file may start from another with ``base: NAME`` (e.g. ``lab2_asym``: lab2 with the
    added mass as printed).
    """
    path = _find(name) if path is None else Path(path)
    data = _read(path)
    params = params_from_mapping(data, name=path.stem)
    if overrides:
        params = params.replace(**{k: float(v) for k, v in overrides.items()})
        params = params_from_mapping(
            {**{k: getattr(params, k) for k in VesselParams.coefficient_names()},
             "name": params.name, "source": params.source,
             "symmetrize_added_mass": params.symmetrize_added_mass, "munk": params.munk},
            name=params.name)
    return build(params, warn=warn, allow_asymmetric=plant)
