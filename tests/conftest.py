"""Shared test set-up: every test process gets its own ROS domain and localhost discovery; every
test says its kind (core / ros / system); the repository's pytest.ini applies also where pytest
was started from a package (``colcon test`` runs it in src/<pkg>, whose setup.cfg names the
package's tests)."""
import configparser
import os
import sys
from pathlib import Path

import pytest

TEST_DOMAIN_MAX = 69            # scripts/run_helpers.py: run_4corner.sh takes the domains above
DDS_PORT_BASE, DDS_DOMAIN_GAIN = 7400, 250
DOMAIN_LOCKS = Path(os.environ.get("CSAD_DOMAIN_LOCKS", "/tmp/csad-test-domains"))
_domain_lock = None             # the open, locked file of this process's domain (held until exit)


def _domain_ports_bound(domain: int) -> bool:
    """A DDS participant of ``domain`` on this host: a UDP port of its range is bound."""
    lo = DDS_PORT_BASE + DDS_DOMAIN_GAIN * domain
    for f in ("/proc/self/net/udp", "/proc/self/net/udp6"):
        try:
            with open(f) as fh:
                next(fh, None)
                for line in fh:
                    parts = line.split()
                    if len(parts) > 1 and ":" in parts[1] \
                            and lo <= int(parts[1].rsplit(":", 1)[1], 16) < lo + DDS_DOMAIN_GAIN:
                        return True
        except OSError:
            pass
    return False


def _claim_domain() -> int:
    """A ROS domain of our own among 1..TEST_DOMAIN_MAX: an exclusive flock on
    DOMAIN_LOCKS/<d>.lock for the life of this process (the kernel drops it when the process
    dies) on a domain no participant uses yet. Test processes of other people on the same host
    (8 share this machine) then never see each other's nodes."""
    global _domain_lock
    import fcntl
    DOMAIN_LOCKS.mkdir(parents=True, exist_ok=True)
    start = os.getpid() % TEST_DOMAIN_MAX
    for busy_ok in (False, True):
        for k in range(TEST_DOMAIN_MAX):
            d = (start + k) % TEST_DOMAIN_MAX + 1
            fh = open(DOMAIN_LOCKS / f"{d}.lock", "w")
            try:
                fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                fh.close()
                continue
            if not busy_ok and _domain_ports_bound(d):
                fh.close()
                continue
            _domain_lock = fh
            return d
    return start + 1            # every domain locked: share one, as before


os.environ.setdefault("ROS_PYTHON_CHECK_FIELDS", "1")
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
# the caller's domain if it chose one, else one of our own
if not os.environ.get("ROS_DOMAIN_ID"):
    os.environ["ROS_DOMAIN_ID"] = str(_claim_domain())
# localhost discovery is not isolation: DDS bound to the loopback interface
if os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST":
    _XML = str(Path(__file__).resolve().parents[1] / "config" / "fastdds" / "loopback.xml")
    os.environ.setdefault("FASTRTPS_DEFAULT_PROFILES_FILE", _XML)
    os.environ.setdefault("FASTDDS_DEFAULT_PROFILES_FILE", _XML)


KINDS = ("core", "ros", "system")
REPO_INI = Path(__file__).resolve().parents[1] / "pytest.ini"


def pytest_addoption(parser):
    parser.addini("csad_require_kind", type="bool", default=False,
                  help="fail collection when a test has none of the markers core / ros / "
                       "system (every test file says what kind of test it is)")


def _repo_ini() -> dict:
    """The [pytest] section of the repository's pytest.ini."""
    cp = configparser.ConfigParser(interpolation=None)
    cp.read(REPO_INI)
    return dict(cp["pytest"]) if cp.has_section("pytest") else {}


def pytest_report_header(config):
    how = "locked for this run" if _domain_lock is not None else "the caller's"
    return (f"ROS_DOMAIN_ID={os.environ['ROS_DOMAIN_ID']} ({how}), discovery "
            f"{os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE']}, ROS_PYTHON_CHECK_FIELDS="
            f"{os.environ['ROS_PYTHON_CHECK_FIELDS']}")


def pytest_configure(config):
    """Started elsewhere (colcon test: src/<pkg>/setup.cfg): take the markers, the warning
    filters and csad_require_kind from the repository's pytest.ini, so that it stays the one
    configuration."""
    inipath = getattr(config, "inipath", None)
    require = None
    if inipath is None or Path(inipath).resolve() != REPO_INI:
        ini = _repo_ini()
        for key in ("markers", "filterwarnings"):
            for line in ini.get(key, "").splitlines():
                if line.strip():
                    config.addinivalue_line(key, line.strip())
        require = ini.get("csad_require_kind", "false").strip().lower() in ("1", "true", "yes")
        if any(o.startswith("csad_require_kind=") for o in config.option.override_ini or ()):
            require = None                  # -o csad_require_kind=... on the command line
    config.stash[_REQUIRE] = config.getini("csad_require_kind") if require is None else require


def _unmarked(items):
    """{file: count} of the collected tests that carry none of KINDS."""
    files: dict[str, int] = {}
    for item in items:
        if not any(item.get_closest_marker(k) for k in KINDS):
            path = str(Path(str(item.fspath)).relative_to(Path(__file__).resolve().parents[1]))
            files[path] = files.get(path, 0) + 1
    return files


def pytest_collection_finish(session):
    config = session.config
    files = _unmarked(session.items)
    config.stash[_UNMARKED] = files
    if files and config.stash[_REQUIRE]:
        listing = "\n".join(f"  {f} ({n} test{'s' if n > 1 else ''})"
                             for f, n in sorted(files.items()))
        raise pytest.UsageError(
            "tests without a kind marker (core, ros or system; pytest.ini csad_require_kind "
            "is true): give each file a module-level pytestmark = pytest.mark.<kind>, or mark "
            "the tests one by one where a file mixes kinds:\n" + listing)


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_call(item):
    """A ``core`` test leaves rclpy uninitialised (core means no rclpy): one that returns with
    the default context up is noted (and fails with csad_require_kind)."""
    outcome = yield
    if item.get_closest_marker("core") is None or "rclpy" not in sys.modules:
        return
    rclpy = sys.modules["rclpy"]
    if getattr(rclpy, "ok", None) and rclpy.ok():
        rclpy.try_shutdown()
        item.config.stash.setdefault(_CORE_WITH_ROS, []).append(item.nodeid)
        if item.config.stash[_REQUIRE] and outcome.excinfo is None:
            pytest.fail("a core test initialised rclpy (mark it ros, or keep ROS out of it)",
                        pytrace=False)


def pytest_terminal_summary(terminalreporter, exitstatus, config):
    files = config.stash.get(_UNMARKED, {})
    if files:
        terminalreporter.write_line(
            f"note: {sum(files.values())} tests in {len(files)} files have no kind marker "
            f"(core/ros/system): {', '.join(sorted(files))}")
    rosy = config.stash.get(_CORE_WITH_ROS, [])
    if rosy:
        terminalreporter.write_line(
            f"note: {len(rosy)} core tests initialised rclpy: {', '.join(rosy[:10])}")


_UNMARKED = pytest.StashKey[dict]()
_REQUIRE = pytest.StashKey[bool]()
_CORE_WITH_ROS = pytest.StashKey[list]()


@pytest.fixture
def ros():
    """rclpy initialised for one test (nodes in-process, on the test's own domain)."""
    import rclpy
    rclpy.init()
    yield
    rclpy.try_shutdown()


# ---------------------------------------------------------------- the per-test watchdog (#14)
#: a test (setup, call and teardown) running longer than this many seconds is a hang: every
#: thread's stack is printed and the process ends with WATCHDOG_EXIT, so that CI names the test
#: and the place instead of running out of time. The longest test takes about 4 minutes; 0 or a
#: negative value: off.
WATCHDOG_ENV, WATCHDOG_DEFAULT_S, WATCHDOG_EXIT = "CSAD_TEST_WATCHDOG_S", 900.0, 70
#: the C-level backstop fires this much later, should the Python timer never get the GIL
WATCHDOG_BACKSTOP_S = 30.0
#: the most the native stacks (gdb) may take
WATCHDOG_GDB_S = 90.0
_watchdog_fd = None             # a copy of the real stderr (pytest captures fd 2 during a test)


def _watchdog_s() -> float:
    raw = os.environ.get(WATCHDOG_ENV, "").strip()
    try:
        return float(raw) if raw else WATCHDOG_DEFAULT_S
    except ValueError:
        raise pytest.UsageError(f"{WATCHDOG_ENV}={raw!r}: expected seconds (a number)")


def pytest_sessionstart(session):
    """Keep the real stderr for the watchdog (capture is suspended between the hooks)."""
    global _watchdog_fd
    _watchdog_s()                       # a bad value refused before any test runs
    if _watchdog_fd is None:
        _watchdog_fd = os.dup(sys.__stderr__.fileno())


def _kill_children():
    """SIGKILL the processes this one started (their groups, for start_new_session ones): a
    hung test leaves no bridge or node behind."""
    import signal
    me = os.getpid()
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            with open(f"/proc/{d}/stat") as fh:
                ppid = int(fh.read().rsplit(")", 1)[1].split()[1])
            if ppid != me:
                continue
            pid = int(d)
            if os.getpgid(pid) == pid:
                os.killpg(pid, signal.SIGKILL)
            else:
                os.kill(pid, signal.SIGKILL)
        except (OSError, ValueError, IndexError):
            pass


def _native_stacks(fd: int):
    """Every thread's kernel wait channel and, with gdb installed (CSAD_TEST_WATCHDOG_GDB=0:
    not), its native stack: a hang on a futex shows whose mutex it is."""
    import shutil
    import subprocess
    lines = []
    for tid in sorted(os.listdir("/proc/self/task"), key=int):
        try:
            task = f"/proc/self/task/{tid}"
            with open(f"{task}/comm") as c, open(f"{task}/wchan") as w:
                lines.append(f"  {tid} {c.read().strip()}: {w.read().strip() or '-'}")
        except OSError:
            pass
    os.write(fd, ("[watchdog] threads (tid name: wchan)\n" + "\n".join(lines) + "\n").encode())
    gdb = shutil.which("gdb")
    if gdb is None or os.environ.get("CSAD_TEST_WATCHDOG_GDB", "1") == "0":
        return
    os.write(fd, b"[watchdog] native stacks (gdb)\n")
    try:
        subprocess.run([gdb, "-p", str(os.getpid()), "-batch", "-nx", "-ex",
                        "thread apply all bt 30"], stdout=fd, stderr=subprocess.DEVNULL,
                       stdin=subprocess.DEVNULL, timeout=WATCHDOG_GDB_S)
    except (OSError, subprocess.SubprocessError) as exc:
        os.write(fd, f"[watchdog] gdb failed: {exc}\n".encode())


def _watchdog_fire(nodeid: str, limit_s: float):
    import faulthandler
    fd = _watchdog_fd if _watchdog_fd is not None else sys.__stderr__.fileno()
    # the backstop later than gdb's own limit: the native stacks are not cut short
    faulthandler.dump_traceback_later(WATCHDOG_GDB_S + WATCHDOG_BACKSTOP_S, exit=True, file=fd)
    os.write(fd, (f"\n[watchdog] {nodeid} still running after {limit_s:g} s ({WATCHDOG_ENV}):"
                  f" a hang; every thread's stack, then exit {WATCHDOG_EXIT}\n").encode())
    faulthandler.dump_traceback(file=fd, all_threads=True)
    _native_stacks(fd)
    _kill_children()
    os.write(fd, f"[watchdog] {nodeid}: hung, process ended\n".encode())
    os._exit(WATCHDOG_EXIT)


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item, nextitem):
    """Arm the watchdog for the test's setup, call and teardown: a Python timer prints the
    test's name and every thread's stack and ends the process; faulthandler's own C thread
    does the same WATCHDOG_BACKSTOP_S later if the timer never ran (a thread holding the GIL)."""
    import faulthandler
    import threading
    limit_s = _watchdog_s()
    if limit_s <= 0:
        yield
        return
    timer = threading.Timer(limit_s, _watchdog_fire, args=(item.nodeid, limit_s))
    timer.daemon = True
    timer.name = "csad-test-watchdog"
    fd = _watchdog_fd if _watchdog_fd is not None else sys.__stderr__.fileno()
    timer.start()
    faulthandler.dump_traceback_later(limit_s + WATCHDOG_BACKSTOP_S, exit=True, file=fd)
    try:
        yield
    finally:
        timer.cancel()
        faulthandler.cancel_dump_traceback_later()
