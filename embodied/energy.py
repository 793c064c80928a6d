"""Batteries, powered floor and charging stations (DESIGN.md section 5).

Per robot and per step of length dt:

* an alive robot drains ``(idle_drain + motor_drain * effort) * dt + message_drain * sent``,
  effort being the mean absolute wheel command in [0, 1];
* on powered floor it gains ``powered_rate * dt`` (Watson et al. 2002: robots on it never
  run down);
* in a charging station it gains the station's ``rate * dt`` if it holds one of the
  station's ``capacity`` slots. A robot keeps its slot while it stays inside; free slots go
  to newcomers in index order starting at a random robot each step, so no robot is
  favoured.
* a station with a finite reserve gives only what it holds, and loses what the batteries
  take up; once empty it is dark for its ``regrow`` seconds and gives nothing, then is
  full again (:class:`~embodied.arena.ChargingStation`). Robots are served from the
  step's random start robot on, so a station that runs empty mid-step favours no index.
* the charge stays in [0, capacity]; at 0 the robot is disabled (no motion, no sending)
  until it is charged back to ``revive_level * capacity``.
"""

from __future__ import annotations

from embodied.jit import kernel

__all__ = ["energy_step"]


@kernel
def energy_step(rb, fl, start):  # pragma: no cover
    """Advance every battery by one step; see the module docstring.

    Args:
        rb: the world's robot bundle (:mod:`embodied.bundles`). Read: ``active``,
            ``commands`` (effort is their mean absolute value), ``sent`` (messages since
            the last energy step), ``powered``, ``station`` (-1 for none). Updated in
            place: ``battery``, ``enabled`` (False while the battery is empty),
            ``charging_slot`` (station whose slot the robot holds, -1 for none) and
            ``alive`` (robots that moved and could send this step; on return
            ``enabled & active``).
        fl: the floor bundle: station capacities, rates, full reserves and regrow
            times, the battery parameters; updated in place: ``station_load`` (K,),
            robots charging at each station after this step, ``station_reserve`` (K,),
            charge each station still holds, and ``station_dark`` (K,), seconds until an
            emptied station is full again.
        start: robot index where this step's slot assignment begins.
    """
    battery, enabled, alive, active = rb.battery, rb.enabled, rb.alive, rb.active
    commands, sent, powered, station = rb.commands, rb.sent, rb.powered, rb.station
    slot, charging_out = rb.charging_slot, fl.station_load
    station_capacity, station_rate = fl.station_capacity, fl.station_rate
    dt, capacity, revive_level = fl.dt, fl.capacity, fl.revive_level
    idle_drain, motor_drain, message_drain = fl.idle_drain, fl.motor_drain, fl.message_drain
    powered_rate = fl.powered_rate
    reserve, full, regrow, dark = (
        fl.station_reserve,
        fl.station_full,
        fl.station_regrow,
        fl.station_dark,
    )
    n = battery.shape[0]
    k = station_capacity.shape[0]
    for s in range(k):
        charging_out[s] = 0
    for i in range(n):
        if slot[i] >= 0 and station[i] != slot[i]:
            slot[i] = -1
        if slot[i] >= 0:
            charging_out[slot[i]] += 1
    for j in range(n):
        i = (start + j) % n
        s = station[i]
        if s >= 0 and slot[i] < 0 and charging_out[s] < station_capacity[s]:
            slot[i] = s
            charging_out[s] += 1
    revive = revive_level * capacity
    for j in range(n):
        i = (start + j) % n
        b = battery[i]
        if alive[i]:
            effort = 0.5 * (abs(commands[i, 0]) + abs(commands[i, 1]))
            b -= (idle_drain + motor_drain * effort) * dt
        b -= message_drain * sent[i]
        if powered[i]:
            b += powered_rate * dt
        s = slot[i]
        if s >= 0 and reserve[s] > 0.0:
            give = min(station_rate[s] * dt, reserve[s])
            if b + give > capacity:
                give = max(0.0, capacity - b)
                b = capacity
            else:
                b += give
            reserve[s] = max(0.0, reserve[s] - give)
        if b == b:  # keep NaN visible to the numerical guard
            b = min(capacity, max(0.0, b))
        battery[i] = b
        if enabled[i] and b <= 0.0:
            enabled[i] = False
        elif not enabled[i] and b >= revive:
            enabled[i] = True
        alive[i] = enabled[i] and active[i]
    for s in range(k):
        if dark[s] > 0.0:
            dark[s] -= dt
            if dark[s] <= 0.0:
                dark[s] = 0.0
                reserve[s] = full[s]
        elif reserve[s] <= 0.0:
            if regrow[s] > 0.0:
                dark[s] = regrow[s]
            else:
                reserve[s] = full[s]
