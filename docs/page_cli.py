"""What the docs/make_<page>.py scripts that write one page share (make_monee.py,
make_odneat.py, make_selection.py): their command line (``--quick``, ``--seeds``,
``--work``, ``--out``, ``--report-only``), where their runs and page go (a quick run
works in a temporary folder and writes under ``runs/<name>-quick/``, so that a smoke test
never overwrites the committed page), the interval formatter and the paired interval,
and writing a page so that the hand-written reading after :data:`NOTES` survives
regeneration.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path

DOCS = Path(__file__).resolve().parent
NOTES = "<!-- notes: hand-written, kept when the page is regenerated -->"
SMOKE = (
    "**Quick mode: a smoke test, not a result.** Two seeds of short, small runs show that "
    "the script works; its numbers are not the published design's and get no verdict.\n"
)
NO_VERDICT = "no verdict (quick mode, a smoke test)"


def fmt(c: tuple[float, float, float], d: int = 3) -> str:
    """A mean with its 95 % interval, ``n/a`` without a mean, and "one value: no interval"
    where a single value has none (``mean_ci`` gives NaN bounds)."""
    if math.isnan(c[0]):
        return "n/a"
    if math.isnan(c[1]) or math.isnan(c[2]):
        return f"{c[0]:.{d}f} (one value: no interval)"
    return f"{c[0]:.{d}f} [{c[1]:.{d}f}, {c[2]:.{d}f}]"


def paired(a: list[float], b: list[float]) -> tuple[float, float, float]:
    """95 % t interval of the per-seed difference a - b (seeds in the same order; the
    longer list's extra seeds, not yet run in the other, left out)."""
    from embodied.sweep import mean_ci

    n = min(len(a), len(b))
    return mean_ci([a[i] - b[i] for i in range(n)])


def side(d: tuple[float, float, float]) -> str:
    """Where an interval of a difference lies: above, below or level with 0, or "no
    interval" (one value, or none)."""
    if math.isnan(d[1]) or math.isnan(d[2]):
        return "no interval"
    return "above" if d[1] > 0 else ("below" if d[2] < 0 else "level with")


def parser(doc: str, name: str, per: str, work: str) -> argparse.ArgumentParser:
    """The shared options of ``make_<name>.py``; ``per`` names what a seed count is per,
    ``work`` the default runs folder. Scripts add their own options after these."""
    ap = argparse.ArgumentParser(description=doc.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="2 seeds of short small runs")
    ap.add_argument("--seeds", type=int, default=None, help=f"seeds per {per} (default 10)")
    ap.add_argument(
        "--work",
        type=Path,
        default=None,
        help=f"runs folder (default {work}; with --quick a temporary folder, deleted after)",
    )
    ap.add_argument(
        "--out",
        type=Path,
        default=None,
        help=f"page to write (default docs/{name}.md; with --quick runs/{name}-quick/{name}.md)",
    )
    ap.add_argument("--report-only", action="store_true", help="summarise what has run")
    return ap


def require_plots() -> None:
    """Stop with one error line, before any run (so that none is wasted), when the page's
    figures cannot be drawn: matplotlib is not installed."""
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        print(
            "error: this page's figures need matplotlib, which is not installed: "
            "python -m pip install -e '.[plots]'",
            file=sys.stderr,
        )
        raise SystemExit(2) from None


def settle(ap: argparse.ArgumentParser, a: argparse.Namespace, name: str) -> int:
    """Fill in ``a.out`` and return the seeds (at least 2, for 95 % intervals); exit
    with one line if the figures cannot be drawn (:func:`require_plots`)."""
    require_plots()
    if a.out is None:
        a.out = Path(f"runs/{name}-quick/{name}.md") if a.quick else DOCS / f"{name}.md"
    a.out.parent.mkdir(parents=True, exist_ok=True)
    seeds = a.seeds or (2 if a.quick else 10)
    if seeds < 2:
        ap.error("--seeds must be at least 2 (95 % intervals)")
    return seeds


@contextlib.contextmanager
def work_folder(a: argparse.Namespace, default: str) -> Iterator[Path]:
    """The runs folder: ``--work``, else a temporary one for ``--quick``, else ``default``."""
    if a.quick and a.work is None:
        with tempfile.TemporaryDirectory() as tmp:
            yield Path(tmp)
    else:
        yield a.work or Path(default)


def write_page(out: Path, text: str) -> None:
    """Write ``text`` to ``out``, keeping what follows :data:`NOTES` in the page there."""
    if out.exists() and NOTES in (old := out.read_text()):
        text += "\n" + old[old.index(NOTES) :]
    out.write_text(text)
    print(f"wrote {out}")
