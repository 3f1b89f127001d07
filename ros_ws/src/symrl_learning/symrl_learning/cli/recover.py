"""recover: a bag its recorder did not close, rewritten as a complete bag (like ``ros2 bag reindex``).

    recover BAG --out NEW_BAG

A recorder killed with SIGKILL, or a power cut, leaves the bag's MCAP file
without its summary and the bag without metadata.yaml; every chunk flushed
before (the recorder flushes once a second) is still there. This reads the
file as a stream up to its last complete record and writes NEW_BAG, a
complete bag with the same topics, messages and custom data (plus
``recovered_from`` and ``recovered_messages``); BAG is left as it was.
``learn`` recovers such a bag by itself, with a warning.
Exit status: 0 done, 2 nothing to recover or NEW_BAG exists.
"""

from __future__ import annotations

import argparse
import sys

from symrl_learning.io.bags import BagError, is_incomplete, recover_bag


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="recover", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("bag", help="the bag directory its recorder did not close")
    ap.add_argument("--out", required=True, help="the complete bag to write (must not exist)")
    args = ap.parse_args(argv)
    if not is_incomplete(args.bag):
        print(f"recover: error: {args.bag} is not an incomplete bag (an .mcap file and no metadata.yaml)",
              file=sys.stderr)
        return 2
    try:
        counts = recover_bag(args.bag, args.out)
    except BagError as err:
        print(f"recover: error: {err}", file=sys.stderr)
        return 2
    print(f"recover: {args.out}: {sum(counts.values())} messages ({counts})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
