"""One way for a training run to log to its own ``train.log``."""

from __future__ import annotations

import logging
import os


def log_to_run(logger: logging.Logger, out_dir: str, name: str = "train.log") -> None:
    """Send ``logger`` to ``out_dir/name`` only: a previous run's file handler is detached."""
    os.makedirs(out_dir, exist_ok=True)
    path = os.path.abspath(os.path.join(out_dir, name))
    for handler in list(logger.handlers):
        if isinstance(handler, logging.FileHandler) and handler.baseFilename != path:
            logger.removeHandler(handler)
            handler.close()
    if not any(getattr(h, "baseFilename", "") == path for h in logger.handlers):
        handler = logging.FileHandler(path)
        handler.setFormatter(logging.Formatter("%(asctime)s %(message)s"))
        logger.addHandler(handler)
    logger.setLevel(logging.INFO)
