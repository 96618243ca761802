"""``triangulang bench``: many episodes per perception mode, paired, in worker processes.

``--episodes FILE`` runs an episode file; ``--n N --seed S`` generates N random held-out
episodes (``sim.episodes.generate``; written to OUT/episodes.yaml). Every (perception, geometry)
combination runs the identical episodes. Workers (``spawn``) build each mode's perception once
and reuse it. Output in ``--out DIR``:
- ``episodes.jsonl``: one episode record a line (with ``mode``, ``geometry``, ``variant``),
  appended and flushed as each finishes, so a killed run loses only unfinished episodes;
  ``--resume`` skips (variant, episode id) pairs already there (a torn last line is dropped);
- ``summary.json`` / ``summary.md`` (``sim.episodes.summary``), ``error_cdf.png``,
  ``success_by_type.png``. A crash inside an episode is recorded as its failure ("error").
"""

from __future__ import annotations

import itertools
import json
import os
import time
from pathlib import Path

_WORKER: dict = {}


def add_arguments(parser) -> None:
    from sim.episodes.generate import HELD_OUT_SEED, TYPES
    from sim.episodes.modes import GEOMETRIES, MODES
    from sim.episodes.rig import RIGS

    src = parser.add_mutually_exclusive_group(required=True)
    src.add_argument("--episodes", type=Path, help="episode file (YAML)")
    src.add_argument("--n", type=int, help="number of random held-out episodes")
    parser.add_argument("--seed", type=int, default=HELD_OUT_SEED, help="first scene seed (--n)")
    parser.add_argument("--types", default=",".join(TYPES), help="command types for --n")
    parser.add_argument(
        "--phrasing",
        choices=("train", "val"),
        default="train",
        help="command words: train vocabulary, or val (held-out synonyms)",
    )
    parser.add_argument("--perception", nargs="+", default=["trianguLang"], choices=MODES)
    parser.add_argument("--geometry", nargs="+", default=["calibrated"], choices=GEOMETRIES)
    parser.add_argument("--rig", default="fixed", choices=RIGS)
    parser.add_argument("--workers", type=int, default=1, help="worker processes")
    parser.add_argument("--threads", type=int, default=1, help="torch threads per worker")
    parser.add_argument("--resume", action="store_true", help="skip finished episodes")
    parser.add_argument("--reports", action="store_true", help="also write per-episode folders")
    parser.add_argument("--hold-s", type=float, default=1.0, help="ground-truth hold check [s]")
    parser.add_argument("--checkpoints", default=None, help="checkpoint folder (default: shipped)")
    parser.add_argument("--out", type=Path, required=True, help="output folder")


def _init_worker(threads: int) -> None:
    os.environ.setdefault("MUJOCO_GL", "egl")
    os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
    import torch

    torch.set_num_threads(max(1, threads))


def _job(job: tuple) -> dict:
    """Run one (mode, geometry, episode) job in this process; never raises."""
    import traceback

    from sim.episodes.perception_modes import ModeSpec, build_mode
    from sim.episodes.run import EpisodeConfig, run_episode

    mode, geometry, ckpt, spec, cfg_kw, out_dir = job
    key = (mode, geometry, ckpt)
    try:
        if key not in _WORKER:  # one perception (Localizer) per mode per worker, reused
            _WORKER[key] = build_mode(ModeSpec(mode, geometry, ckpt))
        rec = run_episode(spec, _WORKER[key], EpisodeConfig(**cfg_kw), out_dir)
    except Exception as e:  # noqa: BLE001 - a broken episode is a result, not a bench crash
        rec = {
            "id": spec.id,
            "command": spec.command,
            "mode": mode,
            "geometry": geometry,
            "rig": cfg_kw.get("rig", "fixed"),
            "success": False,
            "failure": "error",
            "failure_message": f"{type(e).__name__}: {e}",
            "traceback": traceback.format_exc(limit=8),
            "target_found": False,
            "chosen_object": None,
            "expected_object": spec.expect,
            "command_type": spec.command_type,
            "timings_s": {},
        }
    rec.setdefault("command_type", spec.command_type)
    rec["geometry"] = geometry
    return rec


def _read_done(path: Path) -> list[dict]:
    """Complete records of an episodes.jsonl; a torn last line (killed run) is cut off."""
    if not path.exists():
        return []
    good, keep = [], []
    for line in path.read_text().splitlines():
        try:
            good.append(json.loads(line))
            keep.append(line)
        except json.JSONDecodeError:
            break
    path.write_text("".join(k + "\n" for k in keep))
    return good


def _append(f, rec: dict) -> None:
    from sim.jsonio import json_default

    f.write(json.dumps(rec, default=json_default) + "\n")  # one write per record
    f.flush()
    os.fsync(f.fileno())


def _specs(args):
    from sim.episodes.generate import generate_episodes, write_episodes
    from sim.episodes.spec import load_episodes

    if args.episodes is not None:
        return load_episodes(args.episodes)
    ep_file = args.out / "episodes.yaml"
    if args.resume and ep_file.exists():
        return load_episodes(ep_file)
    types = tuple(t.strip() for t in args.types.split(",") if t.strip())
    t0 = time.perf_counter()
    specs = generate_episodes(args.n, args.seed, types, args.phrasing)
    write_episodes(ep_file, specs)
    print(f"generated {len(specs)} episodes in {time.perf_counter() - t0:.1f} s -> {ep_file}")
    return specs


def run(args) -> int:
    from tqdm import tqdm

    from sim.episodes.perception_modes import ModeSpec, PerceptionModeError, build_mode
    from sim.episodes.spec import EpisodeSpecError
    from sim.episodes.summary import markdown, summarize, variant, write_plots

    if args.workers < 1 or (args.n is not None and args.n < 1):
        raise SystemExit("--workers and --n must be >= 1")
    args.out.mkdir(parents=True, exist_ok=True)
    try:
        for m in args.perception:  # fail fast on a missing checkpoint, before any episode
            if m != "oracle" and m != "trianguLang":
                ModeSpec(m, args.geometry[0], args.checkpoints)
                build_mode(ModeSpec(m, args.geometry[0], args.checkpoints))
        specs = _specs(args)
    except (PerceptionModeError, EpisodeSpecError) as e:
        print(f"error: {e}")
        return 2
    jsonl = args.out / "episodes.jsonl"
    done_recs = _read_done(jsonl) if args.resume else []
    if not args.resume:
        jsonl.write_text("")
    done = {(r.get("variant"), r.get("id")) for r in done_recs}
    cfg_kw = {"rig": args.rig, "hold_s": args.hold_s, "report": args.reports}
    jobs = []
    combos = [
        (m, g)
        for m, g in itertools.product(args.perception, args.geometry)
        if m != "oracle" or g == args.geometry[0]
    ]  # the truth needs no geometry: once
    for m, g in combos:
        v = variant({"mode": m, "geometry": g, "rig": args.rig})
        for s in specs:
            if (v, s.id) not in done:
                out = args.out / "episodes" / v.replace("/", "_") / s.id if args.reports else None
                jobs.append((m, g, args.checkpoints, s, cfg_kw, out))
    total = len(specs) * len(combos)
    print(
        f"bench: {len(specs)} episodes x {len(combos)} mode(s), "
        f"{len(jobs)} to run ({total - len(jobs)} done), {args.workers} worker(s)"
    )
    t0 = time.perf_counter()
    records = list(done_recs)
    with open(jsonl, "a") as f, tqdm(total=total, initial=total - len(jobs), unit="ep") as bar:
        if args.workers == 1:
            _init_worker(args.threads)
            results = map(_job, jobs)
            pool = None
        else:
            import multiprocessing as mp

            os.environ.setdefault("OMP_NUM_THREADS", str(args.threads))
            pool = mp.get_context("spawn").Pool(args.workers, _init_worker, (args.threads,))
            results = pool.imap_unordered(_job, jobs, chunksize=1)
        try:
            for rec in results:
                rec["variant"] = variant(rec)
                _append(f, rec)
                records.append(rec)
                bar.update(1)
                bar.set_postfix(ok=sum(bool(r.get("success")) for r in records))
        finally:
            if pool is not None:
                pool.close()
                pool.join()
    wall = time.perf_counter() - t0
    doc = summarize(
        records,
        {
            "wall_s": wall,
            "workers": args.workers,
            "rig": args.rig,
            "episode_source": str(args.episodes or f"random n={args.n} seed={args.seed}"),
        },
    )
    (args.out / "summary.json").write_text(json.dumps(doc, indent=1))
    (args.out / "summary.md").write_text(markdown(doc))
    plots = write_plots(args.out, records, doc)
    print(markdown(doc))
    print(
        f"wrote {jsonl}, {args.out / 'summary.json'}, {args.out / 'summary.md'}, "
        + ", ".join(str(p) for p in plots)
    )
    return 0
