"""``mapcomplete info MAP``: size, resolution, extent and areas of a map file."""

from __future__ import annotations

import argparse
from typing import Any

from mapcomplete.cli.common import add_map_options, load_map_arg, print_json
from mapcomplete.grid import OccupancyGrid

ORDER = 10


def map_info(grid: OccupancyGrid) -> dict[str, Any]:
    w_m, h_m = grid.extent_m
    return {
        "width": grid.width,
        "height": grid.height,
        "resolution_m": grid.resolution_m,
        "extent_m": [w_m, h_m],
        "origin": list(grid.origin.as_tuple()),
        "free_m2": grid.free_m2,
        "occupied_m2": grid.occupied_m2,
        "unknown_m2": grid.unknown_m2,
    }


def register(sub: Any) -> None:
    p = sub.add_parser("info", help="print size, resolution and areas of a map file",
                       description="Print size in cells, resolution, extent and free/occupied/unknown "
                                   "area of a ROS map YAML, an image (with --resolution) or an .npz.")
    p.add_argument("map", metavar="MAP", help="ROS map YAML, image file or .npz")
    add_map_options(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    info = map_info(load_map_arg(args.map, args))
    if args.json:
        print_json({"file": args.map, **info})
        return 0
    print(f"{args.map}")
    print(f"  size        {info['width']} x {info['height']} cells")
    print(f"  resolution  {info['resolution_m']:g} m/cell")
    print(f"  extent      {info['extent_m'][0]:.2f} x {info['extent_m'][1]:.2f} m")
    print(f"  origin      x={info['origin'][0]:g} y={info['origin'][1]:g} yaw={info['origin'][2]:g}")
    print(f"  free        {info['free_m2']:.2f} m2")
    print(f"  occupied    {info['occupied_m2']:.2f} m2")
    print(f"  unknown     {info['unknown_m2']:.2f} m2")
    return 0
