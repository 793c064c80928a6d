"""Probabilistic gene transfer (PGTA; Watson, Ficici & Pollack, RAS 39(1), 2002).

Every step each alive robot i broadcasts, with probability ``rate * f(e_i)``, one
uniformly chosen locus of its genome and the value there. Each robot r that hears the
message accepts it with probability ``1 - g(e_r)`` and overwrites that locus with the
received value plus Gaussian mutation, kept inside the gene's bounds. With
``exchange.transfer = "genome"`` the whole genome is sent and, when accepted, replaces
the receiver's (each gene mutated).

The mappings are ``f(e) = e^k_send`` and ``1 - g(e) = (1 - e)^k_accept``; both exponents
are 1 by default, PGTA's identity mappings, and an exponent of 0 makes that side ignore
performance (send at ``rate`` / always accept), the random-selection control.
``exchange.send_floor`` (default 0, as in PGTA) sends at least ``rate * floor``: with a
sparse reward every robot's energy can reach 0, and then nobody sends and evolution
stops for good (docs/results.md shows it happen); a small floor keeps genes moving.

All values a step sends are read before any of that step's receptions is applied, so
the order robots are processed in does not matter. Several accepted messages to the same
receiver are applied in the order they arrived (sender index order).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numba as nb
import numpy as np

from embodied.draws import Draws, bitgen_handle, fill_uniform, handle_generator
from embodied.exchange import Protocol
from embodied.exchange.channel import deliver_compiled
from embodied.exchange.operators import mutate_value

if TYPE_CHECKING:  # pragma: no cover
    from embodied.world import World

__all__ = ["PGTA", "choose_senders", "pgta_step", "receive_genes"]


@nb.njit(cache=True, error_model="numpy")
def choose_senders(
    alive,
    perf,
    rate,
    k_send,
    floor,
    u_send,
    u_locus,
    n_genes,
    genome,
    founder,
    senders,
    locus_of,
    value_of,
    founder_of,
    sent,
):  # pragma: no cover
    """Robots that broadcast this step, the locus each sends and its value.

    Returns the number of senders; they are ``senders[:n]``.
    """
    n = alive.shape[0]
    m = 0
    for i in range(n):
        sent[i] = 0
        if not alive[i]:
            continue
        x = perf[i]
        p = rate * max(x if k_send == 1.0 else x**k_send, floor)
        if u_send[i] < p:
            senders[m] = i
            m += 1
            sent[i] = 1
            loc = min(int(u_locus[i] * n_genes), n_genes - 1)
            locus_of[i] = loc
            value_of[i] = genome[i, loc]
            founder_of[i] = founder[i, loc]
    return m


@nb.njit(cache=True, error_model="numpy")
def receive_genes(
    pairs,
    dist,
    n_pairs,
    perf,
    k_accept,
    u_accept,
    normals,
    sigma,
    lower,
    upper,
    reflect,
    genome,
    locus_of,
    value_of,
    founder_of,
    whole,
    snap,
    snap_founder,
    slot_of,
    source,
    time,
    founder,
    step,
    log_i,
    log_f,
    log_start,
    log_accepted_only,
):  # pragma: no cover
    """Apply every delivered message; returns (accepted, rows logged)."""
    n_genes = genome.shape[1]
    acc_count = 0
    row = log_start
    for p in range(n_pairs):
        s = pairs[p, 0]
        r = pairs[p, 1]
        e_r = perf[r]
        q = 1.0 - e_r
        accept = u_accept[p] < (q if k_accept == 1.0 else q**k_accept)
        if whole:
            before = np.nan
            after = np.nan
            sent_v = np.nan
            loc = -1
            if accept:
                q = slot_of[s]
                for g in range(n_genes):
                    genome[r, g] = mutate_value(
                        snap[q, g], normals[p * n_genes + g], sigma, lower[g], upper[g], reflect
                    )
                    source[r, g] = s
                    time[r, g] = step
                    founder[r, g] = snap_founder[q, g]
        else:
            loc = locus_of[s]
            sent_v = value_of[s]
            before = genome[r, loc]
            after = before
            if accept:
                after = mutate_value(sent_v, normals[p], sigma, lower[loc], upper[loc], reflect)
                genome[r, loc] = after
                source[r, loc] = s
                time[r, loc] = step
                founder[r, loc] = founder_of[s]
        if accept:
            acc_count += 1
        if accept or not log_accepted_only:
            log_i[row, 0] = step
            log_i[row, 1] = s
            log_i[row, 2] = r
            log_i[row, 3] = loc
            log_i[row, 4] = 1 if accept else 0
            log_f[row, 0] = sent_v
            log_f[row, 1] = before
            log_f[row, 2] = after
            log_f[row, 3] = perf[s]
            log_f[row, 4] = e_r
            log_f[row, 5] = dist[p]
            row += 1
    return acc_count, row - log_start


@nb.njit(cache=True, error_model="numpy")
def pgta_step(
    stage,
    ns,
    h,
    ex,
    mut,
    alive,
    perf,
    rate,
    k_send,
    floor,
    u,
    genome,
    founder,
    senders,
    locus_of,
    value_of,
    founder_of,
    sent,
    k_accept,
    sigma,
    lower,
    upper,
    reflect,
    whole,
    slot_of,
    source,
    time,
    step,
    log_i,
    log_f,
    log_start,
    log_accepted_only,
    own_grid,
    pos,
    xy,
    meta,
    start,
    items,
    scratch,
    radius,
    n_robots,
    near_pairs,
    near_dist,
    use_los,
    occluders,
    robots_block,
    dynamic,
    los,
    listening,
    heading,
    cone,
    loss,
    keep,
    pairs,
    dist,
    counts,
    cap,
):  # pragma: no cover
    """One PGTA step as one compiled call: senders, delivery, receptions.

    The stages and draws of :meth:`PGTA.step_staged` (the reference, and the route
    without compiled code), in the same order from the same generators (``ex`` and
    ``mut`` are :func:`~embodied.draws.bitgen_handle` of the exchange and mutation
    streams), so both give the same run. At 100 robots the staged route's Python and
    six calls were about a quarter of the exchange's cost.

    A call can stop early for more room and be called again from where it stopped:
    ``stage`` 0 starts the step, 1 redoes the delivery (senders ``ns`` kept), 2 does the
    receptions of ``h`` kept deliveries. Returns (status, ns, h, accepted, rows logged):
    status 0 is done, 1 means the pair buffers need ``-1 - h`` pairs, 2 means the
    reception log needs ``h`` more rows; nothing is drawn after the point it stops.
    """
    n_genes = genome.shape[1]
    if stage == 0:
        rng = handle_generator(ex)
        for i in range(u.shape[0]):
            u[i] = rng.random()
        n = alive.shape[0]
        ns = choose_senders(
            alive,
            perf,
            rate,
            k_send,
            floor,
            u[:n],
            u[n:],
            n_genes,
            genome,
            founder,
            senders,
            locus_of,
            value_of,
            founder_of,
            sent,
        )
    if stage <= 1:
        if ns == 0:
            return 0, ns, 0, 0, 0
        h = deliver_compiled(
            ex,
            senders[:ns],
            own_grid,
            pos,
            xy,
            meta,
            start,
            items,
            scratch,
            radius,
            n_robots,
            near_pairs,
            near_dist,
            use_los,
            occluders,
            robots_block,
            dynamic,
            los,
            listening,
            heading,
            cone,
            loss,
            keep,
            pairs,
            dist,
            counts,
            cap,
        )
        if h < 0:
            return 1, ns, h, 0, 0
    if h == 0:
        return 0, ns, 0, 0, 0
    if log_start + h > log_i.shape[0]:
        return 2, ns, h, 0, 0
    rng = handle_generator(ex)
    u_accept = np.empty(h)
    for p in range(h):
        u_accept[p] = rng.random()
    normals = np.empty(h * n_genes if whole else h)
    rng = handle_generator(mut)
    for p in range(normals.shape[0]):
        normals[p] = rng.standard_normal()
    if whole:
        snap = np.empty((ns, n_genes))
        snap_founder = np.empty((ns, n_genes), dtype=np.int64)
        for q in range(ns):
            s = senders[q]
            slot_of[s] = q
            snap[q] = genome[s]
            snap_founder[q] = founder[s]
    else:
        snap = np.empty((1, 1))
        snap_founder = np.empty((1, 1), dtype=np.int64)
    accepted, rows = receive_genes(
        pairs,
        dist,
        h,
        perf,
        k_accept,
        u_accept,
        normals,
        sigma,
        lower,
        upper,
        reflect,
        genome,
        locus_of,
        value_of,
        founder_of,
        whole,
        snap,
        snap_founder,
        slot_of,
        source,
        time,
        founder,
        step,
        log_i,
        log_f,
        log_start,
        log_accepted_only,
    )
    return 0, ns, h, accepted, rows


class PGTA(Protocol):
    """Watson, Ficici & Pollack's probabilistic gene transfer; see the module docstring."""

    name = "pgta"

    def __init__(self, world: World) -> None:
        super().__init__(world)
        n = world.n
        # one draw fills both rows (the same numbers as two draws in this order)
        self._u = np.zeros(2 * n)
        self._u_send = self._u[:n]
        self._u_locus = self._u[n:]
        self._senders = np.zeros(n, dtype=np.int64)
        self._locus_of = np.zeros(n, dtype=np.int64)
        self._value_of = np.zeros(n)
        self._founder_of = np.zeros(n, dtype=np.int64)
        self._slot_of = np.zeros(n, dtype=np.int64)
        self._empty2 = np.zeros((1, 1))
        self._empty2i = np.zeros((1, 1), dtype=np.int64)
        self._u_accept = Draws()
        self._normals = Draws()

    def step(self, world: World) -> None:
        """One exchange step in one compiled call (:func:`pgta_step`)."""
        if nb.config.DISABLE_JIT:  # pragma: no cover (the draws need compiled code)
            self.step_staged(world)
            return
        cfg = self.cfg
        if world.genome.shape[1] == 0:
            world.sent[:] = 0
            world.count_step(0, 0, 0)
            return
        streams, ch, log = world.streams, self.channel, world.receptions
        ex = bitgen_handle(streams["exchange"])
        mut = bitgen_handle(streams["mutation"])
        chan = ch.compiled_args(self.listening(world), world.pos, world.heading)
        stage = ns = h = 0
        while True:
            status, ns, h, accepted, rows = pgta_step(
                stage,
                ns,
                h,
                ex,
                mut,
                world.alive,
                world.performance,
                cfg.rate,
                cfg.send_exponent,
                cfg.send_floor,
                self._u,
                world.genome,
                world.gene_founder,
                self._senders,
                self._locus_of,
                self._value_of,
                self._founder_of,
                world.sent,
                cfg.accept_exponent,
                self.sigma,
                world.lower,
                world.upper,
                self.reflect,
                cfg.transfer == "genome",
                self._slot_of,
                world.gene_source,
                world.gene_time,
                world.step_index,
                log.ints,
                log.floats,
                log.n,
                world.cfg.record.receptions == "accepted",
                *chan,
            )
            if status == 0:
                break
            if status == 1:
                ch.grow(-1 - h)
                chan = ch.compiled_args(self.listening(world), world.pos, world.heading)
                stage = 1
            else:
                log.reserve(h)
                stage = 2
        log.n += rows
        world.count_step(ns, h, accepted)

    def step_staged(self, world: World) -> None:
        """:meth:`step` stage by stage, each a compiled call with Python between (the
        reference the tests compare :func:`pgta_step` with, and the route used under
        ``NUMBA_DISABLE_JIT``)."""
        cfg = self.cfg
        n_genes = world.genome.shape[1]
        rng = world.streams["exchange"]
        if n_genes == 0:
            world.sent[:] = 0
            world.count_step(0, 0, 0)
            return
        fill_uniform(rng, self._u)
        ns = choose_senders(
            world.alive,
            world.performance,
            cfg.rate,
            cfg.send_exponent,
            cfg.send_floor,
            self._u_send,
            self._u_locus,
            n_genes,
            world.genome,
            world.gene_founder,
            self._senders,
            self._locus_of,
            self._value_of,
            self._founder_of,
            world.sent,
        )
        senders = self._senders[:ns]
        h = self.channel.deliver(senders, self.listening(world), world.pos, world.heading, rng)
        accepted = 0
        if h:
            whole = cfg.transfer == "genome"
            u_accept = self._u_accept.uniform(rng, h)
            normals = self._normals.normal(world.streams["mutation"], h * n_genes if whole else h)
            if whole:
                self._slot_of[senders] = np.arange(ns)
                snap = world.genome[senders]
                snap_founder = world.gene_founder[senders]
            else:
                snap, snap_founder = self._empty2, self._empty2i
            log = world.receptions
            log.reserve(h)
            accepted, rows = receive_genes(
                self.channel.pairs,
                self.channel.dist,
                h,
                world.performance,
                cfg.accept_exponent,
                u_accept,
                normals,
                self.sigma,
                world.lower,
                world.upper,
                self.reflect,
                world.genome,
                self._locus_of,
                self._value_of,
                self._founder_of,
                whole,
                snap,
                snap_founder,
                self._slot_of,
                world.gene_source,
                world.gene_time,
                world.gene_founder,
                world.step_index,
                log.ints,
                log.floats,
                log.n,
                world.cfg.record.receptions == "accepted",
            )
            log.n += rows
        world.count_step(ns, h, accepted)
