"""The recorder ends with the run that started it (issue 10.12), also where no PR_SET_PDEATHSIG
is set (the real ros2cli): its parent watchdog (CSAD_PARENT_PID) ends it with SIGTERM, and it
closes its bag."""
import os
import subprocess
import sys
import time

import pytest
import yaml

pytestmark = pytest.mark.system


def test_recorder_closes_its_bag_and_exits_when_its_run_dies(tmp_path):
    parent = subprocess.Popen(["sleep", "600"])
    bag = tmp_path / "bag"
    env = dict(os.environ, CSAD_PARENT_PID=str(parent.pid))
    rec = subprocess.Popen([sys.executable, "-c",
                            "import sys; from csad_metrics.record import main; "
                            "sys.exit(main(['record', '-o', sys.argv[1]]))", str(bag)],
                           env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        t_end = time.monotonic() + 30
        while time.monotonic() < t_end and not bag.exists():
            time.sleep(0.1)
        assert bag.exists(), "the recorder did not start its bag"
        parent.kill()
        parent.wait()
        rc = rec.wait(timeout=30)
        assert rc == 0, rec.stdout.read()
        info = yaml.safe_load((bag / "metadata.yaml").read_text())
        assert "rosbag2_bagfile_information" in info
    finally:
        for p in (rec, parent):
            if p.poll() is None:
                p.kill()
                p.wait()
