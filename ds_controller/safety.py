"""The interlock that every program command passes before it leaves the DS controller or the
hardware bridge (DESIGN.md section 5).

Limits: program-command stroke, program-command rate, measured stroke (LVDT) and measured AMD
force. Nothing is clamped: a command or measurement outside its limit, or a NaN, *trips* the
interlock. From then on the output ramps linearly from the last command to zero over
`ramp_time` (never a step) and stays at zero, latched, until `reset()`.
"""
import dataclasses
import math

from ds_sim.params import check_positive

__all__ = ['SafetyLimits', 'Interlock']


@dataclasses.dataclass(frozen=True)
class SafetyLimits:
    """Limits in SI units. Defaults: the actuator's +-3 in stroke, its 5.5 kip rating, and a
    command rate of 2 m/s (about 3x the servovalve's rated-flow velocity of 0.7 m/s, so that
    only a runaway command trips it)."""

    stroke: float = 0.0762         # |u| and |lvdt| [m]
    rate: float = 2.0              # |du/dt| [m/s]
    force: float = 24465.0         # |A_p dP| [N]
    ramp_time: float = 0.5         # ramp to zero after a trip [s]

    def __post_init__(self):
        for f in dataclasses.fields(self):
            check_positive(f.name, getattr(self, f.name))

    @classmethod
    def rating(cls, stroke, force):
        """The most each limit may be: the actuator's `stroke` [m] and the `force` [N] its
        supply can push, A_p (P_S - P_R); 2 m/s, the default (3x the servovalve's rated-flow
        velocity: no command faster than that is one the hardware can follow); a ramp of 5 s
        (longer than that, a trip holds the command for the rest of a test)."""
        return cls(stroke=stroke, rate=2.0, force=force, ramp_time=5.0)

    def beyond(self, rating):
        """The limits above `rating` (`SafetyLimits.rating`): [(name, value, most, unit)]."""
        return [(f.name, getattr(self, f.name), getattr(rating, f.name), UNITS[f.name])
                for f in dataclasses.fields(self)
                if getattr(self, f.name) > getattr(rating, f.name)]


UNITS = {'stroke': 'm', 'rate': 'm/s', 'force': 'N', 'ramp_time': 's'}


class Interlock:
    """Checks each command against `SafetyLimits` and ramps to zero, latched, on a trip.

    ``step(u, lvdt=0.0, force=0.0) -> u_out``, one call per sample; `k`, the sample of the
    call, counts them, or a caller that skips samples (the hardware bridge, which drops late
    commands) sets it before the call: the rate is the change since the last command passed,
    over the samples between them. After a trip, `tripped` is True and `reason` says which
    limit, with the value, at which sample. `trip(reason)` trips it from outside the limits
    (a watchdog, a NaN frame, the link): latched the same way.
    """

    def __init__(self, limits, fs):
        self.limits = limits
        self.fs = check_positive('fs', fs)
        self.reset()

    def reset(self):
        self.tripped = False
        self.reason = ''
        self.k = 0
        self._last = 0.0
        self._last_k = -1                   # sample of the last command passed
        self._ramp_step = 0.0

    def _rate(self, u):
        return (u - self._last) * self.fs / max(1, self.k - self._last_k)

    def _pass(self, u):
        self._last, self._last_k = u, self.k
        self.k += 1
        return u

    def _check(self, u, lvdt, force):
        lim = self.limits
        for name, value in (('program command', u), ('lvdt', lvdt), ('force', force)):
            if not math.isfinite(value):
                return f'{name} is {value} (not a number)'
        if abs(u) > lim.stroke:
            return f'program command {u:.5g} m beyond the stroke limit +-{lim.stroke:g} m'
        if abs(lvdt) > lim.stroke:
            return f'measured stroke (lvdt) {lvdt:.5g} m beyond +-{lim.stroke:g} m'
        rate = self._rate(u)
        if abs(rate) > lim.rate:
            return f'program-command rate {rate:.4g} m/s beyond +-{lim.rate:g} m/s'
        if abs(force) > lim.force:
            return f'AMD force {force:.5g} N beyond +-{lim.force:g} N'
        return ''

    def trip(self, reason):
        """Trip, latched, for `reason` (the first reason stays): from now on `step` ramps the
        command from the last one passed to zero over the limits' ramp_time."""
        if not self.tripped:
            self.tripped = True
            self.reason = reason
            self._ramp_step = abs(self._last) / max(1.0, self.limits.ramp_time * self.fs)

    def step(self, u, lvdt=0.0, force=0.0):
        lim = self.limits
        if not self.tripped and abs(u) <= lim.stroke and abs(lvdt) <= lim.stroke and \
                abs(force) <= lim.force and abs(self._rate(u)) <= lim.rate:
            return self._pass(u)            # within every limit (a NaN fails every test)
        if not self.tripped:
            reason = self._check(u, lvdt, force)
            if not reason:
                return self._pass(u)
            self.trip(f'{reason} at sample {self.k}')
        self.k += 1
        last = self._last
        self._last = math.copysign(max(0.0, abs(last) - self._ramp_step), last)
        return self._last
