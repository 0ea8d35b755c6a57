"""``wallfollow world``: describe a built-in world or a Stage world file, as text or JSON, and draw it."""

from __future__ import annotations

import argparse
import json

from wallfollow.app.commands import EXIT_OK
from wallfollow.app.worldinfo import draw_world_png, format_world_info, world_info
from wallfollow.sim.maps import load_map


def run(args: argparse.Namespace) -> int:
    loaded = load_map(args.world, args.stage4_obstacle_return, args.resolution)
    info = world_info(loaded)
    if args.png is not None:
        draw_world_png(loaded, args.png)
    if args.json:
        print(json.dumps(info, indent=2))
    else:
        print(format_world_info(info))
        if args.png is not None:
            print(f"wrote        {args.png}")
    return EXIT_OK
