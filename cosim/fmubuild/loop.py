"""The compiled stepping loop (``fmus/loop/cosim_loop.c``): built like the FMUs, loaded by the master.

:func:`build_loop` compiles the loop into a shared library ``<build_dir>/loop/<platform>/``
(``libcosim_loop.so``, ``cosim_loop.dll``, ``libcosim_loop.dylib``) with the machine's C compiler
for the native platform and zig for the others; ``cosim build-fmus`` builds it with the FMUs,
for the platforms it builds the FMUs for. :mod:`cosim.master.compiled` loads the native one at run
time (no compiler at import) and falls back to the Python loop when it is absent.

``-ffp-contract=off`` keeps ``scale * y + offset`` two rounded operations, as in Python (a fused
multiply-add would round once and change results in the last bit).
"""

from __future__ import annotations

from pathlib import Path

from cosim.fmubuild.host import compile_one_file
from cosim.fmubuild.platforms import Platform, resolve_platforms

LOOP_SOURCE = "loop/cosim_loop.c"
LOOP_CFLAGS = ("-std=c99", "-O2", "-shared", "-fPIC", "-fvisibility=hidden", "-ffp-contract=off",
               "-Wall", "-Wextra", "-Wpedantic", "-Werror")


def loop_library_name(platform: Platform) -> str:
    """``libcosim_loop.so`` / ``cosim_loop.dll`` / ``libcosim_loop.dylib``."""
    return ("cosim_loop" if platform.system == "windows" else "libcosim_loop") + platform.extension


def build_loop(platform: Platform, source_dir: Path, build_dir: Path) -> Path:
    """The loop's shared library for ``platform``, compiled if its source or compiler changed."""
    output = Path(build_dir) / "loop" / platform.name / loop_library_name(platform)
    libs = [] if platform.system in ("windows", "darwin") else ["-lm"]
    return compile_one_file(Path(source_dir) / LOOP_SOURCE, output, platform, LOOP_CFLAGS, libs,
                            "the compiled stepping loop")


def build_loops(platforms: str | list[str] | None = "native", source_dir: Path | None = None,
                build_dir: Path | None = None, force: bool = False) -> list[tuple[Path, bool]]:
    """The loop for each platform of ``platforms`` (as ``cosim build-fmus --platforms``):
    ``(path, rebuilt)`` each, into ``<build_dir>/loop/`` (default: the fmus/ folder's build/)."""
    from cosim.fmubuild.build import default_build_dir, default_source_dir

    source_dir = Path(source_dir) if source_dir else default_source_dir()
    build_dir = Path(build_dir) if build_dir else default_build_dir(source_dir)
    built = []
    for platform in resolve_platforms(platforms):
        output = Path(build_dir) / "loop" / platform.name / loop_library_name(platform)
        stamp = output.with_name(output.name + ".input-hash")
        if force:
            stamp.unlink(missing_ok=True)
        before = stamp.read_text() if stamp.is_file() else None
        build_loop(platform, source_dir, build_dir)
        built.append((output, stamp.read_text() != before))
    return built
