"""Robot sensors: IR proximity, light, ground, battery and bumper, with noise at every level.

IR proximity has three response models (``sensors.ir.model``):

``ray``
    Jakobi et al. (1995), the seed's eq. 4.3: a sensor casts K rays at angles beta_k
    across its aperture and reads ``s = sum_k w_k max(0, a / d_k^2 + b)``, clipped to
    [0, 1], with ``w_k = cos(beta_k) / sum_j cos(beta_j)`` and d_k the distance along
    ray k from the sensor window (rays that reach the range add nothing). The default
    a, b are a least-squares fit to the real Khepera wall table
    (``benchmarks/validate_ir.py`` refits them and prints the error).
``enki``
    Enki's IRSensor: three rays 15 degrees apart scored with
    ``F(x) = m (c - x0^2) / (x^2 - 2 x0 x + c)`` (F = m below x0, 0 beyond range), the
    side rays corrected by ``F(x_c / cos 15deg)`` so a flat wall counts once; x is
    measured from a sensor ``enki_depth`` behind the body edge; divided by m. (Enki
    applies the correction to the central ray whether or not the side rays hit, which
    is not monotone at the edge of range; see :func:`enki_response`.)
``table``
    Readings sampled on a real robot at 180 bearings and 20 distances
    (Miglino, Lund & Nolfi 1995), interpolated; each object in range adds its reading.
    Reads any file in the format of the shipped ``embodied/data/khepera-ir`` tables (see
    :func:`load_table`).

Noise (DESIGN.md section 4): every reading is ``clip(g * s + o + sd * n, 0, 1)`` with a
fixed per-robot per-sensor gain g ~ 1 + N(0, gain_sd) and offset o ~ N(0, offset_sd)
drawn once at start ("no two IR sensors are identical"), and fresh Gaussian n each step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from embodied import bundles
from embodied.config import Config, ConfigError
from embodied.draws import NormalBlocks
from embodied.jit import kernel
from embodied.raycast import (
    Scene,
    cast_ir_rays,
    collect_candidates,
    dynamic_of,
    light_readings,
    static_of,
    table_ir,
)

__all__ = [
    "INPUT_GROUPS",
    "IR_MODELS",
    "STATION_COLUMNS",
    "IRTable",
    "Sensors",
    "enki_response",
    "load_table",
    "ray_model_response",
    "station_sensor",
]

#: Sensor groups a controller can read, in the order of their columns when chosen.
INPUT_GROUPS = ("ir", "light", "ground", "battery", "contact", "station")

#: Columns of the ``station`` group (see :func:`station_sensor`).
STATION_COLUMNS = ("station_near", "station_left", "station_ahead")


@dataclass(frozen=True)
class IRTable:
    """A lookup table of real IR readings.

    Attributes:
        values: (S, A, D) readings in [0, 1]; A bearings spaced 360/A degrees clockwise
            from straight ahead, D gaps ``d0 + d * step`` metres from the body edge.
        d0, step: first gap and gap spacing, metres.
    """

    values: np.ndarray
    d0: float
    step: float

    @property
    def extent(self) -> float:
        return self.d0 + (self.values.shape[2] - 1) * self.step


KHEPERA_TABLES = Path(__file__).resolve().parent / "data" / "khepera-ir"
"""The real Khepera tables shipped with the package (evorobotpy2, GPL-3.0: see the
README and LICENSE in that folder)."""


def table_files(table_file: str, table_cylinder_file: str) -> tuple[str, str]:
    """The (wall, round object) table files of ``sensors.ir``: the files named, else the
    shipped Khepera tables (wall for walls and boxes, cylinder for round objects and
    robots). A named ``table_file`` alone serves both, as before."""
    if not table_file:
        wall = str(KHEPERA_TABLES / "khepera-wall.sample")
        return wall, table_cylinder_file or str(KHEPERA_TABLES / "khepera-cylinder.sample")
    return table_file, table_cylinder_file or table_file


def ir_tables(cfg: Config) -> tuple[IRTable, IRTable]:
    """The (wall, round object) lookup tables of ``sensors.ir`` (model ``table``), read
    and checked against the robot's IR sensors.

    Raises:
        ConfigError: a table cannot be read, or does not fit the sensors or the other table.
    """
    ir = cfg.sensors.ir
    n_ir = len(cfg.robot.ir_angles)
    wall_file, cyl_file = table_files(ir.table_file, ir.table_cylinder_file)
    wall = load_table(wall_file, "sensors.ir.table_file")
    cyl = load_table(cyl_file, "sensors.ir.table_cylinder_file") if cyl_file != wall_file else wall
    for key, t in (("sensors.ir.table_file", wall), ("sensors.ir.table_cylinder_file", cyl)):
        if t.values.shape[0] != n_ir:
            raise ConfigError(
                key,
                t.values.shape[0],
                f"a table with one column per IR sensor of robot.ir_angles ({n_ir})",
            )
        if (t.d0, t.step, t.values.shape[2]) != (wall.d0, wall.step, wall.values.shape[2]):
            raise ConfigError(key, str(ir.table_cylinder_file), "the same distances as table_file")
    return wall, cyl


def station_sensor(
    pos: np.ndarray, heading_cs: np.ndarray, centres: np.ndarray, reach: float
) -> np.ndarray:
    """Distance and bearing to the nearest charging station within ``reach``.

    The landmark sensor of roborobo3's TemplateEE (``gSensoryInputs_landmarkTrackerMode =
    1``: distance and orientation to the closest landmark), for charging stations. The
    bearing is given as its sine and cosine rather than an angle, so the reading has no
    jump behind the robot. Noise-free.

    Args:
        pos: (N, 2) robot centres, m.
        heading_cs: (N, 2) cos and sin of the headings.
        centres: (K, 2) station centres, m (K may be 0).
        reach: sensor range, m.

    Returns:
        (N, 3): ``near = 1 - d / reach`` in [0, 1] (d the centre distance), and
        ``left = sin(bearing)``, ``ahead = cos(bearing)`` in [-1, 1], bearing counter-clockwise
        from the heading; all three 0 when no station lies within reach (and the bearing
        0, ahead 1, on the centre itself).
    """
    n = pos.shape[0]
    out = np.zeros((n, 3))
    if centres.shape[0] == 0 or n == 0:
        return out
    d = centres[None, :, :] - pos[:, None, :]
    dist2 = np.einsum("nkc,nkc->nk", d, d)
    k = dist2.argmin(axis=1)
    rows = np.arange(n)
    v = d[rows, k]
    dist = np.sqrt(dist2[rows, k])
    seen = dist < reach
    safe = np.where(dist > 1e-12, dist, 1.0)
    c, s = heading_cs[:, 0], heading_cs[:, 1]
    ahead = np.where(dist > 1e-12, (v[:, 0] * c + v[:, 1] * s) / safe, 1.0)
    left = np.where(dist > 1e-12, (v[:, 1] * c - v[:, 0] * s) / safe, 0.0)
    out[:, 0] = np.where(seen, 1.0 - dist / reach, 0.0)
    out[:, 1] = np.where(seen, left, 0.0)
    out[:, 2] = np.where(seen, ahead, 0.0)
    return out


def load_table(path: str | Path, key: str = "sensors.ir.table_file") -> IRTable:
    """Parse a reading table in the Evorobot sample format.

    Format: a header ``nsensors nangles ndistances initdist distinterval`` (mm), then
    for each distance index d a line ``TURN d`` followed by ``nangles`` lines of
    ``nsensors`` readings, then ``END``.

    Raises:
        ConfigError: naming ``key`` and the line at fault, if the file does not parse.
    """
    p = Path(path)
    try:
        lines = p.read_text(encoding="utf-8").split("\n")
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(key, str(path), f"a readable lookup-table file ({exc})") from None
    try:
        head = lines[0].split()
        if len(head) != 5:
            raise ValueError("header must have 5 numbers")
        s, a, d = (int(x) for x in head[:3])
        d0, step = float(head[3]) / 1000.0, float(head[4]) / 1000.0
        if min(s, a, d) < 1 or step <= 0 or d0 < 0:
            raise ValueError("header values out of range")
        values = np.zeros((s, a, d))
        i = 1
        for di in range(d):
            tag = lines[i].split()
            if len(tag) != 2 or tag[0] != "TURN" or int(tag[1]) != di:
                raise ValueError(f"line {i + 1}: expected 'TURN {di}'")
            i += 1
            for ai in range(a):
                row = [float(x) for x in lines[i].split()]
                if len(row) != s:
                    raise ValueError(f"line {i + 1}: expected {s} readings, got {len(row)}")
                values[:, ai, di] = row
                i += 1
        if lines[i].strip() != "END":
            raise ValueError(f"line {i + 1}: expected END")
    except (ValueError, IndexError) as exc:
        raise ConfigError(key, str(path), f"a table in the khepera-ir format ({exc})") from None
    if not np.all(np.isfinite(values)) or values.min() < 0 or values.max() > 1:
        raise ConfigError(key, str(path), "readings in [0, 1]")
    return IRTable(values, d0, step)


@kernel
def ray_model_response(dist, weights, a, b, max_range, out):  # pragma: no cover
    """Jakobi ray model: out[i, s] = clip(sum_k w_k max(0, a/d^2 + b), 0, 1) for d < range.

    The step computes this inside :func:`embodied.raycast.cast_ir_rays`; this is the
    reference the tests compare it with.
    """
    n, s_count, k_count = dist.shape
    for i in range(n):
        for s in range(s_count):
            v = 0.0
            for k in range(k_count):
                d = dist[i, s, k]
                if d < max_range:
                    d = max(d, 1e-4)
                    v += weights[k] * max(0.0, a / (d * d) + b)
            out[i, s] = min(1.0, v)


@kernel(inline="always")
def _enki_f(x, m, x0, c, max_x):  # pragma: no cover
    if x < x0:
        return m
    if x > max_x:
        return 0.0
    return m * (c - x0 * x0) / (x * x - 2.0 * x0 * x + c)


@kernel
def enki_response(dist, depth, m, x0, c, max_range, alpha, out):  # pragma: no cover
    """Enki three-ray model, divided by m: ``F(x_c) + sum_side max(0, F(x_s) - F(x_c a))``.

    ``x`` is a ray's distance plus the sensor's depth behind the body edge, ``a`` is
    1 / cos(15 deg); the correction uses F without its range cut-off (it estimates what a
    side ray on the same flat surface reads). Enki subtracts ``2 F(x_c a)`` from the
    central ray unconditionally, which equals this whenever both side rays meet the same
    flat surface, but drops the reading to almost nothing near the edge of range when one
    side ray already misses; per side and clipped at zero, the response stays monotone.
    """
    n, s_count, _ = dist.shape
    max_x = max_range + depth
    for i in range(n):
        for s in range(s_count):
            d = dist[i, s, 1]
            if d >= max_range:
                v = 0.0
                corr = 0.0
            else:
                v = _enki_f(d + depth, m, x0, c, max_x)
                corr = _enki_f((d + depth) * alpha, m, x0, c, math.inf)
            for k in (0, 2):
                ds = dist[i, s, k]
                if ds < max_range:
                    v += max(0.0, _enki_f(ds + depth, m, x0, c, max_x) - corr)
            out[i, s] = min(1.0, max(0.0, v / m))


@kernel
def apply_noise(raw, gain, offset, normal, sd, out):  # pragma: no cover
    """out = clip(gain * raw + offset + sd * normal, 0, 1), elementwise over (N, S)."""
    n, s_count = raw.shape
    for i in range(n):
        for s in range(s_count):
            v = gain[i, s] * raw[i, s] + offset[i, s] + sd * normal[i, s]
            out[i, s] = min(1.0, max(0.0, v))


_TABLE, _RAY, _ENKI, _NONE = 0, 1, 2, 3
#: IR response models (``sensors.ir.model``) and their codes.
IR_MODELS = {"ray": _RAY, "enki": _ENKI, "table": _TABLE, "none": _NONE}


@kernel
def sense_kernel(rb, ss, sc, ir_noise, light_noise, wall_table, enki_m):  # pragma: no cover
    """Every reading of :meth:`Sensors.sense` in one compiled call: candidates and
    bumpers, the IR model, light, then noise, into the robots' ``ir``, ``light`` and
    ``contact``. Returns the candidate counts of
    :func:`~embodied.raycast.collect_candidates`; when one is negative its list was too
    small and nothing after the candidates was computed.

    ``wall_table`` (the table model's wall table) and ``enki_m`` are None unless their
    model is used: numba prunes an ``is None`` branch on a None argument before typing
    it, so a run compiles only the IR model it uses.
    """
    pos, heading, cs = rb.pos, rb.heading, rb.cs
    static, dynamic = static_of(sc), dynamic_of(sc)
    body_r, reach = ss.body_r, ss.reach
    s_start, s_items, d_start, d_items = ss.s_start, ss.s_items, ss.d_start, ss.d_items
    ms, md = collect_candidates(
        pos,
        body_r,
        reach,
        static,
        dynamic,
        s_start,
        s_items,
        d_start,
        d_items,
        ss.gap,
        ss.contact_gap,
        rb.contact,
    )
    if ms < 0 or md < 0:
        return ms, md
    ir_raw = ss.ir_raw
    if wall_table is not None:
        table_ir(
            pos,
            heading,
            body_r,
            static,
            sc.st_group,
            dynamic,
            s_start,
            s_items,
            d_start,
            d_items,
            wall_table,
            ss.cyl_table,
            ss.table_d0,
            ss.table_step,
            ir_raw,
        )
    else:
        cast_ir_rays(
            pos,
            cs,
            body_r,
            ss.mount_cs,
            ss.ray_cs,
            reach,
            static,
            dynamic,
            s_start,
            s_items,
            d_start,
            d_items,
            ss.ir_dist,
            ss.ray_model,
            ss.ray_weights,
            ss.ray_a,
            ss.ray_b,
            ir_raw,
        )
        if enki_m is not None:
            depth, x0, c, alpha = ss.enki_depth, ss.enki_x0, ss.enki_c, ss.enki_alpha
            enki_response(ss.ir_dist, depth, enki_m, x0, c, reach, alpha, ir_raw)
    if ir_raw.shape[1]:
        apply_noise(ir_raw, ss.ir_gain, ss.ir_offset, ir_noise, ss.ir_sd, rb.ir)
    light_raw = ss.light_raw
    if light_raw.shape[1]:
        light_readings(
            pos,
            cs,
            body_r,
            ss.light_mount_cs,
            ss.lights,
            ss.light_min_d,
            (sc.occ_seg, sc.occ_circ),
            True,
            (sc.room_robots, sc.room_occ, sc.light_room),
            light_raw,
        )
        apply_noise(light_raw, ss.light_gain, ss.light_offset, light_noise, ss.light_sd, rb.light)
    return ms, md


class Sensors:
    """All sensors of all robots; :meth:`sense` fills the world's reading arrays.

    Args:
        cfg: the run configuration.
        n: number of robots.
        rng: the ``sensor_variation`` generator (fixed per-robot gains and offsets).
    """

    def __init__(self, cfg: Config, n: int, rng: np.random.Generator) -> None:
        ir = cfg.sensors.ir
        robot = cfg.robot
        self.cfg = cfg
        self.model = ir.model
        self.n_ir = 0 if ir.model == "none" else len(robot.ir_angles)
        self.n_light = len(robot.light_angles)
        self.ir_mount = np.array(robot.ir_angles[: self.n_ir], dtype=np.float64)
        self.light_mount = np.array(robot.light_angles, dtype=np.float64)
        k = 3 if ir.model == "enki" else ir.rays
        aperture = math.radians(15.0) if ir.model == "enki" else ir.aperture
        rel = np.linspace(-aperture, aperture, k) if k > 1 else np.zeros(1)
        self.ray_rel = np.tile(rel, (max(self.n_ir, 1), 1))[: self.n_ir].copy()
        self.ir_mount_cs = np.column_stack([np.cos(self.ir_mount), np.sin(self.ir_mount)])
        ray_abs = self.ir_mount[:, None] + self.ray_rel
        self.ray_cs = np.ascontiguousarray(np.stack([np.cos(ray_abs), np.sin(ray_abs)], axis=-1))
        self.light_mount_cs = np.column_stack(
            [np.cos(self.light_mount), np.sin(self.light_mount)]
        ).reshape(-1, 2)
        w = np.cos(rel)
        self.ray_weights = w / w.sum()
        self.enki_alpha = 1.0 / math.cos(aperture)
        self.wall_table: IRTable | None = None
        self.cyl_table: IRTable | None = None
        if ir.model == "table":
            self.wall_table, self.cyl_table = ir_tables(cfg)
        # the kernel takes table arguments whatever the model (empty ones without a table)
        self._model_code = IR_MODELS[ir.model]
        none = IRTable(np.zeros((0, 0, 0)), 0.0, 1.0)
        self._tables = (self.wall_table or none, self.cyl_table or none)
        self.ir_range = self.wall_table.extent + 1e-9 if self.wall_table is not None else ir.range
        self.ir_gain = 1.0 + ir.gain_sd * rng.standard_normal((n, self.n_ir))
        self.ir_offset = ir.offset_sd * rng.standard_normal((n, self.n_ir))
        lc = cfg.sensors.light
        self.light_gain = 1.0 + lc.gain_sd * rng.standard_normal((n, self.n_light))
        self.light_offset = np.zeros((n, self.n_light))
        self.lights = np.zeros((0, 3))
        k_rays = self.ray_rel.shape[1] if self.n_ir else 1
        self.ir_dist = np.full((n, self.n_ir, k_rays), self.ir_range)
        self.ir_raw = np.zeros((n, self.n_ir))
        self.light_raw = np.zeros((n, self.n_light))
        self.gap = np.full(n, np.inf)
        self._s_start = np.zeros(n + 1, dtype=np.int64)
        self._d_start = np.zeros(n + 1, dtype=np.int64)
        self._s_items = np.zeros(4 * n + 16, dtype=np.int64)
        self._d_items = np.zeros(8 * n + 16, dtype=np.int64)
        # one buffer for the step's sensor noise, drawn in one call in the order IR,
        # light, ground (the same numbers as three draws in that order)
        sizes = (
            n * self.n_ir if ir.noise_sd > 0 else 0,
            n * self.n_light if lc.noise_sd > 0 else 0,
            n if cfg.sensors.ground.noise_sd > 0 else 0,
        )
        self.noise_blocks = NormalBlocks(sum(sizes))
        a, b = sizes[0], sizes[0] + sizes[1]
        # per block row, this step's IR, light and ground noise as views of the row (one
        # shared zero array for a kind without noise)
        zeros = (np.zeros((n, self.n_ir)), np.zeros((n, self.n_light)), np.zeros(n))
        self._noise_rows = [
            (
                row[:a].reshape(n, self.n_ir) if a else zeros[0],
                row[a:b].reshape(n, self.n_light) if b > a else zeros[1],
                row[b:] if sizes[2] else zeros[2],
            )
            for row in self.noise_blocks.block
        ]
        self._ir_noise, self._light_noise, self._ground_noise = self._noise_rows[-1]
        self._pack()

    def set_lights(self, lights: np.ndarray) -> None:
        """Rows of (x, y, intensity)."""
        self.lights = np.ascontiguousarray(lights, dtype=np.float64).reshape(-1, 3)
        self._pack()

    def _pack(self) -> None:
        """The :attr:`arrays` bundle, again whenever an array is replaced."""
        cfg = self.cfg.sensors
        ir = cfg.ir
        wt, ct = self._tables
        self.arrays = bundles.make(
            bundles.SensorArrays,
            body_r=self.cfg.robot.radius,
            reach=self.ir_range,
            s_start=self._s_start,
            s_items=self._s_items,
            d_start=self._d_start,
            d_items=self._d_items,
            gap=self.gap,
            contact_gap=ir.contact_gap,
            cyl_table=ct.values,
            table_d0=wt.d0,
            table_step=wt.step,
            mount_cs=self.ir_mount_cs,
            ray_cs=self.ray_cs,
            ir_dist=self.ir_dist,
            ray_model=self._model_code == _RAY,
            ray_weights=self.ray_weights,
            ray_a=ir.ray_a,
            ray_b=ir.ray_b,
            enki_depth=ir.enki_depth,
            enki_x0=ir.enki_x0,
            enki_c=ir.enki_c,
            enki_alpha=self.enki_alpha,
            ir_raw=self.ir_raw,
            ir_gain=self.ir_gain,
            ir_offset=self.ir_offset,
            ir_sd=ir.noise_sd,
            light_mount_cs=self.light_mount_cs,
            lights=self.lights,
            light_min_d=cfg.light.min_distance,
            light_raw=self.light_raw,
            light_gain=self.light_gain,
            light_offset=self.light_offset,
            light_sd=cfg.light.noise_sd,
        )

    def sense(self, robots: bundles.Robots, sc: Scene, rng: np.random.Generator) -> None:
        """Fill the robots' IR, light and contact readings.

        Args:
            robots: the world's robot bundle (poses and heading cos/sin current; ``ir``
                (N, S) and ``light`` (N, L) noisy readings in [0, 1], ``contact`` (N,)
                bumper, written).
            sc: the world's ray-casting scene, updated to the current poses.
            rng: the ``sensor_noise`` generator.
        """
        if self.noise_blocks.block.size:
            row = self.noise_blocks.advance(rng)
            self._ir_noise, self._light_noise, self._ground_noise = self._noise_rows[row]
        ir = self.cfg.sensors.ir
        while True:
            ms, md = sense_kernel(
                robots,
                self.arrays,
                sc.arrays,
                self._ir_noise,
                self._light_noise,
                self._tables[0].values if self._model_code == _TABLE else None,
                ir.enki_m if self._model_code == _ENKI else None,
            )
            if ms >= 0 and md >= 0:
                return
            self._s_items = np.zeros(max(self._s_items.size, 2 * (-1 - ms)), dtype=np.int64)
            self._d_items = np.zeros(max(self._d_items.size, 2 * (-1 - md)), dtype=np.int64)
            self._pack()

    def ground_noise_row(self) -> np.ndarray:
        """(N,) this step's standard normals for the ground sensor, drawn by :meth:`sense`
        (zeros without ground noise); the world adds ``sensors.ground.noise_sd`` times
        them to the floor's grey level."""
        return self._ground_noise
