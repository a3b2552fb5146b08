"""sim/ccache.py: two builds in different folders share their objects (absolute paths inside
each build, as LiteX writes them), the switch and its refusal."""
import subprocess

import pytest

from sim import ccache


def _stats(cache_dir):
    out = subprocess.run(["ccache", "--print-stats"], env={"CCACHE_DIR": str(cache_dir)},
                         capture_output=True, text=True, check=True).stdout
    return {k: int(v) for k, v in (line.split("\t") for line in out.splitlines())
            if v.isdigit()}


def _build(folder):
    """A tiny 'build': generated header + source inside the folder, compiled from a sub-folder
    with absolute -I and source paths (LiteX's software Makefiles do the same)."""
    (folder / "include").mkdir(parents=True)
    (folder / "include" / "gen.h").write_text("#define ANSWER 42\n")
    (folder / "src").mkdir()
    (folder / "src" / "x.c").write_text('#include "gen.h"\nint answer(void) { return ANSWER; }\n')
    (folder / "obj").mkdir()
    return ["ccache", "gcc", "-MD", "-g", f"-I{folder / 'include'}", "-c",
            str(folder / "src" / "x.c"), "-o", "x.o"]


def test_builds_in_two_folders_share_objects(tmp_path, monkeypatch):
    monkeypatch.setenv("ROBOY_CCACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.delenv("ROBOY_CCACHE", raising=False)
    for name in ("first", "second"):
        folder = tmp_path / name
        cmd = _build(folder)
        subprocess.run(cmd, cwd=folder / "obj", env=ccache.env(folder), check=True)
        assert (folder / "obj" / "x.o").exists()
    s = _stats(tmp_path / "cache")
    assert s.get("cache_miss", 0) == 1, s
    assert s.get("direct_cache_hit", 0) + s.get("preprocessed_cache_hit", 0) == 1, s


def test_a_changed_header_is_a_miss(tmp_path, monkeypatch):
    """The shared objects are keyed by content: the second build's own header differs."""
    monkeypatch.setenv("ROBOY_CCACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.delenv("ROBOY_CCACHE", raising=False)
    for name, answer in (("first", 42), ("second", 43)):
        folder = tmp_path / name
        cmd = _build(folder)
        (folder / "include" / "gen.h").write_text(f"#define ANSWER {answer}\n")
        subprocess.run(cmd, cwd=folder / "obj", env=ccache.env(folder), check=True)
    assert _stats(tmp_path / "cache").get("cache_miss", 0) == 2


def test_switch_and_refusal(monkeypatch, tmp_path):
    monkeypatch.setenv("ROBOY_CCACHE", "0")
    assert ccache.variables(tmp_path) == {}
    monkeypatch.setenv("ROBOY_CCACHE", "1")
    v = ccache.variables(tmp_path)
    assert v["CCACHE"] == v["OBJCACHE"] == "ccache" and v["CCACHE_BASEDIR"] == str(tmp_path)
    monkeypatch.setenv("ROBOY_CCACHE", "yes")
    with pytest.raises(ValueError, match="ROBOY_CCACHE must be 0 or 1, not 'yes'"):
        ccache.variables(tmp_path)
