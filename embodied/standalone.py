"""An evolved controller outside the simulator: standard library only.

``embodied export`` copies this file, as ``controller.py``, next to ``controller.json``.
On the robot::

    import controller
    ctrl = controller.load("controller.json")
    left, right = ctrl.step(raw_readings)   # one list of raw sensor readings, in order

``raw_readings`` follow ``controller.json``'s ``inputs`` order and units; each is mapped
to the [0, 1] range the controller evolved with by ``(raw - offset) / scale``, clipped;
a reading that is not a finite number (a sensor fault) raises ``ValueError``.
``step`` returns wheel speeds in the robot's units (``output_scale`` times the command in
[-1, 1]) and keeps recurrent state between calls; ``reset()`` clears it.

For a robot with other sensor ranges or wheel speeds (the Khepera transfer of the
evolutionary-robotics textbook chapter this simulator follows: "rescaling the parameters
... to appropriate ranges"), load with
``load(path, input_scale=[...], output_scale=...)`` (``input_scale`` and
``input_offset``: one number per input, or one number for every input).

Runs on Python 3.8 and later (a real robot's computer often has an older Python than
the simulator's); tests/test_standalone.py runs it on the oldest interpreter it finds.
"""

from __future__ import annotations

import json
import math

__all__ = ["Controller", "load", "neat_step"]


def _dot(w: list, x: list) -> float:
    """sum(w_i x_i) over two lists of one length (zip's length check needs Python 3.10)."""
    if len(w) != len(x):
        raise ValueError(f"{len(w)} weights for {len(x)} inputs: genes do not fit the inputs")
    return sum(wi * xi for wi, xi in zip(w, x))


def _per_input(given, exported: list, n: int, name: str) -> list:
    """One float per input: ``given`` (a list, or one number for every input), else the
    exported list."""
    if given is None:
        given = exported
    elif isinstance(given, (int, float)):
        given = [given] * n
    values = [float(x) for x in given]
    if len(values) != n:
        raise ValueError(f"{name} needs {n} values, one per input (or one number for all)")
    return values


class Controller:
    """The exported network or rule machine, evaluated one step at a time."""

    def __init__(
        self,
        doc: dict,
        input_scale: list | None = None,
        input_offset: list | None = None,
        output_scale: float | None = None,
    ) -> None:
        self.doc = doc
        self.kind = doc["kind"]
        self.inputs = list(doc["inputs"])
        self.genes = [float(g) for g in doc["genes"]]
        n = len(self.inputs)
        self.scale = _per_input(input_scale, doc["input_scale"], n, "input_scale")
        self.offset = _per_input(input_offset, doc["input_offset"], n, "input_offset")
        if not all(x != 0 for x in self.scale):
            raise ValueError("input_scale needs non-zero values (a reading is divided by it)")
        self.output_scale = float(output_scale if output_scale is not None else doc["output_scale"])
        for name, values in (
            ("input_scale", self.scale),
            ("input_offset", self.offset),
            ("output_scale", [self.output_scale]),
        ):
            if not all(math.isfinite(x) for x in values):
                raise ValueError(f"{name} needs finite numbers")
        self.params = doc.get("params", {})
        self.reset()

    def reset(self) -> None:
        """Clear the recurrent state (as at birth)."""
        self.state = [0.0] * int(self.doc.get("state_size", 0))

    def normalise(self, raw: list) -> list:
        """Raw readings mapped to [0, 1]; a reading that is not a finite number is refused
        (a sensor fault must not drive the wheels: NaN would be clipped to 0)."""
        got = len(raw) if hasattr(raw, "__len__") else type(raw).__name__
        if got != len(self.inputs):
            raise ValueError(
                f"expected a list of {len(self.inputs)} readings ({', '.join(self.inputs)}), "
                f"got {got}"
            )
        values = [float(r) for r in raw]
        bad = [k for k, v in enumerate(values) if not math.isfinite(v)]
        if bad:
            raise ValueError(f"reading {bad[0]} ({self.inputs[bad[0]]}) is {values[bad[0]]}")
        return [min(1.0, max(0.0, (v - o) / s)) for v, o, s in zip(values, self.offset, self.scale)]

    def command(self, x: list) -> tuple[float, float]:
        """Wheel commands in [-1, 1] for inputs already in [0, 1]."""
        g, n = self.genes, len(x)
        if self.kind in ("perceptron", "braitenberg"):
            rec = bool(self.params.get("recurrent", False)) and self.kind == "perceptron"
            per = n + (2 if rec else 0) + 1
            out = []
            for o in range(2):
                w = g[o * per : (o + 1) * per]
                z = w[-1] + _dot(w[:n], x)
                if rec:
                    z += w[n] * self.state[0] + w[n + 1] * self.state[1]
                out.append(math.tanh(z))
            if rec:
                self.state = list(out)
            return out[0], out[1]
        if self.kind in ("mlp", "elman"):
            hdim = int(self.params["hidden"])
            elman = self.kind == "elman"
            per = n + (hdim if elman else 0) + 1
            h = []
            for u in range(hdim):
                w = g[u * per : (u + 1) * per]
                z = w[-1] + _dot(w[:n], x)
                if elman:
                    z += sum(w[n + q] * self.state[q] for q in range(hdim))
                h.append(math.tanh(z))
            off = hdim * per
            out = []
            for o in range(2):
                w = g[off + o * (hdim + 1) : off + (o + 1) * (hdim + 1)]
                out.append(math.tanh(w[-1] + _dot(w[:hdim], h)))
            if elman:
                self.state = h
            return out[0], out[1]
        if self.kind == "rules":
            m, r = int(self.params["states"]), int(self.params["rules"])
            per = 2 + 3 * r
            s = int(self.state[0])
            for j in range(r):
                base = s * per + 2 + 3 * j
                if x[min(int(g[base] * n), n - 1)] > g[base + 1]:
                    s = min(int(g[base + 2] * m), m - 1)
                    break
            self.state = [float(s)]
            return g[s * per], g[s * per + 1]
        if self.kind == "constant":
            return g[0], g[1]
        if self.kind == "neat":
            return self._neat(x)
        raise ValueError(f"unknown controller kind {self.kind!r}")

    def _neat(self, x: list) -> tuple[float, float]:
        left, right, self.state = neat_step(self.genes, int(self.params["hidden"]), x, self.state)
        return left, right

    def step(self, raw: list) -> tuple[float, float]:
        """Wheel speeds (robot units) for one list of raw readings."""
        left, right = self.command(self.normalise(raw))
        return left * self.output_scale, right * self.output_scale


def neat_step(genes: list, hidden: int, x: list, state: list) -> tuple[float, float, list]:
    """One step of a NEAT network packed as in the simulator (``embodied.neat``: counts,
    ``hidden`` slots of hidden node ids, then (innovation, source, target, weight,
    enabled) per connection): (left, right, new state). One pass, each node once, in
    dependency order; a link from a node not yet evaluated (a self-loop, a cycle)
    carries that node's value of the previous step, kept in ``state`` (outputs, then
    hidden slots)."""
    g, n = genes, len(x)
    h, c = int(g[0]), int(g[1])
    slot = {float(k): k for k in range(n + 3)}  # inputs, bias, two outputs
    for j in range(h):
        slot[g[2 + j]] = n + 3 + j
    cs = 2 + hidden
    links = []
    for k in range(c):
        _, s, t, w, on = g[cs + 5 * k : cs + 5 * k + 5]
        if on != 0.0 and s in slot and t in slot:
            links.append((slot[s], slot[t], w))
    val = [*x, 1.0, *state[: 2 + h]]
    todo = list(range(n + 1, n + 3 + h))
    done = set()
    while todo:
        ready = [
            v for v in todo if all(s in done or s <= n or s == v for s, t, _ in links if t == v)
        ]
        v = ready[0] if ready else todo[0]
        acc = 0.0
        for s, t, w in links:
            if t == v:
                acc += w * val[s]
        val[v] = math.tanh(acc)
        done.add(v)
        todo.remove(v)
    new = list(state)
    new[: 2 + h] = val[n + 1 :]
    return val[n + 1], val[n + 2], new


def load(path: str, **rescale) -> Controller:
    """Load ``controller.json``; keyword arguments override its scaling (see module doc)."""
    with open(path, encoding="utf-8") as f:
        return Controller(json.load(f), **rescale)
