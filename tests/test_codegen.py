"""The compiled-kernel cache: reuse, no compiler, a failing one, the key, the private
fallback folder, and processes that start together compiling once."""

from __future__ import annotations

import logging
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

import casadi as ca
import pytest

from solver import codegen

REPO = Path(__file__).resolve().parents[1]


def _square(name: str) -> ca.Function:
    x = ca.SX.sym("x")
    return ca.Function(name, [x], [x * x], ["x"], ["y"])


@pytest.fixture
def private_tmp(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[Path]:
    """A system temporary folder of this test's own, and a fallback chosen afresh."""
    folder = tmp_path / "systemtmp"
    folder.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(folder))
    codegen._private_fallback.cache_clear()
    yield folder
    codegen._private_fallback.cache_clear()


def test_compiled_library_is_cached(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("GAITTUNE_CACHE", str(tmp_path))
    (first,) = codegen.compile_functions((_square("sq_test"),), "sq_test")  # type: ignore[misc]
    libraries = list(tmp_path.glob("sq_test-*.so"))
    assert len(libraries) == 1 and float(first(3.0)) == 9.0
    stamp = libraries[0].stat().st_mtime_ns
    (again,) = codegen.compile_functions((_square("sq_test"),), "sq_test")  # type: ignore[misc]
    assert libraries[0].stat().st_mtime_ns == stamp and float(again(-2.0)) == 4.0


def test_without_a_compiler_the_kernel_runs_uncompiled(
    monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture
) -> None:
    monkeypatch.delenv("CC", raising=False)
    monkeypatch.setenv("PATH", "/nonexistent")
    with caplog.at_level(logging.WARNING, logger="gaittune.codegen"):
        assert codegen.compile_functions((_square("sq_none"),), "sq_none") is None
    assert "no C compiler" in caplog.text


def test_a_failing_compiler_is_an_error(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    fake = tmp_path / "badcc"
    fake.write_text("#!/bin/sh\necho 'badcc: cannot compile' >&2\nexit 1\n")
    fake.chmod(0o755)
    monkeypatch.setenv("CC", str(fake))
    monkeypatch.setenv("GAITTUNE_CACHE", str(tmp_path / "cache"))
    with pytest.raises(RuntimeError, match="cannot compile"):
        codegen.compile_functions((_square("sq_bad"),), "sq_bad")


def test_the_key_names_the_compiler_and_the_platform(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    real = shutil.which("cc")
    assert real is not None, "a C compiler is expected on the test machines"
    # Another compiler of the same name: only what --version says tells them apart.
    other = tmp_path / "bin" / "cc"
    other.parent.mkdir()
    other.write_text(
        '#!/bin/sh\nif [ "$1" = --version ]; then echo "fakecc 9.9"; exit 0; fi\n'
        f'exec {real} "$@"\n'
    )
    other.chmod(0o755)
    assert codegen.compiler_identity(str(other)) == "fakecc 9.9"
    cache = tmp_path / "cache"
    monkeypatch.setenv("GAITTUNE_CACHE", str(cache))
    for compiler in (real, str(other)):
        monkeypatch.setenv("CC", compiler)
        (fn,) = codegen.compile_functions((_square("sq_key"),), "sq_key")  # type: ignore[misc]
        assert float(fn(4.0)) == 16.0
    assert len(list(cache.glob("sq_key-*.so"))) == 2
    key = codegen.library_key("source", real)
    assert codegen.library_key("source", real) == key
    monkeypatch.setattr(platform, "machine", lambda: "elsewhere")
    moved = codegen.library_key("source", real)
    monkeypatch.setattr(sys, "platform", "elsewhere")
    assert len({key, moved, codegen.library_key("source", real)}) == 3


def test_untrusted_folders(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    mine = tmp_path / "mine"
    mine.mkdir(mode=0o700)
    assert codegen.untrusted(mine) is None
    open_to_all = tmp_path / "open"
    open_to_all.mkdir()
    open_to_all.chmod(0o777)
    assert "mode 0o777" in str(codegen.untrusted(open_to_all))
    group_readable = tmp_path / "group"
    group_readable.mkdir()
    group_readable.chmod(0o750)
    assert "mode 0o750" in str(codegen.untrusted(group_readable))
    link = tmp_path / "link"
    link.symlink_to(mine)
    assert "symbolic link" in str(codegen.untrusted(link))
    (tmp_path / "file").write_text("")
    assert "not a folder" in str(codegen.untrusted(tmp_path / "file"))
    uid = os.getuid()
    monkeypatch.setattr(os, "getuid", lambda: uid + 1)
    assert f"belongs to uid {uid}" in str(codegen.untrusted(mine))


def test_unwritable_cache_falls_back_to_a_private_folder(
    tmp_path: Path,
    private_tmp: Path,
    monkeypatch: pytest.MonkeyPatch,
    caplog: pytest.LogCaptureFixture,
) -> None:
    blocked = tmp_path / "file"
    blocked.write_text("not a folder")
    monkeypatch.setenv("GAITTUNE_CACHE", str(blocked / "cache"))
    with caplog.at_level(logging.WARNING, logger="gaittune.codegen"):
        (fn,) = codegen.compile_functions((_square("sq_fallback"),), "sq_fallback")  # type: ignore[misc]
    assert float(fn(5.0)) == 25.0 and "not writable" in caplog.text
    folder = private_tmp / f"gaittune-cache-{os.getuid()}"
    assert len(list(folder.glob("sq_fallback-*.so"))) == 1
    assert codegen.untrusted(folder) is None and folder.stat().st_mode & 0o777 == 0o700


@pytest.mark.parametrize("planted", ["open folder", "symbolic link"])
def test_a_planted_fallback_folder_is_refused(
    planted: str, private_tmp: Path, caplog: pytest.LogCaptureFixture
) -> None:
    # What another local user could make first under the predictable name.
    predictable = private_tmp / f"gaittune-cache-{os.getuid()}"
    if planted == "open folder":
        predictable.mkdir()
        predictable.chmod(0o777)
    else:
        target = private_tmp / "theirs"
        target.mkdir(mode=0o700)
        predictable.symlink_to(target)
    with caplog.at_level(logging.WARNING, logger="gaittune.codegen"):
        fresh = codegen._private_fallback()
    assert fresh != predictable and fresh.parent == private_tmp
    assert fresh.name.startswith("gaittune-cache-") and codegen.untrusted(fresh) is None
    assert f"not using {predictable}" in caplog.text


@pytest.mark.parametrize(("mode", "kept"), [(0o755, True), (0o750, True), (0o775, False)])
def test_an_older_fallback_folder_is_made_private_if_only_its_owner_could_write(
    mode: int, kept: bool, private_tmp: Path
) -> None:
    # Older versions made the folder with the umask's mode: 0o755 could be filled by this
    # user alone, so it is tightened to 0o700 and kept; a group-writable one is refused.
    older = private_tmp / f"gaittune-cache-{os.getuid()}"
    older.mkdir()
    older.chmod(mode)
    chosen = codegen._private_fallback()
    assert (chosen == older) is kept and codegen.untrusted(chosen) is None
    assert older.stat().st_mode & 0o777 == (0o700 if kept else mode)


# Each process sets its own cache folder, waits for a common start instant after the
# imports, and compiles the same Function.
_RACE = """
import logging, os, sys, time
os.environ["GAITTUNE_CACHE"] = sys.argv[1]
logging.basicConfig(level=logging.INFO, stream=sys.stderr, format="%(message)s")
import casadi as ca
from solver import codegen
x = ca.SX.sym("x")
f = ca.Function("cube_race", [x], [x**3 + 1], ["x"], ["y"])
time.sleep(max(0.0, float(sys.argv[2]) - time.time()))
(g,) = codegen.compile_functions((f,), "cube_race")
print(float(g(2.0)))
"""


def test_processes_starting_together_compile_once(tmp_path: Path) -> None:
    cache = tmp_path / "cache"
    start = time.time() + 5.0
    runs = [
        subprocess.Popen(
            [sys.executable, "-c", _RACE, str(cache), str(start)],
            cwd=REPO,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for _ in range(3)
    ]
    results = [run.communicate(timeout=120) for run in runs]
    assert [run.returncode for run in runs] == [0, 0, 0], [err for _, err in results]
    # 2³ + 1, from the library each loaded.
    assert [out.strip() for out, _ in results] == ["9.0"] * 3
    compiled = [err for _, err in results if "compiling cube_race" in err]
    assert len(compiled) == 1, [err for _, err in results]
    assert len(list(cache.glob("cube_race-*.so"))) == 1
