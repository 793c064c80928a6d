"""Named bundles of a world's arrays, for the compiled kernels of the step.

A kernel of the step takes a handful of bundles instead of dozens of arrays: ``robots``
(the world's per-robot state), ``bodies`` (pymunk's batch rows and the overlap
projection's scratch), ``scene`` (static geometry, the dynamic grid and neighbour
lists), ``floor`` (floor zones, stations and battery parameters), ``sensors`` (sensor
mounts, per-robot gains, scratch) and ``channel`` (the IR channel's buffers and
settings), and the protocols' own buffers and stores (PGTA, mEDEA, odNEAT). Each bundle is a
numba structref: it holds references to the same numpy arrays the Python objects hold,
so a kernel writing ``robots.pos`` writes ``world.pos``.

Why structrefs: numba checks the type of every argument of every call; a structref
carries its type, so a call with one costs about what a call with one array does,
while a tuple or NamedTuple of arrays is typed element by element (the measurement is
in docs/performance.md, "Passing state to kernels"). A bundle is built once and again
only when its owner replaces an array (a buffer that grew): :func:`make` takes the
fields by name, so a field left out or misspelt is an error at build time.

Inside a kernel, read a field once into a local before a loop (``pos = robots.pos``):
a field is a load through the structref's pointer, which the compiler does not always
hoist out of a loop that writes to arrays.
"""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

import numba as nb
from numba.core import types
from numba.experimental import structref

from embodied.jit import kernel

__all__ = ["FIELDS", "make"]


class _Bundle(types.StructRef):
    def preprocess_fields(self, fields: Any) -> tuple:
        return tuple((name, types.unliteral(t)) for name, t in fields)


@structref.register
class RobotsType(_Bundle):
    pass


@structref.register
class BodiesType(_Bundle):
    pass


@structref.register
class SceneType(_Bundle):
    pass


@structref.register
class FloorType(_Bundle):
    pass


@structref.register
class SensorsType(_Bundle):
    pass


@structref.register
class ChannelType(_Bundle):
    pass


@structref.register
class PGTAType(_Bundle):
    pass


@structref.register
class MedeaType(_Bundle):
    pass


@structref.register
class OdneatType(_Bundle):
    pass


class Robots(structref.StructRefProxy):
    """Per-robot state of a world (see :mod:`embodied.world` for shapes and units)."""


class Bodies(structref.StructRefProxy):
    """pymunk batch rows and the overlap projection's parameters and scratch."""


class SceneArrays(structref.StructRefProxy):
    """A :class:`~embodied.raycast.Scene`'s arrays."""


class FloorArrays(structref.StructRefProxy):
    """Floor zones, charging stations and battery parameters."""


class SensorArrays(structref.StructRefProxy):
    """Sensor geometry, per-robot gains and offsets, scratch."""


class ChannelArrays(structref.StructRefProxy):
    """The IR channel's settings and pair buffers."""


class PGTAArrays(structref.StructRefProxy):
    """PGTA's settings and per-step buffers."""


class MedeaArrays(structref.StructRefProxy):
    """mEDEA's genome stores, per-robot clocks and mutation settings."""


class OdneatArrays(structref.StructRefProxy):
    """odNEAT's virtual energies, internal populations, tabu lists and rule settings."""


#: Field names of each bundle, in the order its builder takes them.
FIELDS: dict[type, tuple[str, ...]] = {
    Robots: (
        "pos", "heading", "cs", "vel", "angvel", "commands", "wheels", "v", "w",
        "odometry", "battery", "battery_level", "enabled", "active", "alive", "sent",
        "performance", "genome", "lower", "upper", "gene_source", "gene_time",
        "gene_founder", "inputs", "ir", "light", "contact", "ground", "speed", "grey",
        "powered", "station", "charging_slot",
    ),
    Bodies: (
        "cols", "robot_rows", "object_rows", "pos_rows", "ctl_vel", "control_rows",
        "obj_pos", "obj_angle", "inv_mass", "slop", "iterations", "touched", "work", "gap",
        "far",
    ),
    SceneArrays: (
        "n_boundary", "st_seg", "st_circ", "st_meta", "st_start", "st_items", "st_group",
        "occ_seg", "occ_circ", "dyn_circ", "dyn_seg_start", "dyn_seg", "dyn_meta",
        "dyn_start", "dyn_items", "max_dyn_radius", "nbr_start", "nbr", "nbr_counts",
        "nbr_pairs", "cell_scratch", "reach", "box_objects", "box_local", "room",
        "room_robots", "room_occ", "light_room",
    ),
    FloorArrays: (
        "shape", "par", "poly_start", "poly", "zone_grey", "kind", "station_of_zone",
        "base_grey", "station_capacity", "station_rate", "station_load", "station_reserve",
        "station_full", "station_regrow", "station_dark", "energy_on", "dt",
        "capacity", "idle_drain", "motor_drain", "message_drain", "powered_rate",
        "revive_level", "room_zones",
    ),
    SensorArrays: (
        "body_r", "reach", "s_start", "s_items", "d_start", "d_items", "gap", "contact_gap",
        "cyl_table", "table_d0", "table_step", "mount_cs", "ray_cs", "ir_dist",
        "ray_model", "ray_weights", "ray_a", "ray_b", "enki_depth", "enki_x0", "enki_c",
        "enki_alpha", "ir_raw", "ir_gain", "ir_offset", "ir_sd", "light_mount_cs",
        "lights", "light_min_d", "light_raw", "light_gain", "light_offset", "light_sd",
    ),
    ChannelArrays: (
        "own_grid", "meta", "start", "items", "scratch", "radius", "use_los",
        "robots_block", "cone", "loss", "cap", "near_pairs", "near_dist", "los", "keep",
        "pairs", "dist", "counts",
    ),
    PGTAArrays: (
        "rate", "k_send", "send_floor", "k_accept", "sigma", "reflect", "whole",
        "accepted_only", "u", "senders", "locus_of", "value_of", "founder_of", "slot_of",
    ),
    MedeaArrays: (
        "st_genome", "st_founder", "st_sender", "st_birth", "st_sigma", "st_perf",
        "st_count", "st_seen", "robot_sigma", "birth", "age", "mode", "t_size", "reflect",
        "sig_prob", "sig_update", "sig_min", "sig_max", "accepted_only", "latest",
        "include_self", "payload", "st_payload", "self_perf",
    ),
    OdneatArrays: (
        "energy", "genome_id", "birth", "active_slot", "pop_genome", "pop_fit", "pop_n",
        "pop_id", "pop_species", "pop_founder", "pop_sender", "tabu_genome", "tabu_timer",
        "replacements", "key", "rx_par", "rep_par",
    ),
}  # fmt: skip

for _proxy, _type in (
    (Robots, RobotsType),
    (Bodies, BodiesType),
    (SceneArrays, SceneType),
    (FloorArrays, FloorType),
    (SensorArrays, SensorsType),
    (ChannelArrays, ChannelType),
    (PGTAArrays, PGTAType),
    (MedeaArrays, MedeaType),
    (OdneatArrays, OdneatType),
):
    structref.define_proxy(_proxy, _type, list(FIELDS[_proxy]))


# One builder per bundle, compiled once per machine (numba caches them); structref's own
# constructor is not cached and would compile again in every process.
@kernel(error_model="python")
def _robots(t):  # pragma: no cover
    return Robots(*t)


@kernel(error_model="python")
def _bodies(t):  # pragma: no cover
    return Bodies(*t)


@kernel(error_model="python")
def _scene(t):  # pragma: no cover
    return SceneArrays(*t)


@kernel(error_model="python")
def _floor(t):  # pragma: no cover
    return FloorArrays(*t)


@kernel(error_model="python")
def _sensors(t):  # pragma: no cover
    return SensorArrays(*t)


@kernel(error_model="python")
def _channel(t):  # pragma: no cover
    return ChannelArrays(*t)


@kernel(error_model="python")
def _pgta(t):  # pragma: no cover
    return PGTAArrays(*t)


@kernel(error_model="python")
def _medea(t):  # pragma: no cover
    return MedeaArrays(*t)


@kernel(error_model="python")
def _odneat(t):  # pragma: no cover
    return OdneatArrays(*t)


_BUILDERS = {
    Robots: _robots,
    Bodies: _bodies,
    SceneArrays: _scene,
    FloorArrays: _floor,
    SensorArrays: _sensors,
    ChannelArrays: _channel,
    PGTAArrays: _pgta,
    MedeaArrays: _medea,
    OdneatArrays: _odneat,
}


def make(kind: type, /, **fields: Any) -> Any:
    """A bundle of ``kind`` (``Robots``, ``Bodies``, ...) from its fields by name.

    Raises:
        TypeError: a field is missing or unknown.
    """
    names = FIELDS[kind]
    if set(fields) != set(names):
        missing = sorted(set(names) - set(fields))
        extra = sorted(set(fields) - set(names))
        raise TypeError(f"{kind.__name__} bundle: missing {missing}, unknown {extra}")
    if nb.config.DISABLE_JIT:  # pragma: no cover (debugging: the kernels run as Python)
        return SimpleNamespace(**fields)
    return _BUILDERS[kind](tuple(fields[k] for k in names))
