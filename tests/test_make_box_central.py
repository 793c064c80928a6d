"""docs/make_box_central.py: the quick mode runs end to end, the GA's selection keeps its
elites and mutates the rest, and the verdict follows its rule."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]


def _module():
    spec = importlib.util.spec_from_file_location(
        "make_box_central", ROOT / "docs" / "make_box_central.py"
    )
    mod = importlib.util.module_from_spec(spec)
    sys.modules["make_box_central"] = mod  # its worker processes unpickle its jobs by name
    spec.loader.exec_module(mod)
    return mod


def test_quick_mode_writes_the_page_and_the_figure_and_keeps_the_notes(tmp_path):
    pytest.importorskip("matplotlib")
    mb = _module()
    work, out = tmp_path / "work", tmp_path / "docs" / "box-central.md"
    assert mb.main(["--quick", "--work", str(work), "--out", str(out)]) == 0
    text = out.read_text()
    assert (
        "| | continuing (2 seeds) | trials (2 seeds) | trials-f (2 seeds) |\n|---|---|---|---|"
        in text
    )
    for mode in mb.MODES:
        assert text.count(f"**{mode}: the GA") == 1
    assert (out.parent / "figures" / "box-central-quick.png").stat().st_size > 10_000
    runs = sorted(p.relative_to(work).as_posix() for p in work.glob("*/s*.json"))
    assert runs == sorted(f"{m}/s0{k}.json" for m in mb.MODES for k in (1, 2))
    run = json.loads((work / "trials" / "s01.json").read_text())
    assert len(run["population"]) == mb.QUICK_STEPS // mb.GENERATION
    assert np.array(run["genomes"]).shape[0] == mb.ELITE
    out.write_text(text + "\n" + mb.page_cli.NOTES + "\nour reading\n")
    assert mb.main(["--quick", "--work", str(work), "--out", str(out), "--report-only"]) == 0
    again = out.read_text()
    assert again.startswith(text) and again.endswith(mb.page_cli.NOTES + "\nour reading\n")


def test_selection_keeps_the_elites_and_mutates_copies_of_them():
    mb = _module()
    n, g = 24, 5
    genomes = np.arange(n * g, dtype=float).reshape(n, g) / (2 * n * g)
    fit = np.zeros(n)
    best = np.array([3, 7, 11, 15, 19, 23])
    fit[best] = [6, 5, 4, 3, 2, 1]
    lo, hi = np.zeros(g), np.full(g, 0.5)
    new = mb.select(genomes, fit, np.random.default_rng(0), np.full(g, 1e-3), lo, hi)
    assert np.array_equal(new[best], genomes[best])
    rest = np.setdiff1d(np.arange(n), best)
    near = np.abs(new[rest][:, None, :] - genomes[best][None]).max(axis=2)
    assert np.all(near.min(axis=1) < 0.01)  # each is close to one elite
    assert not np.any(np.all(new[rest][:, None, :] == genomes[best][None], axis=2))
    wide = mb.select(genomes, fit, np.random.default_rng(0), np.full(g, 10.0), lo, hi)
    assert wide.min() >= 0.0 and wide.max() <= 0.5


def test_verdict_rule():
    mb = _module()

    def s(end, elites, random, vehicle):
        return {
            "end": end,
            "frozen_elites": elites,
            "frozen_random": random,
            "frozen_vehicle": vehicle,
        }

    rand, veh = (0.01, 0.0, 0.02), (0.05, 0.03, 0.07)
    assert mb.verdict(s((0.02, -0.01, 0.05), (0.06, 0.04, 0.08), rand, veh)).endswith(
        "does not find pushing"
    )
    assert mb.verdict(s((0.02, 0.01, 0.03), (0.03, 0.015, 0.04), rand, veh)).endswith(
        "does not find pushing"
    )
    assert "less than" in mb.verdict(s((0.02, 0.01, 0.03), (0.025, 0.021, 0.029), rand, veh))
    assert "as good as" in mb.verdict(s((0.04, 0.02, 0.06), (0.05, 0.03, 0.07), rand, veh))
    assert mb.verdict(s((float("nan"),) * 3, (0.0,) * 3, rand, veh)) == "not run"
