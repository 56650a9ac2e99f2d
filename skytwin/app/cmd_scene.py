"""`skytwin scene export`: write the playground as binary glTF (and optionally its MuJoCo world)."""

from __future__ import annotations

import argparse
from pathlib import Path


def add_parser(subparsers) -> argparse.ArgumentParser:
    parser = subparsers.add_parser("scene", help="the meshed school playground",
                                   description="Build the procedural playground and export it.")
    actions = parser.add_subparsers(dest="action", metavar="ACTION", required=True,
                                    help="what to do with the playground (ACTION --help)")
    export = actions.add_parser("export", help="write the playground as a .glb (glTF binary)",
                                description="Write the playground as binary glTF: one textured mesh per "
                                "material, baked lighting as COLOR_0 vertex colours, ENU metres (z up).")
    export.add_argument("--out", required=True, help="output path, e.g. playground.glb")
    export.add_argument("--seed", type=int, default=0, help="layout and texture seed (default: 0)")
    export.add_argument("--mjcf", help="also write the MuJoCo collision world (<geom> elements) to this file")
    export.add_argument("--force", action="store_true", help="overwrite existing files")
    export.set_defaults(func=_export)
    return parser


def _export(args: argparse.Namespace) -> int:
    from skytwin.core.errors import SceneError
    from skytwin.scene.playground import build_playground, export_glb, mujoco_geoms_xml

    for target in filter(None, (args.out, args.mjcf)):
        if Path(target).exists() and not args.force:
            raise SceneError(f"{target} exists; pass --force to overwrite it")
    playground = build_playground(args.seed)
    path = export_glb(playground, args.out)
    print(f"wrote {path} ({playground.triangle_count} triangles, {len(playground.parts)} materials)")
    if args.mjcf:
        Path(args.mjcf).write_text(mujoco_geoms_xml(playground.layout) + "\n")
        print(f"wrote {args.mjcf}")
    return 0
