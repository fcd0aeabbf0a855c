"""Run docs/tutorial.md as written: its file blocks (```lang NAME) are written into a folder, its
bash blocks run there line by line, in order. A line ending in ``# exit N`` must exit with N,
every other with 0. Used by tests/docs/test_tutorial.py and .github/workflows/tutorial.yml:

    python tests/support/tutorial.py docs/tutorial.md out/tutorial
"""

from __future__ import annotations

import re
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

FENCE = re.compile(r"^```(\w+)(?: +(\S+))?\n(.*?)^```", re.MULTILINE | re.DOTALL)


@dataclass(frozen=True)
class Step:
    command: str
    expected: int
    returncode: int
    stdout: str
    stderr: str

    @property
    def ok(self) -> bool:
        return self.returncode == self.expected


def blocks(text: str) -> list[tuple[str, str | None, str]]:
    """``(language, file name or None, body)`` of every fenced block, in order."""
    return [(m.group(1), m.group(2), m.group(3)) for m in FENCE.finditer(text)]


def commands(text: str) -> list[tuple[str, int]]:
    """The bash lines and the exit code each must give."""
    found = []
    for language, name, body in blocks(text):
        if language != "bash" or name is not None:
            continue
        for line in body.splitlines():
            line = line.strip()
            if not line or line.startswith("#"):
                continue
            match = re.search(r"#\s*exit (\d+)\s*$", line)
            found.append((line, int(match.group(1)) if match else 0))
    return found


def run(tutorial: Path, folder: Path, timeout: float = 300) -> list[Step]:
    """Write the files, run the commands (stopping at the first unexpected exit code)."""
    text = tutorial.read_text()
    folder.mkdir(parents=True, exist_ok=True)
    for _, name, body in blocks(text):
        if name is not None:
            (folder / name).write_text(body)
    steps = []
    for command, expected in commands(text):
        done = subprocess.run(command, shell=True, cwd=folder, capture_output=True, text=True, timeout=timeout)
        steps.append(Step(command, expected, done.returncode, done.stdout, done.stderr))
        if done.returncode != expected:
            break
    return steps


if __name__ == "__main__":
    result = run(Path(sys.argv[1]), Path(sys.argv[2]))
    for step in result:
        print(f"{'ok ' if step.ok else 'BAD'} (exit {step.returncode}, expected {step.expected}) $ {step.command}")
        if not step.ok:
            print(step.stdout, step.stderr, sep="\n")
    sys.exit(0 if result and all(s.ok for s in result) else 1)
