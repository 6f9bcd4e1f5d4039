"""Timing helpers shared by the benchmark scripts: medians of repeated runs, and the run's provenance."""

from __future__ import annotations

import platform
import subprocess
from pathlib import Path
from typing import List

from afdsc.bench import median_seconds  # noqa: F401  (one timing helper for the verb and the scripts)

ROOT = Path(__file__).resolve().parents[1]


def provenance() -> str:
    try:
        commit = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True
        ).stdout.strip()
    except OSError:
        commit = "unknown"
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"commit {commit or 'unknown'}, {cpu}, Python {platform.python_version()}"


def replace_marked(path: "str | Path", begin: str, end: str, text: str) -> None:
    """Puts ``text`` between the markers ``begin`` and ``end`` of the file at ``path`` (each there once)."""
    path = Path(path)
    content = path.read_text(encoding="utf-8")
    if content.count(begin) != 1 or content.count(end) != 1:
        raise SystemExit(f"{path}: needs the markers {begin!r} and {end!r} once each")
    head, rest = content.split(begin)
    _, tail = rest.split(end)
    path.write_text(f"{head}{begin}\n{text}\n{end}{tail}", encoding="utf-8")


def table(headers: List[str], rows: List[List[str]]) -> str:
    lines = ["| " + " | ".join(headers) + " |", "|" + "|".join(" --- " for _ in headers) + "|"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)
