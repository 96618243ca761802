"""``triangulang view FILE.rrd``: open a recording in the Rerun viewer, or say how to
(library: manipulation/recording.py)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path


def add_arguments(parser) -> None:
    parser.add_argument("file", type=Path, help="a recording (.rrd) written with --rerun")


def run(args) -> int:
    from manipulation.recording import RecordingUnavailable, viewer_command

    display = bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    try:
        cmd, message = viewer_command(args.file, display)
    except (RecordingUnavailable, FileNotFoundError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(message)
    return 0 if cmd is None else subprocess.call(cmd)
