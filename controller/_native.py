"""The compiled build (mypyc) of the per-tick modules, used only for the sources it was built from.

``bench.native`` compiles the controller's per-tick modules and the bench's tick loop with mypyc
into a directory beside the interpreter (``<sys.prefix>/hhb-native``, or ``$HHB_NATIVE_DIR``),
with a stamp that records the SHA-256 of every ``controller/*.py`` and ``bench/*.py`` it was
built from (:data:`PACKAGES`), the interpreter and the compiler. At import, each package's
``__init__`` calls :func:`activate`, which compares the stamp with the sources on disk. All
equal: the build's directory goes first on the package's ``__path__``, so ``import
controller.faults`` loads the compiled module; anything differs (a source edited, another
Python, another checkout): nothing changes and the pure-Python modules load, as they always do
without a build. The modules are compiled as one group (one shared library that calls across
them directly), so the check is all or nothing over both packages. The compiled
modules are the same code (no source is kept beside them), so the decisions and the floats are
the same; ``tests/bench_tests/test_native_build.py`` compares a closed-loop run of both.

``HHB_NATIVE=0`` in the environment keeps the pure-Python modules whatever is built (the
mutation benchmark uses it: a mutant is a source edit the compiled build would not contain).

Standard library only, and nothing here runs per tick.
"""

from __future__ import annotations

import hashlib
import json
import os
import sys
from pathlib import Path

STAMP_NAME = "stamp.json"
PACKAGE_ROOT = Path(__file__).resolve().parent
REPO_ROOT = PACKAGE_ROOT.parent
# the packages whose top-level modules the build may compile (all of their *.py are stamped)
PACKAGES = ("controller", "bench")

# What the last activate() found, for reports ("compiled (mypyc)" or why not).
status = "pure Python (not checked)"
_checked: tuple[bool, str] | None = None  # activate()'s check, made once


def native_dir() -> Path:
    """Where the compiled build lives: ``$HHB_NATIVE_DIR`` or ``<sys.prefix>/hhb-native``."""
    given = os.environ.get("HHB_NATIVE_DIR")
    return Path(given) if given else Path(sys.prefix) / "hhb-native"


def interpreter_tag() -> str:
    """The interpreter a build is bound to (extension modules are per version and platform)."""
    return f"{sys.implementation.cache_tag}-{sys.platform}-{sys.maxsize.bit_length() + 1}bit"


def source_digests(root: Path = REPO_ROOT) -> dict[str, str]:
    """SHA-256 of every top-level ``*.py`` of :data:`PACKAGES` under ``root``, by relative
    path (``controller/faults.py``), sorted."""
    return {
        f"{package}/{p.name}": hashlib.sha256(p.read_bytes()).hexdigest()
        for package in PACKAGES
        for p in sorted((root / package).glob("*.py"))
    }


def check(directory: Path | None = None, root: Path = REPO_ROOT) -> tuple[bool, str]:
    """(usable, reason): whether the build in ``directory`` was made from the sources under
    ``root`` by this interpreter."""
    if os.environ.get("HHB_NATIVE", "1") == "0":
        return False, "pure Python (HHB_NATIVE=0)"
    directory = native_dir() if directory is None else directory
    stamp_path = directory / STAMP_NAME
    try:
        stamp = json.loads(stamp_path.read_text())
    except FileNotFoundError:
        return False, f"pure Python (no compiled build in {directory})"
    except (OSError, ValueError) as exc:
        return False, f"pure Python (unreadable {stamp_path}: {exc})"
    if stamp.get("interpreter") != interpreter_tag():
        return False, f"pure Python (build for {stamp.get('interpreter')}, not {interpreter_tag()})"
    if stamp.get("sources") != source_digests(root):
        return False, f"pure Python (the sources differ from those of the build in {directory})"
    return True, f"compiled (mypyc {stamp.get('compiler', '?')}, {len(stamp['modules'])} modules)"


def activate(package: str, package_path: list[str]) -> bool:
    """Put the compiled build of ``package`` first on ``package_path`` (the package's
    ``__path__``) when :func:`check` allows it; sets :data:`status`. Returns whether it did."""
    global status, _checked
    if _checked is None:  # one check for both packages (hashing every source once a process)
        _checked = check()
    ok, status = _checked
    if not ok:
        return False
    directory = native_dir()
    lib = str(directory / "lib")  # the group's shared library, imported by each module's shim
    if lib not in sys.path:
        sys.path.append(lib)
    compiled = str(directory / "pkg" / package)
    if compiled not in package_path:
        package_path.insert(0, compiled)
    return True


if __name__ == "__main__":  # ``python controller/_native.py``: exit 0 when the build is current
    sys.exit(0 if check()[0] else 1)
