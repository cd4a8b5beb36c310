#!/usr/bin/env python3
"""The Python side of scripts/run_4corner.sh. Every value comes in as an argument (never as code).

  run_helpers.py profile FILE          check a profile (every node's parameters, the graph's
                                       description); print its feedback
  run_helpers.py summary RUN_DIR       print the metrics table of RUN_DIR/summary.json
  run_helpers.py completed RUN_DIR     exit 0 when the test completed, 3 when not
  run_helpers.py domains               print "LO HI": the run script's domain range (below)
  run_helpers.py domain-free DOMAIN [WAIT_S]
                                       exit 0 when no other ROS participant is on the domain,
                                       else print what was found and exit 1
  run_helpers.py shm-clean             remove Fast DDS shared-memory files of dead processes

Every failure is one line on stderr and a non-zero exit.

Domains. A Fast DDS participant of domain d uses UDP ports 7400 + 250 d + offsets (offsets
below 250). They must stay below the Linux ephemeral range (net.ipv4.ip_local_port_range), where
the kernel hands out ports to any socket and a port of the domain can already be taken. The test
suite uses domains 1..TEST_DOMAIN_MAX (scripts/test.sh, tests/conftest.py); run_4corner.sh takes
TEST_DOMAIN_MAX + 1 up to the highest domain whose ports stay below the ephemeral range.
"""
from __future__ import annotations

import os
import sys
import time

DDS_PORT_BASE = 7400
DDS_DOMAIN_GAIN = 250
#: The test suite's domains are 1..TEST_DOMAIN_MAX (scripts/test.sh and tests/conftest.py).
TEST_DOMAIN_MAX = 69
SHM_DIR = "/dev/shm"


def fail(msg: str, code: int = 2):
    print(f"run_4corner: {msg}", file=sys.stderr)
    raise SystemExit(code)


def one_line(text) -> str:
    return " ".join(str(text).split())


# ---------------------------------------------------------------- profile
def cmd_profile(path: str) -> int:
    try:
        from csad_bringup.pipeline import check
        pipe = check(path)
    except Exception as exc:  # noqa: BLE001 - any bad profile: one line
        fail(f"profile {path}: {one_line(exc)}")
    print(pipe.feedback)
    return 0


# ---------------------------------------------------------------- summary
def _summary(run_dir: str) -> dict:
    import json
    path = os.path.join(run_dir, "summary.json")
    try:
        with open(path) as fh:
            return json.load(fh)
    except (OSError, ValueError) as exc:
        fail(f"cannot read {path}: {one_line(exc)}")


def cmd_summary(run_dir: str) -> int:
    s = _summary(run_dir)
    rows = [("target (estimated pose)", s["metrics"])]
    if "metrics_truth" in s:
        rows.append(("target (true pose)", s["metrics_truth"]))
    if "metrics_reference" in s:
        rows.append(("governed reference", s["metrics_reference"]))
    print(f"test {'complete' if s['completed'] else 'INCOMPLETE'} at t = {s['t_end_s']:.2f} s; "
          "legs switched at " + ", ".join(f"{t:.1f}" for t in s["leg_switch_s"]) + " s")
    print("| error against | IAE | IAEW | IADC | energy (J) |\n|---|---|---|---|---|")
    for name, m in rows:
        t = m["total"]
        print(f"| {name} | {t['iae']:.2f} | {t['iaew']:.2f} | {t['iadc']:.2f} | "
              f"{t['energy']:.3f} |")
    return 0


def cmd_completed(run_dir: str) -> int:
    return 0 if _summary(run_dir).get("completed") else 3


# ---------------------------------------------------------------- domains
def ephemeral_low(path: str = "/proc/sys/net/ipv4/ip_local_port_range") -> int:
    try:
        with open(path) as fh:
            return int(fh.read().split()[0])
    except (OSError, ValueError, IndexError):
        return 32768          # the Linux default


def max_domain(eph_low: int) -> int:
    """The highest domain whose ports (7400 + 250 d .. + 249) stay below ``eph_low``."""
    return (eph_low - DDS_PORT_BASE - DDS_DOMAIN_GAIN) // DDS_DOMAIN_GAIN


def cmd_domains() -> int:
    low = ephemeral_low()
    hi = min(max_domain(low), 232)
    lo = TEST_DOMAIN_MAX + 1
    if hi < lo:
        fail(f"the ephemeral port range starts at {low}: no domain above the test suite's "
             f"1..{TEST_DOMAIN_MAX} keeps its ports below it; set ROS_DOMAIN_ID or widen "
             "net.ipv4.ip_local_port_range")
    print(lo, hi)
    return 0


def domain_ports_bound(domain: int) -> list[int]:
    """UDP ports of ``domain``'s range (7400 + 250 d .. + 249) bound on this host (in this
    network namespace): a DDS participant of the domain is here. Read from /proc/self/net."""
    lo = DDS_PORT_BASE + DDS_DOMAIN_GAIN * domain
    hi = lo + DDS_DOMAIN_GAIN - 1
    ports = set()
    for f in ("/proc/self/net/udp", "/proc/self/net/udp6"):
        try:
            with open(f) as fh:
                next(fh, None)
                for line in fh:
                    parts = line.split()
                    if len(parts) > 1 and ":" in parts[1]:
                        port = int(parts[1].rsplit(":", 1)[1], 16)
                        if lo <= port <= hi:
                            ports.add(port)
        except OSError:
            pass
    return sorted(ports)


def cmd_domain_free(domain: str, wait_s: str = "6.0") -> int:
    """Another participant on ``domain``: its UDP ports bound on this host (immediate), and what
    discovery shows of it within ``wait_s`` (a plant, /clock publishers, other nodes)."""
    try:
        d = int(domain)
        wait = float(wait_s)
    except ValueError:
        fail(f"domain-free: bad arguments {domain!r} {wait_s!r}")
    ports = domain_ports_bound(d)
    if not ports:
        return 0          # no participant of the domain on this host
    import rclpy
    from rclpy.context import Context
    ctx = Context()
    rclpy.init(context=ctx, domain_id=d)
    try:
        node = rclpy.create_node("csad_domain_probe", context=ctx, enable_rosout=False,
                                 start_parameter_services=False)
        me = node.get_fully_qualified_name()
        t_end = time.monotonic() + wait
        found: list[str] = []
        clock = 0
        while time.monotonic() < t_end:
            names = sorted({f"{ns.rstrip('/')}/{n}" for n, ns in
                            node.get_node_names_and_namespaces()} - {me})
            clock = node.count_publishers("/clock")
            if names:
                # the node names come a little after the endpoints: wait for the rest
                time.sleep(0.3)
                names = sorted({f"{ns.rstrip('/')}/{n}" for n, ns in
                                node.get_node_names_and_namespaces()} - {me})
                clock = node.count_publishers("/clock")
                found = names
                break
            time.sleep(0.05)
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)
    if not found and not clock:
        print(f"{len(ports)} DDS port(s) of the domain bound ({', '.join(map(str, ports[:6]))}"
              f"{' ...' if len(ports) > 6 else ''}): a participant that showed no ROS node in "
              f"{wait:g} s")
        return 1
    plants = [n for n in found if n.rsplit("/", 1)[-1] == "plant"]
    what = []
    if plants:
        what.append(f"a plant ({', '.join(plants)})")
    if clock:
        what.append(f"{clock} /clock publisher(s)")
    others = [n for n in found if n not in plants]
    if others:
        what.append(f"{len(others)} other node(s): {', '.join(others[:6])}"
                    + (" ..." if len(others) > 6 else ""))
    print("; ".join(what))
    return 1


# ---------------------------------------------------------------- shared memory
def _locked_inodes() -> set[tuple[int, int, int]]:
    """(major, minor, inode) of every file a live process holds a lock on (/proc/locks: the
    kernel drops the locks of a process that dies)."""
    out = set()
    try:
        with open("/proc/locks") as fh:
            for line in fh:
                parts = line.split()
                if "->" in parts:        # a waiter, not a holder
                    continue
                for p in parts:
                    if p.count(":") == 2:
                        maj, mnr, ino = p.split(":")
                        try:
                            out.add((int(maj, 16), int(mnr, 16), int(ino)))
                        except ValueError:
                            pass
                        break
    except OSError:
        pass
    return out


def _mapped_or_open() -> set[str]:
    """Files of /dev/shm that a live process has mapped or open."""
    used: set[str] = set()
    prefix = SHM_DIR + "/"
    for pid in os.listdir("/proc"):
        if not pid.isdigit():
            continue
        try:
            with open(f"/proc/{pid}/maps") as fh:
                for line in fh:
                    i = line.find(prefix)
                    if i >= 0:
                        used.add(os.path.basename(line[i:].split()[0]))
        except OSError:
            pass
        try:
            for fd in os.listdir(f"/proc/{pid}/fd"):
                try:
                    tgt = os.readlink(f"/proc/{pid}/fd/{fd}")
                except OSError:
                    continue
                if tgt.startswith(prefix):
                    used.add(os.path.basename(tgt.split(" (deleted)")[0]))
        except OSError:
            pass
    return used


def fastdds_group(name: str) -> str | None:
    """The segment a Fast DDS shared-memory file belongs to (``fastrtps_X``, its ``_el`` lock
    file and its ``sem.fastrtps_X_mutex``), or None for a file that is not Fast DDS's."""
    base = name
    if base.startswith("sem."):
        base = base[4:]
        if base.endswith("_mutex"):
            base = base[:-6]
    if not base.startswith("fastrtps_"):
        return None
    if base.endswith("_el"):
        base = base[:-3]
    return base


def shm_clean(min_age_s: float = 1.0, shm_dir: str = SHM_DIR) -> list[str]:
    """Remove the Fast DDS segments whose owner process is dead.

    Fast DDS's owner of a segment ``fastrtps_X`` (a participant's buffers, or a port) holds an
    exclusive flock on ``fastrtps_X_el`` for as long as it lives; other participants map the
    segment too, so a mapping says nothing about the owner, the lock does. A segment whose lock
    file nobody holds (and is older than ``min_age_s``: not one being created) is removed with
    its files; one without a lock file only when no live process maps or opens any of them."""
    try:
        names = os.listdir(shm_dir)
    except OSError:
        return []
    groups: dict[str, list[str]] = {}
    for n in names:
        g = fastdds_group(n)
        if g is not None:
            groups.setdefault(g, []).append(n)
    if not groups:
        return []
    locked = _locked_inodes()
    used = None
    now = time.time()
    removed = []
    for g, files in sorted(groups.items()):
        el = os.path.join(shm_dir, g + "_el")
        try:
            if os.path.exists(el):
                st = os.stat(el)
                if (os.major(st.st_dev), os.minor(st.st_dev), st.st_ino) in locked:
                    continue                            # the owner lives
                if now - st.st_mtime < min_age_s:
                    continue                            # being created
            else:
                if used is None:
                    used = _mapped_or_open()
                if any(f in used for f in files):
                    continue
                if any(now - os.stat(os.path.join(shm_dir, f)).st_mtime < min_age_s
                       for f in files):
                    continue
        except OSError:
            continue
        for f in files:
            try:
                os.unlink(os.path.join(shm_dir, f))
                removed.append(f)
            except OSError:
                pass
    return removed


def cmd_shm_clean() -> int:
    removed = shm_clean()
    if removed:
        print(f"removed {len(removed)} Fast DDS shared-memory file(s) of dead processes")
    return 0


COMMANDS = {"profile": (cmd_profile, 1, 1), "summary": (cmd_summary, 1, 1),
            "completed": (cmd_completed, 1, 1), "domains": (cmd_domains, 0, 0),
            "domain-free": (cmd_domain_free, 1, 2), "shm-clean": (cmd_shm_clean, 0, 0)}


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if not argv or argv[0] not in COMMANDS:
        fail(f"run_helpers: expected one of {', '.join(COMMANDS)}")
    fn, lo, hi = COMMANDS[argv[0]]
    args = argv[1:]
    if not lo <= len(args) <= hi:
        fail(f"run_helpers {argv[0]}: expected {lo}..{hi} arguments, got {len(args)}")
    return fn(*args)


if __name__ == "__main__":
    sys.exit(main())
