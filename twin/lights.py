"""The twin's light controller: the LightController protocol on simulated time.

Each switch takes effect at the simulation clock's current time and ramps linearly over the
rig's ``settle_s`` (an IR LED array behind a driver is not instant), so a frame exposed
right after a switch sees a partly lit scene, exactly the case a capture must wait out.
The controller enforces the paper's rule: ceiling lights and under lights are never on
together. A scenario's scripted light events drive it until the first manual command.
"""

from __future__ import annotations

from dataclasses import dataclass

from pwb.types import LightState


@dataclass
class _Channel:
    """One switchable light: last switch time, target and the level it started from."""

    t_switch: float = -1e9
    target: float = 0.0
    level_before: float = 0.0

    def level(self, t: float, settle: float) -> float:
        if t < self.t_switch:
            return self.level_before
        a = 1.0 if settle <= 0 else min(1.0, (t - self.t_switch) / settle)
        return self.level_before + (self.target - self.level_before) * a

    def force(self, on: bool) -> None:
        """Already settled in this state (a scenario's initial lights)."""
        self.t_switch, self.target = -1e9, 1.0 if on else 0.0
        self.level_before = self.target

    def switch(self, t: float, on: bool, settle: float) -> None:
        target = 1.0 if on else 0.0
        if target == self.target:
            return
        self.level_before = self.level(t, settle)
        self.t_switch, self.target = t, target


class SimClock:
    """Simulation time in seconds, advanced by the cameras as they expose frames."""

    def __init__(self) -> None:
        self.now = 0.0

    def advance_to(self, t: float) -> None:
        self.now = max(self.now, t)


class TwinLights:
    """LightController of the twin.

    Parameters
    ----------
    count : int
        Number of ceiling lights.
    settle_s : float
        Ramp time of a switched light.
    clock : SimClock
    script : list of (t, LightState), optional
        Scripted states (from a scenario) applied while no manual command was given.
    burnt_out : tuple of int
        Ceiling lights that take commands but give no light (fault injection: what a
        burnt-out lamp does to the frames).
    """

    def __init__(self, count: int, settle_s: float, clock: SimClock,
                 script: list[tuple[float, LightState]] | None = None, under_count: int = 2,
                 burnt_out: tuple[int, ...] = ()):
        bad = [k for k in burnt_out if not 0 <= int(k) < count]
        if bad:
            raise ValueError(f"burnt_out lights {bad} do not exist; this rig has 0..{count - 1}")
        self.burnt_out = frozenset(int(k) for k in burnt_out)
        self.count = count
        self.settle_s = settle_s
        self.clock = clock
        self.script = sorted(script or [], key=lambda e: e[0])
        self._script_pos = 0
        self.manual = False
        self.under_count = under_count
        self._ceiling = [_Channel() for _ in range(count)]
        self._under = _Channel()
        self._side = _Channel()
        self.switch_log: list[tuple[float, str]] = []

    # -- the protocol ---------------------------------------------------------------------
    def set_ceiling(self, k: int | None) -> None:
        if k is not None and not (0 <= int(k) < self.count):
            raise ValueError(f"ceiling light {k} does not exist; this rig has 0..{self.count - 1}")
        self.manual = True
        self._apply_ceiling(k, self.clock.now)

    def set_under(self, on: bool) -> None:
        self.manual = True
        self._apply_under(bool(on), self.clock.now)

    def set_side(self, on: bool) -> None:
        self.manual = True
        self._side.switch(self.clock.now, bool(on), self.settle_s)
        self.switch_log.append((self.clock.now, f"side {'on' if on else 'off'}"))

    def state(self) -> LightState:
        """Commanded state (what was switched, whether or not it has settled)."""
        return LightState(tuple(k for k, c in enumerate(self._ceiling) if c.target > 0),
                          self._under.target > 0, self._side.target > 0)

    def close(self) -> None:
        pass

    # -- simulation side ------------------------------------------------------------------
    def _apply_ceiling(self, k: int | None, t: float) -> None:
        for i, c in enumerate(self._ceiling):
            c.switch(t, i == k, self.settle_s)
        if k is not None:
            self._under.switch(t, False, self.settle_s)
        self.switch_log.append((t, f"ceiling {k}"))

    def _apply_under(self, on: bool, t: float) -> None:
        if on:
            for c in self._ceiling:
                c.switch(t, False, self.settle_s)
        self._under.switch(t, on, self.settle_s)
        self.switch_log.append((t, f"under {'on' if on else 'off'}"))

    def _run_script(self, t: float) -> None:
        while not self.manual and self._script_pos < len(self.script) \
                and self.script[self._script_pos][0] <= t + 1e-12:
            ts, ls = self.script[self._script_pos]
            self._script_pos += 1
            if ls.under:
                self._apply_under(True, ts)
            else:
                self._apply_under(False, ts)
                self._apply_ceiling(ls.ceiling[0] if ls.ceiling else None, ts)
            self._side.switch(ts, ls.side, self.settle_s)
            if ts <= 0.0:  # the scenario starts with these lights on, settled
                for c in (*self._ceiling, self._under, self._side):
                    c.force(c.target > 0)

    def weights_at(self, t: float) -> dict[str, float]:
        """Output of every emitter at time ``t`` as 0..1, keyed like the Mitsuba scene."""
        self._run_script(t)
        s = self.settle_s
        w = {f"ceil{k:02d}": 0.0 if k in self.burnt_out else c.level(t, s)
             for k, c in enumerate(self._ceiling)}
        u = self._under.level(t, s)
        w.update({f"under{k:02d}": u for k in range(self.under_count)})
        w["sidelight"] = self._side.level(t, s)
        return w
