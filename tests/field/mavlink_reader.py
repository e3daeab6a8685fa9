"""An independent reader of a QGroundControl ``.plan``: what an ArduPilot copter does with it.

Written from the MAVLink common message set and ArduPilot's mission semantics only (no import of
``grassland.field``): commands by number, DO items run while the NAV item before them is active
(from its start, ``AP_Mission::update``), a waypoint's hold is whole seconds (uint16 ``cmd.p1``),
``NAV_DELAY`` param 1 is float seconds, the copter stops at a waypoint followed by a non-waypoint
NAV item (``ModeAuto::set_next_wp``). Seed flows while the gate output is at the open PWM.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

NAV_WAYPOINT, NAV_RTL, NAV_LAND, NAV_TAKEOFF, NAV_DELAY = 16, 20, 21, 22, 93
DO_CHANGE_SPEED, DO_SET_SERVO, DO_DIGICAM_CONTROL = 178, 183, 203
NAV_COMMANDS = {NAV_WAYPOINT, NAV_RTL, NAV_LAND, NAV_TAKEOFF, NAV_DELAY}


@dataclass
class Flight:
    """What the mission does: per waypoint (lat, lon) the seconds the gate stood open there."""

    open_s_at: list[tuple[float, float, float]] = field(default_factory=list)
    open_while_moving: int = 0  # NAV items that move the copter with the gate open
    speed_m_s: float | None = None  # the first DO_CHANGE_SPEED
    photos: int = 0
    lost_holds: int = 0  # waypoint holds in (0, 1) s: ArduPilot stores them as 0


def fly(items: list[dict[str, Any]], channel: int, open_pwm: int) -> Flight:
    out = Flight()
    gate_open = False
    where: tuple[float, float] | None = None
    k = 0
    while k < len(items):
        nav = items[k]
        cmd, p = nav["command"], nav["params"]
        assert cmd in NAV_COMMANDS, f"item {k}: DO item before any NAV item"
        # the DO items after this NAV item run as it starts
        j = k + 1
        while j < len(items) and items[j]["command"] not in NAV_COMMANDS:
            d = items[j]
            if d["command"] == DO_SET_SERVO and int(d["params"][0]) == channel:
                gate_open = int(d["params"][1]) == open_pwm
            elif d["command"] == DO_CHANGE_SPEED and out.speed_m_s is None:
                out.speed_m_s = float(d["params"][1])
            elif d["command"] == DO_DIGICAM_CONTROL and d["params"][4] == 1:
                out.photos += 1
            j += 1
        if cmd in (NAV_WAYPOINT, NAV_TAKEOFF, NAV_LAND, NAV_RTL):
            if gate_open:
                out.open_while_moving += 1
            where = (float(p[4]), float(p[5]))
            hold = float(p[0] or 0.0) if cmd == NAV_WAYPOINT else 0.0
            if 0.0 < hold < 1.0:
                out.lost_holds += 1
            hold = float(int(hold))  # uint16 seconds
            if hold and gate_open:
                out.open_s_at.append((*where, hold))
        elif cmd == NAV_DELAY:
            seconds = float(p[0])
            assert seconds > 0, "NAV_DELAY <= 0 s waits for a UTC time of day"
            if gate_open and where is not None:
                out.open_s_at.append((*where, seconds))
        k = j
    return out
