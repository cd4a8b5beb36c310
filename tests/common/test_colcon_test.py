"""``colcon test`` finds the tests: the tests live in the repository's tests/, and each package's
setup.cfg names its directories there (``[tool:pytest] testpaths``) and declares pytest as its
test dependency (colcon runs pytest only for a package that declares it). Every tests/ directory
with tests belongs to exactly one package, so ``colcon test`` (all packages) runs the suite."""
import configparser
from pathlib import Path

import pytest

pytestmark = pytest.mark.core

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = sorted(p.parent for p in (ROOT / "src").glob("*/package.xml"))


def _cfg(pkg_dir):
    cp = configparser.ConfigParser(interpolation=None)
    cp.read(pkg_dir / "setup.cfg")
    return cp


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
