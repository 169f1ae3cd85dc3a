"""Same as ``hoigpt bench verify``: kept so ``python bench/bench_verify.py`` still runs."""

import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from hoigpt_ros.cli import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main(["bench", "verify", *sys.argv[1:]]))
