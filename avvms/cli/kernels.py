"""`avvms kernels`: compile the plant's and the autopilot's numba kernels now (or load them from the cache)."""

from __future__ import annotations

import argparse
import logging


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """No flags: the kernels are those of the installed packages."""


def main(args: argparse.Namespace) -> int:
    from avvms.kernels import warm_up

    logging.basicConfig(level=logging.ERROR)
    seconds = warm_up()
    print("avvms kernels: ready (" + ", ".join(f"{k} {v:.1f} s" for k, v in seconds.items()) + ")", flush=True)
    return 0
