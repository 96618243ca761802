"""`triangulang bench-locate`: every query kind measured, per stage; bad sizes refused."""

import json

import pytest

from sim.cli import main


@pytest.mark.slow
def test_bench_locate_reports_each_query_kind(tmp_path, capsys):
    out = tmp_path / "lat.json"
    rc = main(["bench-locate", "--geometry", "calibrated", "--runs", "1", "--threads", "1",
               "--size", "256x192", "--json", str(out)])  # fmt: skip
    assert rc == 0
    rep = json.loads(out.read_text())
    assert rep["size"] == [256, 192] and rep["fitted"] == [128, 96]  # fitted as the pipeline does
    prov = rep["providers"]["calibrated"]
    assert prov["captures"] == 1 and not prov["failures"]
    assert set(prov) >= set(rep["queries"])
    first, refused = prov["first"], prov["refused"]
    assert first["geometry"] > 0 and first["image_encoder"] > 0 and first["fit"] > 0
    assert refused["text"] is None  # refused before perception: no backbone call at all
    for kind in ("one phrase", "lexicon", "relation", "every class"):
        assert prov[kind]["text"] > 0 and prov[kind]["geometry"] is None  # features cached
    assert "every class" in capsys.readouterr().out


@pytest.mark.parametrize("size", ["640", "640x", "0x480", "axb"])
def test_bench_locate_refuses_a_bad_size(size, capsys):
    with pytest.raises(SystemExit) as e:
        main(["bench-locate", "--size", size])
    assert e.value.code == 2
    assert "size must be" in capsys.readouterr().err
