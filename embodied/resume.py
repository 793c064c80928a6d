"""Resuming a run: which checkpoint to trust, verified before anything is written.

A checkpoint names its run (:func:`identity`): the scenario, the seed, the run id that
``config.json`` got when the run was created, and the resolved configuration (every key
but ``run.steps``, which ``--steps`` may extend) with its SHA-256. :func:`choose`
accepts a checkpoint only if

- its file is complete and its hash matches (:func:`embodied.checkpoint.read_checkpoint`);
- it is this folder's run: a checkpoint copied from another run, or a ``config.json``
  edited since the checkpoint was written, is refused with a line naming what differs
  (no fallback: the folder was tampered with, not torn by a crash);
- every data file still holds at least the bytes it recorded, ending with a complete
  row (:meth:`embodied.record.Recorder.verify`); files are cut back to those sizes,
  never padded.

When ``checkpoint.pkl`` fails the first or the last test and ``checkpoint.pkl.prev``
passes them all, the run resumes from the older one and says so on stderr (a run killed
while writing, or a tail lost in a power cut); when neither does, it is refused. Nothing
in the folder has been touched at that point.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

from embodied.checkpoint import CheckpointError, load_checkpoint
from embodied.config import Config

__all__ = ["choose", "identity", "version_differences"]


def _flat(d: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out |= _flat(v, f"{prefix}{k}.")
        else:
            out[f"{prefix}{k}"] = v
    return out


def identity(scenario: str, cfg: Config, run_id: str | None) -> dict[str, Any]:
    """What names a run in its checkpoints: scenario, seed, run id, configuration."""
    config = json.loads(json.dumps(_flat(cfg.to_dict()), default=str))
    config.pop("run.steps", None)
    text = json.dumps(config, sort_keys=True, separators=(",", ":"))
    return {
        "scenario": scenario,
        "seed": cfg.run.seed,
        "run_id": run_id,
        "config_sha256": hashlib.sha256(text.encode()).hexdigest(),
        "config": config,
    }


def _mismatch(found: dict[str, Any], expected: dict[str, Any]) -> str | None:
    """What differs between a checkpoint's identity and the folder's (None: nothing)."""
    if found["scenario"] != expected["scenario"]:
        return (
            f"a checkpoint of this folder's {expected['scenario']} run "
            f"(it is of a {found['scenario']} run)"
        )
    if expected["run_id"] is not None and found["run_id"] != expected["run_id"]:
        seeds = (
            f"seed {found['seed']}, this folder's config.json seed {expected['seed']}"
            if found["seed"] != expected["seed"]
            else f"seed {found['seed']} too"
        )
        return (
            f"a checkpoint of this folder's run {expected['run_id'][:12]} (it is of run "
            f"{str(found['run_id'])[:12]}, {seeds}: copied from another run folder?)"
        )
    if found["config_sha256"] != expected["config_sha256"]:
        a, b = found["config"], expected["config"]
        keys = sorted(k for k in a.keys() | b.keys() if a.get(k) != b.get(k))
        said = ", ".join(f"{k} = {b.get(k)!r} (the run used {a.get(k)!r})" for k in keys[:3])
        more = f" and {len(keys) - 3} more" if len(keys) > 3 else ""
        return (
            f"the configuration its run was made with (config.json now says {said}{more}: "
            "config.json was edited after the run started; put it back, or start a new run)"
        )
    return None


def choose(
    folder: Path, expected: dict[str, Any], verify: Any
) -> tuple[dict[str, Any], dict[str, Any]]:
    """The checkpoint to resume from: (header, payload); see the module docstring.

    Args:
        folder: the run folder.
        expected: :func:`identity` of the folder's run (from its config.json).
        verify: ``verify(recorder_offsets) -> problem or None`` for the data files.

    Raises:
        CheckpointError: no checkpoint passes, or one belongs to another run.
    """

    def check(path: Path, header: dict[str, Any], payload: dict[str, Any]) -> str | None:
        found = payload.get("identity")
        if found is None and payload.get("scenario", expected["scenario"]) != expected["scenario"]:
            found = {**expected, "scenario": payload["scenario"]}  # a format 5 or older one
        if found is not None:
            wrong = _mismatch(found, expected)
            if wrong is not None:
                raise CheckpointError(path, wrong)
        problem = verify(payload["recorder"])
        return (
            None if problem is None else f"a checkpoint whose files are intact (it needs {problem})"
        )

    return load_checkpoint(folder, check, action="resuming from")


def version_differences(config_doc: dict[str, Any]) -> str:
    """The versions a run folder's config.json records that differ from this process's
    (``"numpy 1.26.4 -> 2.1.0"``), or an empty string."""
    import platform

    import numba
    import numpy as np
    import pymunk

    from embodied import __version__

    now = {
        "embodied": __version__,
        "python": platform.python_version(),
        "numpy": np.__version__,
        "pymunk": pymunk.version,
        "numba": numba.__version__,
        "platform": platform.platform(),
    }
    then = {**config_doc, "embodied": config_doc.get("package_version")}
    return ", ".join(
        f"{k} {then[k]} -> {v}" for k, v in now.items() if then.get(k) not in (None, v)
    )
