"""Tokenizer speed: encode+decode of a 300-frame sequence, onnxruntime vs torch.

Same as ``hoigpt bench tokenizer``; ``--train-step`` also times training steps of the
config (batch 64 x 64 frames).

    python bench/bench_tokenizer.py [--model DIR] [--config C] [--threads 2] [--train-step]
"""

import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from hoigpt_ros.cli.tokenizer import main_bench  # noqa: E402

if __name__ == "__main__":
    sys.exit(main_bench())
