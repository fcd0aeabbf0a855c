"""Hostile FMUs: our own plants rebuilt with code injected at the start of every FMI function.

:func:`build_hostile_fmus` copies ``fmus/framework`` into a test folder, inserts a call of
``cosim_hostile("<FMI function>")`` as the first statement of every FMI function of the FMI 2.0
and 3.0 layers, and builds a plant on it. The injected code does nothing unless the process'
environment says so:

    COSIM_HOSTILE="<FMI function> <action> [<argument> [<n>]]"

misbehaves from the ``n``-th call (default the first) of that function on: ``exit`` / ``_exit`` /
``quick_exit`` with the argument as status, ``segfault``, ``abort``, ``sleep`` (for the argument
in seconds, then return), ``hang`` (never return), ``fork_exit`` (once: fork a child that ends
with ``_exit(argument)``, and abort unless it ended so). One build serves every case; a test sets
the variable for the ``cosim`` process it starts (:func:`hostile_env`).
"""

from __future__ import annotations

import os
import re
import shutil
from pathlib import Path

from project import ROOT

ENV = "COSIM_HOSTILE"

INJECTED = r"""
/* Injected by tests/support/hostile_fmus.py: misbehave in one FMI call, as $COSIM_HOSTILE says. */
#define _POSIX_C_SOURCE 200809L
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <unistd.h>
extern void quick_exit(int); /* C11; declared here for -std=c99 */
static void cosim_hostile(const char *call) {
    static long calls = 0;
    static int forked = 0;
    const char *spec = getenv("COSIM_HOSTILE");
    char name[64], action[32];
    long argument = 0, nth = 1;
    if (spec == NULL || sscanf(spec, "%63s %31s %ld %ld", name, action, &argument, &nth) < 2) return;
    if (strcmp(name, call) != 0 || ++calls < nth) return;
    if (strcmp(action, "exit") == 0) exit((int)argument);
    if (strcmp(action, "_exit") == 0) _exit((int)argument);
    if (strcmp(action, "quick_exit") == 0) quick_exit((int)argument);
    if (strcmp(action, "segfault") == 0) *(volatile int *)0 = 1;
    if (strcmp(action, "abort") == 0) abort();
    if (strcmp(action, "sleep") == 0) sleep((unsigned)argument);
    if (strcmp(action, "fork_exit") == 0 && !forked) { /* once: a child that ends with _exit(argument) */
        pid_t child = fork();
        int status = 0;
        forked = 1;
        if (child == 0) _exit((int)argument);
        if (child < 0 || waitpid(child, &status, 0) != child || !WIFEXITED(status)
            || WEXITSTATUS(status) != (int)argument) abort(); /* the child did not end as it asked */
    }
    if (strcmp(action, "hang") == 0) for (;;) pause();
}
"""

# A function definition of the FMI layers: return type, name, parameters, then the body's brace.
_DEFINITION = re.compile(r"^(?:const char \*|[A-Za-z_][A-Za-z0-9_]* \*?)(?P<name>fmi[A-Za-z0-9_]*)\([^;{]*?\)\s*\{",
                         re.MULTILINE)


def inject(source: str) -> tuple[str, list[str]]:
    """``source`` with the hostile call first in every FMI function, and the functions' names."""
    names: list[str] = []

    def insert(match: re.Match) -> str:
        name = match["name"]
        names.append(name)
        return f'{match.group(0)} cosim_hostile("{name}");'

    body = _DEFINITION.sub(insert, source)
    return INJECTED + body, names


def build_hostile_fmus(folder: Path, plant: str = "VehicleLongitudinal") -> dict[str, Path]:
    """Build ``plant`` on the injected framework into ``folder/build``: ``{"fmi2": path, "fmi3": path}``."""
    from cosim.fmubuild import build_all

    framework = folder / "framework"
    shutil.copytree(ROOT / "fmus" / "framework", framework)
    for layer in (framework / "fmi2Functions.c", framework / "fmi3Functions.c"):
        text, names = inject(layer.read_text())
        assert len(names) > 20, f"found only {names} in {layer.name}: the injection pattern is out of date"
        layer.write_text(text)
    (folder / plant).symlink_to(ROOT / "fmus" / plant, target_is_directory=True)
    results = build_all([plant], source_dir=folder, build_dir=folder / "build")
    return {("fmi3" if r.path.stem.endswith("-fmi3") else "fmi2"): r.path for r in results}


def hostile_env(spec: str | None, **extra: str) -> dict[str, str]:
    """The environment of a ``cosim`` process whose hostile FMUs misbehave as ``spec`` says."""
    env = {k: v for k, v in os.environ.items() if k != ENV}
    if spec is not None:
        env[ENV] = spec
    env.update(extra)
    return env
