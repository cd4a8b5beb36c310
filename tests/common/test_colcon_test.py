"""``colcon test`` finds the tests: the tests live in the repository's tests/, and each package's
setup.cfg names its directories there (``[tool:pytest] testpaths``) and declares pytest as its
test dependency (colcon runs pytest only for a package that declares it). Every tests/ directory
with tests belongs to exactly one package, so ``colcon test`` (all packages) runs the suite."""
import configparser
import os
import shutil
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = sorted(p.parent for p in (ROOT / "src").glob("*/package.xml"))


def _cfg(pkg_dir):
    cp = configparser.ConfigParser(interpolation=None)
    cp.read(pkg_dir / "setup.cfg")
    return cp


@pytest.mark.core
@pytest.mark.parametrize("pkg_dir", PACKAGES, ids=lambda p: p.name)
def test_setup_cfg_names_existing_test_directories_and_pytest(pkg_dir):
    cp = _cfg(pkg_dir)
    assert cp.has_option("tool:pytest", "testpaths"), f"{pkg_dir.name}/setup.cfg: no testpaths"
    for rel in cp.get("tool:pytest", "testpaths").split():
        d = (pkg_dir / rel).resolve()
        assert d.parent == ROOT / "tests" and any(d.glob("test_*.py")), \
            f"{pkg_dir.name}/setup.cfg: {rel} is no test directory of tests/"
    assert "pytest" in cp.get("options.extras_require", "test", fallback="").split(), \
        f"{pkg_dir.name}/setup.cfg: [options.extras_require] test = pytest is missing"


@pytest.mark.core
def test_every_test_directory_belongs_to_one_package():
    owners = {}
    for pkg_dir in PACKAGES:
        for rel in _cfg(pkg_dir).get("tool:pytest", "testpaths", fallback="").split():
            owners.setdefault((pkg_dir / rel).resolve().name, []).append(pkg_dir.name)
    dirs = sorted(d.name for d in (ROOT / "tests").iterdir()
                  if d.is_dir() and any(d.glob("test_*.py")))
    orphans = [d for d in dirs if d not in owners]
    shared = {d: o for d, o in owners.items() if len(o) > 1}
    assert not orphans, f"tests/ directories no package's setup.cfg names (colcon test skips " \
                        f"them): {orphans}"
    assert not shared, f"tests/ directories named by more than one package: {shared}"


@pytest.mark.system
@pytest.mark.skipif(shutil.which("colcon") is None, reason="colcon not on PATH")
def test_colcon_test_runs_the_packages_tests(tmp_path):
    """``colcon test --packages-select csad_guidance`` runs tests/guidance (results outside the
    workspace's build/ and log/)."""
    env = {k: v for k, v in os.environ.items() if k != "ROS_DOMAIN_ID"}
    r = subprocess.run(["colcon", "--log-base", str(tmp_path / "log"), "test",
                        "--packages-select", "csad_guidance",
                        "--test-result-base", str(tmp_path / "results")],
                       cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    suite = ET.parse(tmp_path / "results" / "csad_guidance" / "pytest.xml").getroot()
    if suite.tag == "testsuites":
        suite = suite[0]
    n_files = len(list((ROOT / "tests" / "guidance").glob("test_*.py")))
    assert int(suite.get("tests")) >= n_files and int(suite.get("failures")) == 0 \
        and int(suite.get("errors")) == 0, ET.tostring(suite)[:2000]
