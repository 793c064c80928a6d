"""mEDEA, minimal environment-driven distributed evolution (Bredeche & Montanier, PPSN 2010).

No task fitness. Every step each alive robot broadcasts its whole genome (with its
mutation step sigma) to the robots in range. A receiver stores one copy per
(sender, sender's birth step); repeated hearings of the same genome are ignored. A store
holds ``exchange.medea.store_capacity`` genomes; beyond that, reservoir sampling keeps a
uniform sample of everything offered, so "pick one at random" stays uniform.

At the end of a robot's lifetime (``exchange.medea.lifetime`` steps since its birth) it
picks one genome from its own store (``selection``: random as in mEDEA, or first, best,
proportional or tournament on the senders' reported performance), replaces its own
genome by it, mutates it with the self-adaptive step (roborobo TemplateEE: with
probability ``sigma_mutation_prob`` sigma is multiplied by 1 + u or 1 - u, u =
``sigma_update``, kept in [sigma_min, sigma_max]; then every gene gets
``sigma * N(0, 1)`` relative to its half-range), and empties its store. With an empty
store it becomes inactive: it stops, stops sending and only listens; it revives as soon
as it has stored a genome. With batteries, a robot whose battery runs out dies the same
way (store emptied) and, when revived, gets a battery refilled to ``energy.initial``
(``exchange.medea.revive_battery``), as in roborobo.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numba as nb
import numpy as np

from embodied.exchange import Protocol
from embodied.exchange.operators import mutate_value

if TYPE_CHECKING:  # pragma: no cover
    from embodied.world import World

__all__ = ["SELECTIONS", "Medea", "store_receive"]

SELECTIONS = {"random": 0, "first": 1, "best": 2, "proportional": 3, "tournament": 4}


@nb.njit(cache=True, error_model="numpy")
def store_receive(
    pairs,
    dist,
    n_pairs,
    u_reservoir,
    genome,
    founder,
    sigma,
    birth,
    perf,
    st_genome,
    st_founder,
    st_sender,
    st_birth,
    st_sigma,
    st_perf,
    st_count,
    st_seen,
    step,
    log_i,
    log_f,
    log_start,
    accepted_only,
):  # pragma: no cover
    """Store each delivered genome unless the receiver holds that (sender, birth) already.

    Returns (stored, rows logged).
    """
    cap = st_genome.shape[1]
    n_genes = genome.shape[1]
    stored = 0
    row = log_start
    for p in range(n_pairs):
        s = pairs[p, 0]
        r = pairs[p, 1]
        dup = False
        for k in range(st_count[r]):
            if st_sender[r, k] == s and st_birth[r, k] == birth[s]:
                dup = True
                break
        slot = -1
        if not dup:
            st_seen[r] += 1
            if st_count[r] < cap:
                slot = st_count[r]
                st_count[r] += 1
            else:
                j = int(u_reservoir[p] * st_seen[r])
                if j < cap:
                    slot = j
            if slot >= 0:
                for g in range(n_genes):
                    st_genome[r, slot, g] = genome[s, g]
                    st_founder[r, slot, g] = founder[s, g]
                st_sender[r, slot] = s
                st_birth[r, slot] = birth[s]
                st_sigma[r, slot] = sigma[s]
                st_perf[r, slot] = perf[s]
                stored += 1
        if slot >= 0 or not accepted_only:
            log_i[row, 0] = step
            log_i[row, 1] = s
            log_i[row, 2] = r
            log_i[row, 3] = -1
            log_i[row, 4] = 1 if slot >= 0 else 0
            log_f[row, 0] = np.nan
            log_f[row, 1] = np.nan
            log_f[row, 2] = np.nan
            log_f[row, 3] = perf[s]
            log_f[row, 4] = perf[r]
            log_f[row, 5] = dist[p]
            row += 1
    return stored, row - log_start


@nb.njit(cache=True, error_model="numpy")
def _pick(r, st_perf, count, mode, t_size, u_sel, u_tour, q):  # pragma: no cover
    if mode == 0:
        return min(int(u_sel[q] * count), count - 1)
    if mode == 1:
        return 0
    if mode == 2:
        best = st_perf[r, 0]
        for k in range(1, count):
            best = max(best, st_perf[r, k])
        ties = 0
        for k in range(count):
            if st_perf[r, k] == best:
                ties += 1
        pick = min(int(u_sel[q] * ties), ties - 1)
        for k in range(count):
            if st_perf[r, k] == best:
                if pick == 0:
                    return k
                pick -= 1
        return 0
    if mode == 3:
        total = 0.0
        for k in range(count):
            total += max(0.0, st_perf[r, k])
        if total <= 0.0:
            return min(int(u_sel[q] * count), count - 1)
        target = u_sel[q] * total
        acc = 0.0
        for k in range(count):
            acc += max(0.0, st_perf[r, k])
            if acc >= target:
                return k
        return count - 1
    best_k = -1
    for t in range(t_size):
        k = min(int(u_tour[q * t_size + t] * count), count - 1)
        if best_k < 0 or st_perf[r, k] > st_perf[r, best_k]:
            best_k = k
    return best_k


@nb.njit(cache=True, error_model="numpy")
def replace_genomes(
    robots,
    mode,
    t_size,
    u_sel,
    u_tour,
    u_sig,
    normals,
    st_genome,
    st_founder,
    st_sender,
    st_sigma,
    st_perf,
    st_count,
    st_seen,
    genome,
    sigma,
    lower,
    upper,
    reflect,
    sig_prob,
    sig_update,
    sig_min,
    sig_max,
    source,
    time,
    founder,
    birth,
    age,
    step,
):  # pragma: no cover
    """Each robot in ``robots`` adopts a genome from its own store, mutated."""
    n_genes = genome.shape[1]
    for q in range(robots.shape[0]):
        r = robots[q]
        k = _pick(r, st_perf, st_count[r], mode, t_size, u_sel, u_tour, q)
        s_new = st_sigma[r, k]
        if u_sig[2 * q] < sig_prob:
            if u_sig[2 * q + 1] < 0.5:
                s_new = min(sig_max, s_new * (1.0 + sig_update))
            else:
                s_new = max(sig_min, s_new * (1.0 - sig_update))
        sigma[r] = s_new
        sender = st_sender[r, k]
        for g in range(n_genes):
            genome[r, g] = mutate_value(
                st_genome[r, k, g], normals[q * n_genes + g], s_new, lower[g], upper[g], reflect
            )
            founder[r, g] = st_founder[r, k, g]
            source[r, g] = sender
            time[r, g] = step
        birth[r] = step
        age[r] = 0
        st_count[r] = 0
        st_seen[r] = 0


class Medea(Protocol):
    """mEDEA; see the module docstring."""

    name = "medea"

    def __init__(self, world: World) -> None:
        super().__init__(world)
        m = self.cfg.medea
        n, g = world.genome.shape
        k = m.store_capacity
        self.mode = SELECTIONS[m.selection]
        self.st_genome = np.zeros((n, k, g))
        self.st_founder = np.zeros((n, k, g), dtype=np.int32)
        self.st_sender = np.zeros((n, k), dtype=np.int64)
        self.st_birth = np.zeros((n, k), dtype=np.int64)
        self.st_sigma = np.zeros((n, k))
        self.st_perf = np.zeros((n, k))
        self.st_count = np.zeros(n, dtype=np.int64)
        self.st_seen = np.zeros(n, dtype=np.int64)
        self.robot_sigma = np.full(n, m.sigma_init)
        self.birth = np.zeros(n, dtype=np.int64)
        if m.stagger:
            self.age = world.streams["exchange"].integers(0, m.lifetime, size=n).astype(np.int64)
        else:
            self.age = np.zeros(n, dtype=np.int64)

    def listening(self, world: World) -> np.ndarray:
        base = super().listening(world)
        return base | ~world.active

    def step(self, world: World) -> None:
        m = self.cfg.medea
        rng = world.streams["exchange"]
        alive = world.alive
        np.copyto(world.sent, alive)
        senders = np.flatnonzero(alive)
        h = self.channel.deliver(senders, self.listening(world), world.pos, world.heading, rng)
        stored = 0
        if h:
            u = rng.random(h)
            log = world.receptions
            log.reserve(h)
            stored, rows = store_receive(
                self.channel.pairs,
                self.channel.dist,
                h,
                u,
                world.genome,
                world.gene_founder,
                self.robot_sigma,
                self.birth,
                world.performance,
                self.st_genome,
                self.st_founder,
                self.st_sender,
                self.st_birth,
                self.st_sigma,
                self.st_perf,
                self.st_count,
                self.st_seen,
                world.step_index,
                log.ints,
                log.floats,
                log.n,
                world.cfg.record.receptions == "accepted",
            )
            log.n += rows
        world.count_step(senders.size, h, stored)

        active = world.active
        dead = active & ~world.enabled if world.cfg.energy.enabled else None
        if dead is not None and dead.any():
            active[dead] = False
            self.st_count[dead] = 0
            self.st_seen[dead] = 0
        self.age[active] += 1
        due = active & (self.age >= m.lifetime)
        has = self.st_count > 0
        revive = ~active & has
        adopt = np.flatnonzero((due & has) | revive)
        lost = due & ~has
        if lost.any():
            active[lost] = False
            self.age[lost] = 0
        if adopt.size:
            r = adopt.size
            n_genes = world.genome.shape[1]
            mrng = world.streams["mutation"]
            u_sel = rng.random(r)
            u_tour = rng.random(r * m.tournament_size) if self.mode == 4 else u_sel
            u_sig = mrng.random(2 * r)
            normals = mrng.standard_normal(r * n_genes)
            replace_genomes(
                adopt,
                self.mode,
                m.tournament_size,
                u_sel,
                u_tour,
                u_sig,
                normals,
                self.st_genome,
                self.st_founder,
                self.st_sender,
                self.st_sigma,
                self.st_perf,
                self.st_count,
                self.st_seen,
                world.genome,
                self.robot_sigma,
                world.lower,
                world.upper,
                self.reflect,
                m.sigma_mutation_prob,
                m.sigma_update,
                m.sigma_min,
                m.sigma_max,
                world.gene_source,
                world.gene_time,
                world.gene_founder,
                self.birth,
                self.age,
                world.step_index,
            )
            revived = adopt[~active[adopt]]
            active[adopt] = True
            if revived.size and world.cfg.energy.enabled and m.revive_battery:
                world.refill(revived)
            mask = np.zeros(world.n, dtype=bool)
            mask[adopt] = True
            world.reset_robots(mask)

    def state_dict(self) -> dict[str, Any]:
        return {k: getattr(self, k).copy() for k in self._STATE}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        for k in self._STATE:
            getattr(self, k)[...] = state[k]

    _STATE = (
        "st_genome",
        "st_founder",
        "st_sender",
        "st_birth",
        "st_sigma",
        "st_perf",
        "st_count",
        "st_seen",
        "robot_sigma",
        "birth",
        "age",
    )
