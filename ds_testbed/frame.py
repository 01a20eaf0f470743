"""Where the controllers find their inputs in a sensor frame (its channel names)."""
from ds_sim.params import ParameterError

__all__ = ['Loop']


class Loop:
    """Where the controllers find their inputs in a sensor frame: the measured acceleration w
    (if `measured_channel` is given), the LVDT and dP (0 for a plant without them). Used by
    the runner and by the ds_controller and hydraulic_controller nodes."""

    def __init__(self, channels, measured_channel=None):
        channels = list(channels)
        if measured_channel is not None and measured_channel not in channels:
            raise ParameterError('measured_channel', measured_channel,
                                 f'a channel of this plant: {channels}')
        self.iw = None if measured_channel is None else channels.index(measured_channel)
        self.ilvdt = channels.index('lvdt') if 'lvdt' in channels else None
        self.idp = channels.index('delta_p') if 'delta_p' in channels else None

    def lvdt(self, frame):
        return 0.0 if self.ilvdt is None else frame[self.ilvdt]

    def delta_p(self, frame):
        return 0.0 if self.idp is None else frame[self.idp]
