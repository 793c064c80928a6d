"""Repairing a recording cut short: an ``.rrd`` whose writer was killed or failed.

rerun writes an RRD footer (its manifest) when a recording is closed; a run killed by
SIGKILL or a power cut, or a write that did not fit (a full disk, a file-size limit),
leaves a file without it, which ``rerun rrd verify`` rejects and
the viewer reads only slowly. Every message before the cut is intact, so rewriting the
file with ``rerun rrd merge --continue-on-error`` (the rerun CLI that ships with
rerun-sdk) gives a complete recording of everything logged up to the cut. A resumed
run repairs its earlier recordings this way before it writes its own part.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import subprocess
import sys
from pathlib import Path

__all__ = ["repair_recording", "verify_recording"]


def _rerun() -> str | None:
    exe = Path(sys.executable).with_name("rerun")
    return str(exe) if exe.exists() else shutil.which("rerun")


def verify_recording(path: Path) -> str | None:
    """What ``rerun rrd verify`` finds wrong with a recording (None: nothing; also None
    when no rerun CLI is installed, since nothing can be checked then)."""
    exe = _rerun()
    if exe is None:
        return None
    r = subprocess.run(
        [exe, "rrd", "verify", str(path)], capture_output=True, text=True, timeout=600, check=False
    )
    if r.returncode == 0:
        return None
    lines = [x.strip() for x in (r.stderr + r.stdout).splitlines() if x.strip()]
    found = next((x for x in lines if "rrd" in x.lower() or "footer" in x.lower()), "invalid")
    return found.split('": ', 1)[1] if found.startswith('"') and '": ' in found else found


def repair_recording(path: Path) -> str | None:
    """Rewrite a recording rerun cannot verify into one it can; returns what was done
    (a sentence for the user) or None when the file was fine.

    The original is replaced only by a rewritten file that verifies; otherwise it stays
    as it was and the sentence says so.
    """
    problem = verify_recording(path)
    if problem is None:
        return None
    exe = _rerun()
    tmp = path.with_name(path.name + ".repair.tmp")
    try:
        r = subprocess.run(
            [exe, "rrd", "merge", "--continue-on-error", str(path), "-o", str(tmp)],
            capture_output=True,
            text=True,
            timeout=3600,
            check=False,
        )
        if r.returncode == 0 and verify_recording(tmp) is None:
            os.replace(tmp, path)
            return f"{problem} (cut short by its run); rewritten with its footer"
    finally:
        with contextlib.suppress(OSError):
            tmp.unlink(missing_ok=True)
    return f"{problem}; left as it is (rerun rrd merge could not rewrite it)"
