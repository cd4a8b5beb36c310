"""``ros2 run csad_metrics reindex BAG``: make a bag whose recorder died whole again.

The job of ``ros2 bag reindex`` for this project's rosbag2/MCAP bags: each file left without
its summary (SIGKILL, power cut, disk full) is cut after its last complete chunk and given the
summary, chunk index and footer the writer would have written at close; metadata.yaml is
rewritten with the message counts the files really hold. Then rosbags' AnyReader and the mcap
library's ``make_reader`` open the bag. What is lost is what the recorder had not yet written:
at most its flush period (0.25 s). Complete files are left as they are. Exit code 0 when the
bag is whole, 1 when it is not a bag.
"""
from __future__ import annotations

import argparse
import sys

from csad_common.bag import BagError, reindex
from csad_common.cli import user_args


def main(argv=None):
    argv = user_args(argv)
    ap = argparse.ArgumentParser(prog="reindex", description=__doc__.split("\n\n")[1])
    ap.add_argument("bag", help="bag directory")
    args = ap.parse_args(argv)
    try:
        rep = reindex(args.bag)
    except BagError as exc:
        print(f"reindex: {exc}", file=sys.stderr)
        return 1
    except OSError as exc:
        print(f"reindex: {args.bag}: {exc.strerror or exc}", file=sys.stderr)
        return 1
    print(rep.line())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
