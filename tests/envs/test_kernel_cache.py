"""The kernel cache guard: an edit of one compiled file must not leave its old code running
inside another file's cached kernel."""

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from rough_terrain_gym.envs.kernel_cache import STAMP_NAME, drop_stale_kernels

CALLEE = "from numba import njit\n\n\n@njit(cache=True)\ndef value():\n    return {value}\n"
CALLER = (
    "from numba import njit\n\nfrom {package}.envs.callee import value\n\n\n"
    "@njit(cache=True)\ndef twice():\n    return 2 * value()\n"
)


def _tree(root: Path, package: str, value: int) -> None:
    for folder in ("envs", "planners"):
        (root / package / folder).mkdir(parents=True, exist_ok=True)
        (root / package / folder / "__init__.py").touch()
    (root / package / "__init__.py").touch()
    (root / package / "envs" / "callee.py").write_text(CALLEE.format(value=value))
    (root / package / "envs" / "caller.py").write_text(CALLER.format(package=package))


def _twice(root: Path, package: str, guard: bool) -> int:
    """``caller.twice()`` in a fresh process (its cache as the last process left it)."""
    guarded = f"drop_stale_kernels(Path({str(root / package)!r}))" if guard else "None"
    code = textwrap.dedent(
        f"""
        from pathlib import Path
        from rough_terrain_gym.envs.kernel_cache import drop_stale_kernels
        {guarded}
        from {package}.envs.caller import twice
        print(twice())
        """
    )
    env = {**os.environ, "PYTHONPATH": f"{root}{os.pathsep}{os.environ.get('PYTHONPATH', '')}"}
    env.pop("NUMBA_CACHE_DIR", None)
    env.pop("NUMBA_DISABLE_JIT", None)
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    return int(out.stdout.split()[-1])


@pytest.mark.parametrize("guard", [False, True])
def test_an_edited_callee_reaches_its_cached_caller_only_with_the_guard(tmp_path, guard):
    package = f"kernelcache_{'guarded' if guard else 'bare'}"
    _tree(tmp_path, package, 1)
    assert _twice(tmp_path, package, guard) == 2
    # The edit keeps the file's size, as a one-digit change does; numba would notice a new size.
    callee = tmp_path / package / "envs" / "callee.py"
    stat = callee.stat()
    callee.write_text(CALLEE.format(value=7))
    os.utime(callee, ns=(stat.st_atime_ns, stat.st_mtime_ns + 10**9))
    # Without the guard, the caller's cached code still holds the old callee: numba alone
    # returns the stale 2. That is the hazard; the guard's run must see the edit.
    assert _twice(tmp_path, package, guard) == (14 if guard else 2)


def test_the_guard_deletes_cached_kernels_once_per_change(tmp_path):
    _tree(tmp_path, "pkg", 1)
    root = tmp_path / "pkg"
    cache = root / "planners" / "__pycache__"
    cache.mkdir()
    (cache / "a.f-3.py311.nbi").write_text("index")
    (cache / "a.f-3.py311.1.nbc").write_text("code")
    (cache / "a.cpython-311.pyc").write_text("bytecode")
    assert drop_stale_kernels(root)  # no fingerprint yet: whatever is cached may be stale
    assert sorted(p.name for p in cache.iterdir()) == ["a.cpython-311.pyc"]  # only numba's files
    assert (root / "envs" / "__pycache__" / STAMP_NAME).is_file()
    (cache / "a.f-3.py311.nbi").write_text("index")
    assert not drop_stale_kernels(root)  # unchanged sources: the cache stays
    assert (cache / "a.f-3.py311.nbi").exists()
    (root / "planners" / "new.py").write_text("x = 1\n")  # a new file changes the sources too
    assert drop_stale_kernels(root)
    assert not (cache / "a.f-3.py311.nbi").exists()


def test_a_read_only_install_is_left_alone(tmp_path, monkeypatch):
    _tree(tmp_path, "pkg", 1)

    def refuse(*_args, **_kwargs):
        raise PermissionError("read-only file system")

    monkeypatch.setattr(Path, "mkdir", refuse)
    assert drop_stale_kernels(tmp_path / "pkg") is False
