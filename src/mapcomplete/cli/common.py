"""Helpers shared by the CLI commands: map arguments, JSON output, progress bars."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from mapcomplete.grid import OccupancyGrid

__all__ = ["add_map_options", "load_map_arg", "print_json", "progress_enabled"]


def add_map_options(parser: argparse.ArgumentParser) -> None:
    """Options that say how to read an image map (ignored for YAML and npz)."""
    parser.add_argument("--resolution", type=float, default=None, metavar="M",
                        help="metres per pixel, required for plain images")
    parser.add_argument("--occupied-thresh", type=float, default=None, metavar="P",
                        help="images only: darkness in [0,1] above which a pixel is an obstacle "
                             "(default: map_server's trinary rule)")
    parser.add_argument("--negate", action="store_true", help="images only: white means occupied")


def load_map_arg(path: str, args: argparse.Namespace) -> OccupancyGrid:
    from mapcomplete.mapio import load_map

    return load_map(path, resolution_m=args.resolution, threshold=args.occupied_thresh, negate=args.negate)


def print_json(obj: Any) -> None:
    sys.stdout.write(json.dumps(obj, indent=2, sort_keys=True) + "\n")


def progress_enabled(args: argparse.Namespace) -> bool:
    """Progress bars go to stderr unless --quiet or stderr is not a terminal."""
    return not getattr(args, "quiet", False) and sys.stderr.isatty()
