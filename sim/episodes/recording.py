"""A Rerun recording of one episode (``episode --rerun FILE``, ``bench --rerun-failures DIR``).

Written after the episode from what its stages kept (the capture with the true masks, the
perception answer, the grasp plan, the backend's state trace) and its record, through
``manipulation.recording.Recorder`` (entity paths documented there). The runner calls this only
when a recording is asked for, so an episode without one neither imports rerun nor slows down.
"""

from __future__ import annotations

from pathlib import Path

from manipulation.recording import open_recording

OUTCOME_KEYS = (
    "id", "command", "mode", "geometry", "success", "failure", "failure_message",
    "expected_object", "chosen_object", "localization_error_m", "grasp_error_m",
)  # fmt: skip


def record_episode(path: str | Path, doc: dict, data: dict | None) -> Path:
    """Write the recording of an episode (record ``doc``, stage ``data``) to ``path``."""
    with open_recording(path, f"triangulang episode {doc.get('id')}") as rec:
        if data is not None:
            sc = data.get("capture")
            p = data.get("perceived")
            if sc is not None:
                rec.log_capture(sc.capture, sc.masks, None if p is None else p.masks)
            if p is not None:
                rec.log_perception(p, doc.get("parse"))
            if data.get("plan") is not None:
                rec.log_plan(data["plan"])
            rec.log_states(data.get("trace") or ())
        rec.log_outcome({k: doc.get(k) for k in OUTCOME_KEYS})
    return Path(path)
