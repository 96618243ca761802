"""`triangulang bench-perception`: decoder parameter counts (per component, beside the paper's
Table "Parameter Counts"), decoder latency for N views on few CPU threads, spatial latency.

Everything printed is measured on this machine at run time; the paper column is the paper's own
table, for comparison only.
"""

from __future__ import annotations

import statistics
import time

# paper Table "Parameter Counts" (GASA decoder rows), for side-by-side comparison
PAPER_PARAMS = {
    "query embeddings": 26e3,
    "self-attention": 1.2e6,
    "text cross-attention": 1.2e6,
    "GASA cross-attention": 3.8e6,
    "FFN": 1.1e6,
    "mask head": 5.4e6,
    "centroid head": 66e3,
    "world PE (+ query proj.)": 330e3,
}


def _component(name: str) -> str:
    if name in ("query_embed", "presence_token", "qualifier_embed"):
        return "query embeddings"
    if name.startswith("world_pe."):
        return "world PE (+ query proj.)"
    if name.startswith("layers."):
        part = name.split(".")[2]
        if part == "gasa":
            return (
                "GASA kernel + beta"
                if ".kernel." in name or name.endswith(".beta")
                else "GASA cross-attention"
            )
        return {
            "self_attn": "self-attention",
            "text_attn": "text cross-attention",
            "ffn": "FFN",
            "norms": "layer norms",
        }[part]
    head = name.split(".")[0]
    return {
        "mask_head": "mask head",
        "score_head": "score head",
        "presence_head": "presence head",
        "centroid_head": "centroid head",
    }[head]


def parameter_breakdown(model) -> dict[str, int]:
    """Trainable parameters per component (ordered as the paper's table)."""
    counts: dict[str, int] = {}
    for name, p in model.named_parameters():
        if p.requires_grad:
            key = _component(name)
            counts[key] = counts.get(key, 0) + p.numel()
    return counts


# "process" (CPU time of this process) with --threads 1 measures compute, robust to a shared CPU
CLOCKS = {"wall": time.perf_counter, "process": time.process_time}
clock = CLOCKS["wall"]


def _time(fn, runs: int, warmup: int = 5) -> tuple[float, float, float]:
    for _ in range(warmup):
        fn()
    ts = []
    for _ in range(runs):
        t0 = clock()
        fn()
        ts.append(clock() - t0)
    ts.sort()
    p90 = ts[min(len(ts) - 1, int(0.9 * len(ts)))]
    return statistics.median(ts) * 1e3, p90 * 1e3, ts[0] * 1e3


def decoder_latency_ms(
    config: str, views: int, grid: int, pix: int, runs: int, cached_pe: bool = False
) -> tuple[float, float, float, float]:
    """(median, p90, min) [ms] of one decoder forward, batch 1, grid x grid tokens per view,
    and its GFLOP (torch's FLOP counter: matmuls/einsums)."""
    import torch
    from torch.utils.flop_counter import FlopCounterMode

    from perception.modeling.build import build_decoder

    g = torch.Generator().manual_seed(0)
    model = build_decoder(config).eval()
    cfg = model.cfg
    L = grid * grid
    memory = torch.randn(1, views, L, cfg.dim, generator=g)
    positions = torch.rand(1, views, L, 3, generator=g)
    text = torch.randn(1, 8, cfg.dim, generator=g)
    pixels = torch.randn(1, views, cfg.pix_dim, pix, pix, generator=g)
    qual = torch.zeros(1, dtype=torch.long)
    with torch.inference_mode():
        valid = torch.ones(1, views, L, dtype=torch.bool)
        pe = model.encode_positions(positions, valid) if cached_pe else None

        def fwd():
            return model(memory, positions, text, pixels, qual, position_encoding=pe)

        counter = FlopCounterMode(display=False)
        with counter:
            fwd()
        return (*_time(fwd, runs), counter.get_total_flops() / 1e9)


def spatial_latency_ms(runs: int) -> dict[str, tuple[float, float, float]]:
    """Parse + select for a qualifier and a relational query over 6 + 3 candidates."""
    import numpy as np

    from perception.spatial.parser import parse_query
    from perception.spatial.selection import Candidates, select

    rng = np.random.default_rng(0)
    targets = Candidates(
        rng.uniform([0.3, -0.4, 0.0], [0.9, 0.4, 0.2], (6, 3)), sizes=rng.uniform(100, 900, 6)
    )
    refs = Candidates(
        rng.uniform([0.3, -0.4, 0.0], [0.9, 0.4, 0.2], (3, 3)), sizes=rng.uniform(100, 900, 3)
    )
    out = {}
    for text in ("the second cup from the right", "the red mug left of the largest bowl"):
        out[text] = _time(lambda t=text: select(parse_query(t), targets, refs), runs)
    return out
