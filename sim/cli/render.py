"""``triangulang render``: render a scene's cameras, save a Capture folder and a contact sheet.

Writes to ``--out``: the Capture folder (cameras.json, <view>.png, <view>_depth.npy; meta holds
the instance id -> object name table and the objects' ground truth), <view>_mask.png (uint8
instance ids, 0 = background) and contact_sheet.png (RGB / depth / instance rows).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np


def add_arguments(parser) -> None:
    parser.add_argument("--scene", default=None, help="scene file (default scenes/tabletop.yaml)")
    parser.add_argument("--seed", type=int, default=None, help="seed for sampled objects")
    parser.add_argument("--out", default="out/render", help="output folder")
    parser.add_argument("--cameras", nargs="*", default=None, help="camera names (default all)")
    parser.add_argument("--width", type=int, default=None, help="override the resolution [px]")
    parser.add_argument("--height", type=int, default=None)


def run(args) -> int:
    import cv2

    from sim.cameras import contact_sheet
    from sim.world import World

    out = Path(args.out)
    with World(args.scene, seed=args.seed) as world:
        views = world.render(args.cameras, args.width, args.height)
        sim_cap = world.to_capture(views)
    sim_cap.capture.save(out)
    for name, m in sim_cap.masks.items():
        cv2.imwrite(str(out / f"{name}_mask.png"), m.astype(np.uint8))
    sheet = contact_sheet(views, sim_cap.masks)
    scale = max(1, 384 // views[0].rgb.shape[0])
    sheet = cv2.resize(sheet, None, fx=scale, fy=scale, interpolation=cv2.INTER_NEAREST)
    cv2.imwrite(str(out / "contact_sheet.png"), cv2.cvtColor(sheet, cv2.COLOR_RGB2BGR))
    print(
        f"{len(views)} views ({', '.join(v.name for v in views)}) of scene "
        f"{world.config.name!r} with {len(world.objects)} objects -> {out}"
    )
    print(f"contact sheet: {out / 'contact_sheet.png'}")
    return 0
