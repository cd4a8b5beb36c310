"""Package boundaries match imports (issue #16).

Every top-level module that a package's Python code imports (read with ``ast``, lazy imports
inside functions included) is declared in that package's ``package.xml`` under its rosdep key,
nothing is declared that no import explains, and the csad_* packages depend on one another
without a cycle.

How a module maps to a key (the rosdep conventions of ros/rosdistro ``rosdep/base.yaml`` and
``python.yaml``: Debian's python3-* names for Python libraries, the ROS package name for ROS
packages):

- the standard library: ignored; the package itself: ignored;
- ``csad_*``: that workspace package (it must exist under ``src/``);
- ROS packages (``rclpy``, ``ament_index_python``, ``builtin_interfaces``, ``*_msgs``,
  ``*_srvs``, ``*_interfaces``): their own name;
- ``ROSDEP_KEYS`` below (numpy -> python3-numpy, yaml -> python3-yaml, ...);
- ``PIP_ONLY``: libraries with no Debian package and so no rosdep key (``apt-cache policy
  python3-mcap`` finds none on Debian bookworm); they are pinned in ``requirements.txt`` and the
  package.xml names them in a comment ``<!-- pip: NAME -->`` so a reader of the manifest sees them.

A module this test cannot map fails it with the file and line: add the key to ``ROSDEP_KEYS``
(with the rosdep key from rosdistro) rather than silencing it.

Message packages imported by name at run time (``csad_common.msgtypes``, ``csad_metrics.live``)
are seen through the interface names written in the code: a string constant ``pkg/msg/Name`` or
``pkg/srv/Name`` counts as a use of ``pkg``. ``RUNTIME_ONLY`` lists any other declaration no
import explains, each with its reason.

``python tests/common/test_package_deps.py --fix`` rewrites the run-time dependency lines of
every package.xml from the imports (csad_* first, then ROS packages, then Python libraries, then
the pip comments); review the diff before committing it.
"""
from __future__ import annotations

import ast
import re
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

pytestmark = pytest.mark.core

ROOT = Path(__file__).resolve().parents[2]
SRC = ROOT / "src"

ROSDEP_KEYS = {
    "numpy": "python3-numpy",
    "yaml": "python3-yaml",
    "matplotlib": "python3-matplotlib",
    "dask": "python3-dask",
    "distributed": "python3-distributed",
    "tqdm": "python3-tqdm",
    "websockets": "python3-websockets",
    "launch": "launch",
    "launch_ros": "launch_ros",
    "rosidl_runtime_py": "rosidl_runtime_py",
    "rosbag2_py": "rosbag2_py",
}
# import name -> pip distribution (requirements.txt)
PIP_ONLY = {
    "mcap": "mcap",
    "foxglove": "foxglove-sdk",
}
ROS_NAMES = {"rclpy", "ament_index_python", "builtin_interfaces"}
ROS_SUFFIXES = ("_msgs", "_srvs", "_interfaces")
# declarations no static import explains: {package: {key: reason}}
RUNTIME_ONLY: dict[str, dict[str, str]] = {}
# what every package may declare whatever it imports (the build type, the test runner)
ALWAYS_ALLOWED = {"python3-pytest"}
INTERFACE_NAME = re.compile(r"^([a-z][a-z0-9_]*)/(?:msg|srv|action)/[A-Z][A-Za-z0-9]*$")
RUN_TAGS = ("depend", "exec_depend", "build_export_depend")


def packages() -> list[Path]:
    return sorted(p.parent for p in SRC.glob("*/package.xml"))


def key_of(module: str) -> str | None:
    """The rosdep key (or pip name, prefixed ``pip:``) of a top-level module; None = unknown."""
    if module in PIP_ONLY:
        return "pip:" + PIP_ONLY[module]
    if module in ROSDEP_KEYS:
        return ROSDEP_KEYS[module]
    if module.startswith("csad_") or module in ROS_NAMES or module.endswith(ROS_SUFFIXES):
        return module
    return None


def imports(pkg_dir: Path) -> dict[str, list[str]]:
    """Top-level modules imported by the package's Python code -> where (file:line)."""
    found: dict[str, list[str]] = {}
    # the package's modules and its launch files (installed in share/, run by ros2 launch)
    sources = [*(pkg_dir / pkg_dir.name).rglob("*.py"), *(pkg_dir / "launch").glob("*.py")]
    for py in sorted(sources):
        tree = ast.parse(py.read_text(), filename=str(py))
        for node in ast.walk(tree):
            if isinstance(node, ast.Constant) and isinstance(node.value, str):
                m = INTERFACE_NAME.match(node.value)
                names = [m.group(1)] if m else []
            elif isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            else:
                continue
            for name in names:
                top = name.split(".")[0]
                if top in sys.stdlib_module_names or top == pkg_dir.name:
                    continue
                found.setdefault(top, []).append(f"{py.relative_to(ROOT)}:{node.lineno}")
    return found


def declared(pkg_dir: Path) -> tuple[set[str], set[str]]:
    """(run-time keys from package.xml, pip names from ``<!-- pip: NAME -->`` comments)."""
    text = (pkg_dir / "package.xml").read_text()
    root = ET.fromstring(text)
    keys = {(e.text or "").strip() for tag in RUN_TAGS for e in root.iter(tag)}
    pips = set(re.findall(r"<!--\s*pip:\s*([A-Za-z0-9_.\-]+)", text))
    return keys, pips


def test_every_import_has_a_known_key():
    unknown = [f"{mod} ({where[0]})" for p in packages() for mod, where in imports(p).items()
               if key_of(mod) is None]
    assert not unknown, ("no rosdep key known for these imports; add the rosdistro key to "
                         f"ROSDEP_KEYS in {Path(__file__).name}: " + ", ".join(unknown))


def test_csad_imports_name_workspace_packages():
    names = {p.name for p in packages()}
    bad = [f"{p.name} imports {mod} ({where[0]})" for p in packages()
           for mod, where in imports(p).items() if mod.startswith("csad_") and mod not in names]
    assert not bad, "imports of csad_* modules that are no package under src/: " + "; ".join(bad)


@pytest.mark.parametrize("pkg_dir", packages(), ids=lambda p: p.name)
def test_package_xml_declares_exactly_what_is_imported(pkg_dir):
    used = imports(pkg_dir)
    keys, pips = declared(pkg_dir)
    need = {key_of(m): where for m, where in used.items() if key_of(m)}
    need_keys = {k for k in need if not k.startswith("pip:")}
    need_pips = {k[4:] for k in need if k.startswith("pip:")}
    allowed = need_keys | ALWAYS_ALLOWED | set(RUNTIME_ONLY.get(pkg_dir.name, {}))
    missing = sorted(need_keys - keys)
    extra = sorted(keys - allowed)
    missing_pip = sorted(need_pips - pips)
    extra_pip = sorted(pips - need_pips)
    problems = []
    if missing:
        problems.append("missing <exec_depend>: " + ", ".join(
            f"{k} (imported at {need[k][0]})" for k in missing))
    if extra:
        problems.append("declared but never imported: " + ", ".join(extra))
    if missing_pip:
        problems.append("pip-only imports without a <!-- pip: NAME --> comment: " + ", ".join(
            f"{k} (imported at {need['pip:' + k][0]})" for k in missing_pip))
    if extra_pip:
        problems.append("<!-- pip: --> comments for libraries never imported: "
                        + ", ".join(extra_pip))
    assert not problems, (f"{pkg_dir.name}/package.xml: " + "; ".join(problems)
                          + f" (python {Path(__file__).relative_to(ROOT)} --fix rewrites it)")


def test_pip_only_libraries_are_pinned():
    pinned = {re.split(r"[=<>~!\[ ]", line.strip(), maxsplit=1)[0].lower()
              for line in (ROOT / "requirements.txt").read_text().splitlines()
              if line.strip() and not line.lstrip().startswith("#")}
    used = {PIP_ONLY[m] for p in packages() for m in imports(p) if m in PIP_ONLY}
    assert used <= pinned, f"pip-only libraries not pinned in requirements.txt: {used - pinned}"


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """A cycle of ``graph`` as a path [a, b, ..., a], or None when it is a DAG."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(n: str) -> list[str] | None:
        state[n] = 1
        stack.append(n)
        for m in sorted(graph.get(n, ())):
            if state.get(m) == 1:
                return stack[stack.index(m):] + [m]
            if m not in state and (cycle := visit(m)):
                return cycle
        stack.pop()
        state[n] = 2
        return None

    for n in sorted(graph):
        if n not in state and (cycle := visit(n)):
            return cycle
    return None


def test_find_cycle_finds_one():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b", "c"}, "b": {"c"}, "c": set()}) is None


def test_package_dependencies_form_a_dag():
    names = {p.name for p in packages()}
    graph = {}
    for p in packages():
        keys, _ = declared(p)
        graph[p.name] = ({k for k in keys if k in names}
                         | {m for m in imports(p) if m in names}) - {p.name}
    cycle = find_cycle(graph)
    assert cycle is None, "package dependency cycle: " + " -> ".join(cycle)


def fix(pkg_dir: Path) -> bool:
    """Rewrite ``pkg_dir``'s run-time dependency lines from its imports; True when it changed."""
    xml = pkg_dir / "package.xml"
    text = xml.read_text()
    need = {key_of(m) for m in imports(pkg_dir)} - {None}
    need |= set(RUNTIME_ONLY.get(pkg_dir.name, {}))
    keys = sorted(k for k in need if not k.startswith("pip:"))
    order = sorted(keys, key=lambda k: (not k.startswith("csad_"), k.startswith("python3-"), k))
    block = [f"  <exec_depend>{k}</exec_depend>" for k in order]
    block += [f"  <!-- pip: {k[4:]} (requirements.txt; no rosdep key) -->"
              for k in sorted(need) if k.startswith("pip:")]
    dep_line = re.compile(r"^\s*(<(exec_depend|depend|build_export_depend)>.*</\2>"
                          r"|<!--\s*pip:.*-->)\s*$")
    lines = text.splitlines()
    kept = [ln for ln in lines if not dep_line.match(ln)]
    at = next(i for i, ln in enumerate(kept)
              if ln.strip().startswith(("<test_depend>", "<export>")))
    new = "\n".join(kept[:at] + block + kept[at:]) + "\n"
    if new != text:
        xml.write_text(new)
    return new != text


@pytest.mark.parametrize("pkg_dir", packages(), ids=lambda p: p.name)
def test_package_xml_is_a_valid_format_3_manifest(pkg_dir):
    """What colcon and rosdep read (catkin_pkg's parser, installed with colcon)."""
    catkin_pkg = pytest.importorskip("catkin_pkg.package")
    pkg = catkin_pkg.parse_package(str(pkg_dir / "package.xml"))
    pkg.validate()
    assert pkg.name == pkg_dir.name and pkg.package_format == 3


if __name__ == "__main__":
    if sys.argv[1:] != ["--fix"]:
        sys.exit("usage: python tests/common/test_package_deps.py --fix")
    for p in packages():
        if fix(p):
            print(f"rewrote {p.relative_to(ROOT)}/package.xml")
