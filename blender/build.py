"""Builds the Blender extension's installable zip: `python3 blender/build.py`.

1. The Python module's abi3 wheel, with `maturin build --release` in python/ (maturin repairs
   it as auditwheel does: OpenMesh, GMP and MPFR go inside it, so Blender needs nothing else);
   maturin comes from target/pyenv, the venv that `.ci/test` makes, made here if missing.
2. The zip, target/blender/obbcage-VERSION-linux-x64.zip: the add-on's files and the wheel in
   wheels/, the manifest's `wheels` line naming it. The same inputs give the same bytes.

Then in Blender: Edit > Preferences > Get Extensions > (the menu at the top right) >
Install from Disk, and choose the zip.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# The extension as Blender sees it: its manifest and its package.
HERE = ROOT / "blender" / "extension"
# The add-on's own files; the tests, this script and the caches stay out.
PACKAGE = ["__init__.py", "jobs.py", "meshes.py", "operators.py", "precision.py"]
# A fixed time for every entry, so that the zip depends on its contents only.
STAMP = (2026, 1, 1, 0, 0, 0)


def fail(message: str) -> None:
    print(f"blender/build.py: {message}", file=sys.stderr)
    sys.exit(2)


def maturin() -> Path:
    venv = ROOT / "target" / "pyenv"
    exe = venv / "bin" / "maturin"
    if exe.exists():
        return exe
    if not (venv / "bin" / "python").exists():
        subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    subprocess.run([str(venv / "bin" / "python"), "-m", "pip", "install", "--quiet",
                    "--disable-pip-version-check", "-r",
                    str(ROOT / "python" / "tests" / "requirements.txt")], check=True,
                   stdout=sys.stderr)
    if not exe.exists():
        fail(f"no maturin in {venv} after installing python/tests/requirements.txt")
    return exe


def build_wheel(out: Path) -> Path:
    if out.exists():
        shutil.rmtree(out)
    env = dict(os.environ)
    env["PATH"] = f"{maturin().parent}{os.pathsep}{env.get('PATH', '')}"
    subprocess.run(["maturin", "build", "--release", "--quiet", "--out", str(out)],
                   cwd=ROOT / "python", env=env, check=True, stdout=sys.stderr)
    wheels = sorted(out.glob("obbcage-*-abi3-manylinux*.whl"))
    if len(wheels) != 1:
        fail(f"expected one manylinux abi3 wheel in {out}, found {[w.name for w in wheels]}")
    return wheels[0]


def manifest_with(wheel: Path) -> str:
    text = (HERE / "blender_manifest.toml").read_text()
    text, n = re.subn(r'(?m)^wheels = \[.*\]$', f'wheels = ["./wheels/{wheel.name}"]', text)
    if n != 1:
        fail("blender_manifest.toml has no one-line `wheels = [...]` to fill in")
    return text


def version() -> str:
    found = re.search(r'(?m)^version = "([^"]+)"', (HERE / "blender_manifest.toml").read_text())
    if not found:
        fail("blender_manifest.toml has no version")
    assert found
    return found.group(1)


def write_zip(path: Path, wheel: Path) -> None:
    entries = [("blender_manifest.toml", manifest_with(wheel).encode())]
    entries += [(name, (HERE / name).read_bytes()) for name in PACKAGE]
    entries.append((f"wheels/{wheel.name}", wheel.read_bytes()))
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = path.with_suffix(".zip.partial")
    with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as zf:
        for name, data in sorted(entries):
            info = zipfile.ZipInfo(name, STAMP)
            info.external_attr = 0o644 << 16
            info.compress_type = zipfile.ZIP_DEFLATED
            zf.writestr(info, data)
    partial.replace(path)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=ROOT / "target" / "blender",
                        help="the folder for the zip (default target/blender)")
    parser.add_argument("--wheel", type=Path,
                        help="use this wheel instead of building one")
    args = parser.parse_args()
    wheel = args.wheel or build_wheel(args.out / "wheels")
    if not wheel.exists():
        fail(f"{wheel}: no such wheel")
    zip_path = args.out / f"obbcage-{version()}-linux-x64.zip"
    write_zip(zip_path, wheel)
    print(zip_path)


if __name__ == "__main__":
    main()
