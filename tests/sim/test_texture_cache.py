"""The table texture's disk cache gives the bytes that generation gives."""

from sim import textures


def test_the_cached_texture_is_the_generated_one(tmp_path, monkeypatch):
    monkeypatch.setenv("TRIANGULANG_CACHE", str(tmp_path))
    textures.speckle_png.cache_clear()
    first = textures.speckle_png(seed=3, size=128)
    files = list(tmp_path.glob("speckle-*.png"))
    assert len(files) == 1 and files[0].read_bytes() == first
    textures.speckle_png.cache_clear()
    assert textures.speckle_png(seed=3, size=128) == first == textures.make_speckle_png(3, 128)
    assert textures.speckle_png(seed=4, size=128) != first  # another key, another file
    textures.speckle_png.cache_clear()


def test_an_unwritable_cache_only_costs_the_generation(tmp_path, monkeypatch):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    monkeypatch.setenv("TRIANGULANG_CACHE", str(blocker / "sub"))
    textures.speckle_png.cache_clear()
    assert textures.speckle_png(seed=5, size=64) == textures.make_speckle_png(5, 64)
    textures.speckle_png.cache_clear()
