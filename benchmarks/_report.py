"""What the benchmark scripts' reports share: when and where a run happened, and writing it out.

Every report states the machine (CPU model, vector extensions, cores, library versions: the same
label a grid row records, :func:`rescam.machine.machine_label`) and the load average, because
other work on the cores changes the seconds; only ratios measured in one run compare.
"""

from __future__ import annotations

import os
from datetime import datetime, timezone
from pathlib import Path

from rescam.machine import machine_info, machine_label

__all__ = ["load_average", "run_line", "markdown_table", "emit"]


def load_average() -> str:
    """The 1 / 5 / 15-minute load average, or 'n/a' where the OS has none."""
    try:
        return " / ".join(f"{v:.2f}" for v in os.getloadavg())
    except OSError:
        return "n/a"


def run_line(detail: str = "") -> str:
    """'<UTC time>; <machine>; load average <...>' and ``detail`` after a '; '."""
    line = (f"{datetime.now(timezone.utc):%Y-%m-%d %H:%M} UTC; {machine_label(machine_info())}; "
            f"load average {load_average()}")
    return f"{line}; {detail}" if detail else line


def markdown_table(header, rows) -> str:
    """A Markdown table of ``header`` and ``rows`` (cells as ``str``), without a final newline."""
    out = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    out += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(out)


def emit(text: str, out: Path | None) -> None:
    """Print the report and, given a path, write it there (parent folders created)."""
    print(text)
    if out is not None:
        out = Path(out)
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(text)
