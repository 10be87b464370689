"""Build the controller's compiled modules with mypyc (what ``./run`` does when they are stale).

    python -m bench.native            # build when missing or stale (sources or interpreter changed)
    python -m bench.native --force    # build again
    python -m bench.native --status   # say whether the controller loads compiled, and why not

mypyc (part of mypy, the project's type checker: the ``test`` extra) turns the controller's
per-tick modules (:data:`MODULES`), type-annotated Python, into C extension modules, compiled by
the system's C compiler. They are the same code: the sources stay the only copy, and
:mod:`controller._native` loads the build only while its stamp matches them, byte for byte.
The controller is then about three times faster per tick (README, "Speed").

The build is made in a temporary directory from a copy of ``controller/*.py`` (so nothing is
written into the source tree, and the project's pyproject.toml is not read by the build's
setuptools) and moved into place whole, stamp last: an interrupted or failed build leaves the
previous state. Without a C compiler or mypyc it fails with the reason, and the controller
stays pure Python (correct, slower). Takes about 40 s on one core.
"""

from __future__ import annotations

import argparse
import importlib.metadata
import json
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from controller import _native

# The modules a tick runs through (controller.supervisor.step and everything it calls, the
# bench's loop and driver). Not compiled: the pydantic calibration and scenario files (file
# boundary), the transitions machine's model (the library sets attributes on it), the frozen
# signal records and enums (the bench builds them with fast constructors), the CLI, coverage and
# diagram writers.
MODULES: tuple[str, ...] = (
    "controller/assist",
    "controller/compiled",
    "controller/control_laws",
    "controller/derived",
    "controller/fault_policy",
    "controller/faults",
    "controller/fuel_hold",
    "controller/gears",
    "controller/guards",
    "controller/hill_hold",
    "controller/launch",
    "controller/output_guards",
    "controller/overrun",
    "controller/sequencer",
    "controller/shifting",
    "controller/starter",
    "controller/supervisor",
    "controller/synchronisers",
    # the bench's tick loop and its driver model (bench.closed_loop._run_ticks)
    "bench/closed_loop",
    "bench/driver",
)

_MYPY_INI = """\
[mypy]
python_version = {version}
ignore_missing_imports = True
check_untyped_defs = True
"""


class BuildError(RuntimeError):
    """mypyc or the C compiler failed; the message ends with the tail of their output."""


def compiler_version() -> str:
    try:
        return importlib.metadata.version("mypy")
    except importlib.metadata.PackageNotFoundError as exc:
        raise BuildError(
            "mypyc is not installed (it comes with mypy: pip install 'hhb[test]')"
        ) from exc


def build(directory: Path | None = None, *, log: Path | None = None) -> Path:
    """Compile :data:`MODULES` into ``directory`` (default :func:`controller._native.native_dir`)
    and write its stamp. Returns the directory. Raises :class:`BuildError`."""
    directory = _native.native_dir() if directory is None else directory
    version = compiler_version()
    digests = _native.source_digests()
    with tempfile.TemporaryDirectory(prefix="hhb-native-") as tmp:
        work = Path(tmp)
        for package in _native.PACKAGES:
            (work / package).mkdir()
        for rel in digests:
            shutil.copy2(_native.REPO_ROOT / rel, work / rel)
        if _native.source_digests(work) != digests:  # a source changed while being copied
            raise BuildError("sources changed during the build; run it again")
        version_xy = f"{sys.version_info[0]}.{sys.version_info[1]}"
        (work / "mypy.ini").write_text(_MYPY_INI.format(version=version_xy))
        cmd = [sys.executable, "-m", "mypyc", "--config-file", "mypy.ini"]
        cmd += [f"{m}.py" for m in MODULES]
        proc = subprocess.run(cmd, cwd=work, capture_output=True, text=True, check=False)
        output = proc.stdout + proc.stderr
        if log is not None:
            log.write_text(output)
        if proc.returncode != 0:
            tail = "\n".join(output.strip().splitlines()[-15:])
            raise BuildError(f"mypyc failed (exit {proc.returncode}):\n{tail}")
        libs = sorted(work.glob("*__mypyc*"))
        modules = {
            m: sorted(work.glob(f"{m}.*.so")) + sorted(work.glob(f"{m}.*.pyd")) for m in MODULES
        }
        missing = [m for m, found in modules.items() if len(found) != 1]
        if len(libs) != 1 or missing:
            raise BuildError(f"mypyc left no extension for {missing or 'the shared library'}")
        directory.parent.mkdir(parents=True, exist_ok=True)
        staging = Path(tempfile.mkdtemp(prefix=directory.name + ".new-", dir=directory.parent))
        (staging / "lib").mkdir(parents=True)
        shutil.copy2(libs[0], staging / "lib" / libs[0].name)
        for package in _native.PACKAGES:
            (staging / "pkg" / package).mkdir(parents=True)
        for m, found in modules.items():
            shutil.copy2(found[0], staging / "pkg" / m.split("/")[0] / found[0].name)
        stamp = {
            "interpreter": _native.interpreter_tag(),
            "compiler": version,
            "modules": list(MODULES),
            "sources": digests,
        }
        (staging / _native.STAMP_NAME).write_text(json.dumps(stamp, indent=1, sort_keys=True))
        # into place whole: the old build moves aside first (a loader meanwhile finds none and
        # stays pure Python); a build running beside this one may finish first, and then its
        # build, of the same sources, is kept
        old = Path(tempfile.mkdtemp(prefix=directory.name + ".old-", dir=directory.parent))
        try:
            if directory.exists():
                directory.rename(old / "build")
            staging.rename(directory)
        finally:
            shutil.rmtree(staging, ignore_errors=True)
            shutil.rmtree(old, ignore_errors=True)
    return directory


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.native", description=__doc__.splitlines()[0])
    ap.add_argument("--force", action="store_true", help="build even when the build is current")
    ap.add_argument("--status", action="store_true", help="report only; build nothing")
    args = ap.parse_args(argv)
    ok, reason = _native.check()
    if args.status:
        print(f"controller: {reason}")
        return 0
    if ok and not args.force:
        return 0
    if reason.endswith("(HHB_NATIVE=0)"):
        print("native: HHB_NATIVE=0, nothing built", file=sys.stderr)
        return 0
    directory = _native.native_dir()
    print(f"native: compiling the controller with mypyc into {directory} ...", file=sys.stderr)
    t0 = time.perf_counter()
    try:
        build(directory)
    except (BuildError, OSError) as exc:
        print(
            f"native: build failed, the controller runs as pure Python (slower): {exc}",
            file=sys.stderr,
        )
        return 1
    print(f"native: done in {time.perf_counter() - t0:.0f} s", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
