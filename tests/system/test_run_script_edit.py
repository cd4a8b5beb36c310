"""scripts/run_4corner.sh is one block that bash parses whole before it runs it: a file edited
in place during a run does not change the run (a 1-hour run once ended with exit 2 when the
script was edited under it: bash reads a plain script as it goes). Run here in a scratch copy
of the project with stand-ins for setup.sh, the environment and the helpers: quick, no ROS."""
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "scripts" / "run_4corner.sh"

pytestmark = pytest.mark.system


def _scratch(tmp_path: Path) -> Path:
    root = tmp_path / "proj"
    (root / "scripts").mkdir(parents=True)
    (root / "config" / "profiles").mkdir(parents=True)
    shutil.copy(SCRIPT, root / "scripts" / "run_4corner.sh")
    (root / "config" / "profiles" / "lab2.yaml").write_text("{}\n")
    (root / ".csad_env.sh").write_text("true\n")
    # setup.sh: says it started, then gives the test time to edit the script
    (root / "scripts" / "setup.sh").write_text(
        f'touch "{tmp_path}/setup_started"; sleep 2\n')
    # the helpers: the first call (the profile check) records itself and fails, so the
    # script ends there with its "bad profile" exit 2
    (root / "scripts" / "run_helpers.py").write_text(
        "import sys\n"
        f"open({str(tmp_path / 'helper_called')!r}, 'w').write(' '.join(sys.argv[1:]))\n"
        "sys.exit(1)\n")
    return root


def test_editing_the_script_in_place_during_a_run_does_not_change_the_run(tmp_path):
    root = _scratch(tmp_path)
    script = root / "scripts" / "run_4corner.sh"
    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}")
    p = subprocess.Popen(["bash", str(script)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         text=True, env=env, cwd=tmp_path)
    deadline = time.monotonic() + 60
    while not (tmp_path / "setup_started").exists():
        assert p.poll() is None and time.monotonic() < deadline, p.communicate()
        time.sleep(0.02)
    # an edit in place (same inode, as an editor that rewrites the file does): from the line
    # after setup.sh on, the text now says "exit 7"
    text = script.read_bytes()
    at = text.index(b"\n", text.index(b'bash "$ROOT/scripts/setup.sh"')) + 1
    with open(script, "r+b") as f:
        f.seek(at)
        f.write(b"exit 7\n" + b"#" * (len(text) - at - 8) + b"\n")
    out, err = p.communicate(timeout=60)
    # the run went on with the script it started with: the profile check, then exit 2
    assert (tmp_path / "helper_called").read_text().startswith("profile "), out + err
    assert p.returncode == 2, out + err
