"""The source distribution builds: `maturin sdist` of this tree, installed with pip into a
fresh virtualenv (pip builds it from source with cargo), imports and solves a Riccati
equation whose solution is checked by its residual.

It builds in the workspace's target directory, after scripts/setup-python's release
build of the wheel: the registry's crates are reused and only the sdist's own crates
(at the sdist's paths) are compiled again (measured on the 2-core development machine:
75 s; with a target directory of its own it took 4 min 50 s), and forgets, after, the
fingerprints of what it compiled from the sdist's sources (`forget_sdist_builds`), which
the workspace's next build would otherwise take for its own. STANDSTILL_SKIP_SDIST_TEST=1
skips it locally; scripts/test (CI) runs it.
"""

import hashlib
import io
import os
import pathlib
import shutil
import subprocess
import sys
import tarfile
import textwrap

import pytest

from conftest import REPO

pytestmark = pytest.mark.skipif(
    os.environ.get("STANDSTILL_SKIP_SDIST_TEST") == "1",
    reason="STANDSTILL_SKIP_SDIST_TEST=1",
)

WORK = REPO / "target" / "sdist-test"

# What the Rust build of the extension needs, beyond the extension crate itself: the
# workspace's manifest and lock file and every crate it depends on by path.
REQUIRED = [
    "pyproject.toml",
    "Cargo.toml",
    "Cargo.lock",
    "python/standstill/__init__.py",
    "python/standstill/_errors.py",
    "python/standstill/py.typed",
    "crates/pybind/Cargo.toml",
    "crates/pybind/src/lib.rs",
    "crates/dynamics/Cargo.toml",
    "crates/control/Cargo.toml",
    "crates/paper/Cargo.toml",
    "crates/log/Cargo.toml",
    "crates/log/build.rs",
    "crates/report/Cargo.toml",
    "crates/controller/Cargo.toml",
    # Compiled into the dynamics crate (include_str!), outside every crate's directory.
    "presets/small-bike-lateral.toml",
    "presets/small-bike-vertical.toml",
    "presets/large-bike-lateral.toml",
]


def digest(path):
    return hashlib.sha256(path.read_bytes()).hexdigest()


def sync_extract(archive, dest):
    """Extracts `archive` into `dest`, keeping the files whose content is unchanged
    (with their old modification time) and deleting those no longer in the archive.

    The sdist stamps every file with one fixed time; extracted as is, a changed source
    would look older than the previous build and cargo would not rebuild it. Here only
    the files that differ are written, with the current time, so that a second run is
    incremental and still rebuilds whatever changed."""
    seen = set()
    with tarfile.open(archive) as tar:
        members = [m for m in tar.getmembers() if m.isfile()]
        root = members[0].name.split("/", 1)[0]
        for member in members:
            relative = pathlib.PurePosixPath(member.name).relative_to(root)
            assert ".." not in relative.parts, member.name
            target = dest / relative
            seen.add(target)
            data = tar.extractfile(member).read()
            if target.is_file() and target.read_bytes() == data:
                continue
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_bytes(data)
    for path in sorted(dest.rglob("*"), reverse=True):
        if path.is_file() and path not in seen:
            path.unlink()
        elif path.is_dir() and not any(path.iterdir()):
            path.rmdir()


CHECK = textwrap.dedent("""
    import pathlib, sys
    import numpy as np
    import standstill as ss

    core = pathlib.Path(ss._core.__file__)
    assert core.name == "_core.abi3.so", core
    assert pathlib.Path(sys.prefix) in core.parents, (core, sys.prefix)

    a = np.array([[1.1, 0.3, 0.0], [0.0, 0.95, 0.2], [0.1, 0.0, 0.8]])
    b = np.array([[0.0], [0.5], [1.0]])
    q = np.diag([1.0, 2.0, 3.0])
    r = np.array([[0.5]])
    x = ss.dare(a, b, q, r)
    g = b.T @ x @ b + r
    residual = a.T @ x @ a - x - a.T @ x @ b @ np.linalg.solve(g, b.T @ x @ a) + q
    relative = np.linalg.norm(residual) / np.linalg.norm(x)
    assert relative < 1e-12, relative
    assert np.allclose(x, x.T) and np.all(np.linalg.eigvalsh(x) > 0)
    k = np.linalg.solve(g, b.T @ x @ a)
    assert np.max(np.abs(np.linalg.eigvals(a - b @ k))) < 1.0
    print(core.name, relative)
""")


def test_the_sdist_builds_installs_and_solves(tmp_path):
    if shutil.which("cargo") is None:
        pytest.fail("cargo is not on PATH: the sdist's build needs it")
    maturin = pathlib.Path(sys.executable).with_name("maturin")
    assert maturin.exists(), f"{maturin} missing: scripts/setup-python installs maturin"

    dist = tmp_path / "dist"
    subprocess.run(
        [str(maturin), "sdist", "--out", str(dist)],
        cwd=REPO, check=True, capture_output=True, text=True, timeout=300,
    )
    (archive,) = dist.glob("standstill-*.tar.gz")
    with tarfile.open(archive) as tar:
        names = {name.split("/", 1)[1] for name in tar.getnames() if "/" in name}
    missing = [path for path in REQUIRED if path not in names]
    assert not missing, f"the sdist lacks {missing}"
    assert not [n for n in names if n.endswith(".so") or n.startswith("target/")], \
        "the sdist holds build outputs"

    source = WORK / "src"
    source.mkdir(parents=True, exist_ok=True)
    sync_extract(archive, source)
    assert digest(source / "crates" / "pybind" / "src" / "errors.rs") == digest(
        REPO / "crates" / "pybind" / "src" / "errors.rs"
    )

    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True, timeout=300)
    python = venv / "bin" / "python"
    # The workspace's own target directory: the dependencies from the registry were
    # built there for the same profile and features by `maturin develop --release`
    # (scripts/setup-python) and are reused; only the sdist's own crates (at other
    # paths) and what depends on the interpreter are compiled again.
    env = dict(os.environ, CARGO_TARGET_DIR=str(REPO / "target"))
    env.pop("VIRTUAL_ENV", None)
    # pip builds the sdist's tree with maturin (fetched into an isolated build
    # environment) and installs the wheel and numpy into the fresh venv.
    try:
        build = subprocess.run(
            [str(python), "-m", "pip", "install", "--no-cache-dir", str(source)],
            env=env, capture_output=True, text=True, timeout=3600,
        )
    finally:
        forget_sdist_builds(REPO / "target")
    assert build.returncode == 0, build.stdout[-5000:] + build.stderr[-5000:]

    # From a directory outside the repository, so that python/ cannot be imported.
    run = subprocess.run(
        [str(python), "-c", CHECK], cwd=tmp_path, capture_output=True, text=True, timeout=300,
    )
    assert run.returncode == 0, run.stdout + run.stderr
    assert run.stdout.startswith("_core.abi3.so ")


def forget_sdist_builds(target):
    """Deletes the fingerprints of what the sdist's build compiled from the sdist's
    own sources. The sdist's crates have the workspace's names, versions and layout,
    so cargo gives them the workspace crates' hashes: left in place, the next build of
    the workspace takes their output, compiled from the sdist's (unchanged) files, as
    fresh, and links a stale crate (found when a merged module was "not found").
    Without its fingerprint a unit is compiled again; the registry's are not touched."""
    # The dep-info files name their sources relative to the target directory.
    marker = f"{WORK.relative_to(target).as_posix()}/"
    for fingerprint in (target / "release" / ".fingerprint").glob("standstill-*"):
        if any(marker in f.read_text(errors="replace")
               for f in fingerprint.glob("dep-*") if f.is_file()):
            shutil.rmtree(fingerprint, ignore_errors=True)


def make_archive(path, files):
    """A .tar.gz of `files` (name -> bytes) under one top directory, every file stamped
    with the same fixed time, as maturin's sdist is."""
    with tarfile.open(path, "w:gz") as tar:
        for name, data in files.items():
            info = tarfile.TarInfo(f"pkg-0.1.0/{name}")
            info.size = len(data)
            info.mtime = 1153703000
            tar.addfile(info, io.BytesIO(data))


def test_sync_extract_rewrites_only_what_changed(tmp_path):
    # The sdist test's incremental rebuild is only sound if a changed file gets a new
    # modification time and an unchanged one keeps its old one.
    dest = tmp_path / "src"
    dest.mkdir()
    make_archive(tmp_path / "a.tar.gz", {"same.rs": b"1", "changed.rs": b"2", "gone/old.rs": b"3"})
    sync_extract(tmp_path / "a.tar.gz", dest)
    for name in ("same.rs", "changed.rs"):
        os.utime(dest / name, (1_000_000, 1_000_000))
    make_archive(tmp_path / "b.tar.gz", {"same.rs": b"1", "changed.rs": b"2 changed", "new.rs": b"4"})
    sync_extract(tmp_path / "b.tar.gz", dest)
    assert (dest / "same.rs").stat().st_mtime == 1_000_000
    assert (dest / "changed.rs").read_bytes() == b"2 changed"
    assert (dest / "changed.rs").stat().st_mtime > 1_000_000
    assert (dest / "new.rs").read_bytes() == b"4"
    assert not (dest / "gone").exists()
