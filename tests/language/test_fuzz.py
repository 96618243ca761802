"""Fuzz: 1,000 absurd commands (unicode, control characters, 10 kB strings, digits, shell text,
unknown nouns with known colours, grammar words with no object, negations) through the grammar,
the Localizer and the episode runner, and a sample through the `episode` command: every one is
refused with a typed reason, nothing crashes, nothing moves."""

from __future__ import annotations

import json
import string

import numpy as np
import pytest

from perception.capture import Capture, View
from perception.language.parse import REFUSALS, NotUnderstood
from perception.language.words import GENERIC_PLURAL, GENERIC_SINGULAR, PHRASES, PRONOUN
from perception.result import NOT_UNDERSTOOD
from sim.episodes.grounding import scene_words

N = 1000
SHELL = ["rm -rf /", "$(reboot)", "`ls`", "cat /etc/passwd", "; drop table x", "| sh", "&& halt"]
COLOURS = ["red", "blue", "green", "crimson", "navy", "yellow"]
NEGATIONS = ["don't pick up the {}", "not the {}", "never grab the {}", "anything but the {}"]
OBJECTS = ["mug", "cube", "red ball", "bowl on the left"]
# grammar words that name no object (no generic head, no pronoun, no vocabulary word: "can")
FILLERS = sorted(
    {
        w
        for k, (cat, _) in PHRASES.items()
        for w in k
        if cat != PRONOUN
        and w not in GENERIC_SINGULAR + GENERIC_PLURAL
        and scene_words().lookup([w]) is None
    }
)


def _nonword(rng) -> str:
    """A random consonant string: in no vocabulary and not in WordNet."""
    return "".join(rng.choice(list("bcdfghjklmnpqrstvwxz"), int(rng.integers(4, 9))))


def absurd_commands(seed: int = 0, n: int = N) -> list[str]:
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        kind = i % 8
        if kind == 0:  # random unicode, control characters included
            cps = rng.integers(0, 0x2FFFF, int(rng.integers(1, 40)))
            s = "".join(chr(int(c)) for c in cps if not 0xD800 <= c < 0xE000)
            ctrl = chr(int(rng.choice([0, 7, 8, 27, 127, 0x200B])))  # NUL, BEL, BS, ESC, DEL, ZWSP
            out.append(s + ctrl if rng.random() < 0.5 else f"pick up the {ctrl}mug")
        elif kind == 1:  # 10 kB
            out.append("pick up the mug " * int(rng.integers(640, 700)))
        elif kind == 2:  # digits
            out.append(
                " ".join(str(int(d)) for d in rng.integers(0, 10**6, int(rng.integers(1, 5))))
            )
        elif kind == 3:  # shell text, alone or around a command
            s = str(rng.choice(SHELL))
            out.append(s if rng.random() < 0.5 else f"pick up the mug {s}")
        elif kind == 4:  # an unknown noun with a known colour
            out.append(f"pick up the {rng.choice(COLOURS)} {_nonword(rng)}")
        elif kind == 5:  # grammar words and no object
            k = int(rng.integers(1, 8))
            out.append(" ".join(str(w) for w in rng.choice(FILLERS, k)))
        elif kind == 6:  # negated commands
            out.append(str(rng.choice(NEGATIONS)).format(rng.choice(OBJECTS)))
        else:  # punctuation and printable noise
            chars = list(string.punctuation + string.digits + " ")
            out.append("".join(rng.choice(chars, int(rng.integers(0, 30)))))
    return out


@pytest.fixture(scope="module")
def shipped_mode():
    import torch

    from sim.episodes.perception_modes import ModeSpec, build_mode

    torch.set_num_threads(1)
    return build_mode(ModeSpec("trianguLang"))


def _capture() -> Capture:
    rng = np.random.default_rng(0)
    K = np.array([[60.0, 0, 32], [0, 60.0, 32], [0, 0, 1]])
    views = []
    for i in range(2):
        T = np.eye(4)
        T[:3, 3] = [0.1 * i, 0.0, 0.0]
        rgb = rng.integers(0, 255, (64, 64, 3), dtype=np.uint8)
        views.append(View(f"cam{i}", rgb, np.full((64, 64), 1.0, np.float32), K, T))
    return Capture(tuple(views))


def test_the_fuzz_covers_what_the_issue_lists():
    cmds = absurd_commands()
    assert len(cmds) == N and len(set(cmds)) > 0.6 * N
    assert any(len(c) >= 10_000 for c in cmds)
    assert any(any(ord(ch) < 32 for ch in c) for c in cmds)


def test_every_absurd_command_is_refused_with_a_typed_reason(shipped_mode):
    loc = shipped_mode.localizer
    cap = _capture()
    for cmd in absurd_commands():
        with pytest.raises(NotUnderstood) as e:
            loc.understand(cmd)
        assert e.value.code in REFUSALS and str(e.value) and "\n" not in str(e.value)[:400]
        r = loc.locate(cap, cmd)  # the Python API: a result, never an exception
        assert r.status == NOT_UNDERSTOOD and r.centroid_m is None
        json.dumps(r.to_json())  # reportable as it is


def test_no_absurd_command_moves_the_arm(shipped_mode):
    from sim.episodes.run import EpisodeConfig, run_episode
    from sim.episodes.spec import EpisodeSpec

    cfg = EpisodeConfig(report=False, auto_expect=True)
    for i, cmd in enumerate(absurd_commands(seed=1)):
        rec = run_episode(EpisodeSpec(f"fuzz-{i}", cmd, None), shipped_mode, cfg)
        assert rec["failure"] == "not_understood", (cmd, rec.get("failure_message"))
        assert rec["motion"] == {"trace_samples": 0, "tcp_travel_m": 0.0, "gripper_closures": 0}
        assert not rec["gripper_closed"] and rec.get("traceback") is None


def test_absurd_commands_through_the_episode_command(tmp_path, capsys):
    from sim.cli import main

    for i, cmd in enumerate(absurd_commands(seed=2, n=24)):
        out = tmp_path / f"e{i}"
        assert main(["episode", "--command", cmd, "--out", str(out)]) == 2, cmd
        err = capsys.readouterr().err
        assert "not understood" in err and "Traceback" not in err
        rec = json.loads((out / "episode.json").read_text())
        assert rec["failure"] == "not_understood" and rec["motion"]["trace_samples"] == 0
