"""Where the controllers find their inputs: in a sensor frame (its channel names), and, over a
link with latency, the program command that drives a frame."""
from ds_sim.params import ParameterError

__all__ = ['FrameInputs', 'CommandDelay']


class FrameInputs:
    """The one mapping from a sensor frame (its `channels`) to the controllers' inputs: the
    measured acceleration w (`measured_channel`, if given), the LVDT [m], dP [Pa] (0 for a
    plant without them) and the piston force A_p dP [N] (`piston_area` [m^2]) that the
    interlock checks. The runner, the DAQ emulator and the nodes all read frames through it."""

    def __init__(self, channels, measured_channel=None, piston_area=0.0):
        channels = list(channels)
        if measured_channel is not None and measured_channel not in channels:
            raise ParameterError('measured_channel', measured_channel,
                                 f'a channel of this plant: {channels}')
        self.iw = None if measured_channel is None else channels.index(measured_channel)
        self.ilvdt = channels.index('lvdt') if 'lvdt' in channels else None
        self.idp = channels.index('delta_p') if 'delta_p' in channels else None
        self.piston_area = piston_area

    def lvdt(self, frame):
        return 0.0 if self.ilvdt is None else frame[self.ilvdt]

    def delta_p(self, frame):
        return 0.0 if self.idp is None else frame[self.idp]

    # once per sample in every runner: written out, not through lvdt() and delta_p()
    def interlock(self, frame):
        """(lvdt, force): what `Interlock.step` checks beside the command."""
        il, ip = self.ilvdt, self.idp
        return (0.0 if il is None else frame[il],
                self.piston_area * (0.0 if ip is None else frame[ip]))

    def ds(self, frame, reference=0.0):
        """(w, reference, lvdt, force): the inputs of `DSControllerBlock.step`."""
        il, ip = self.ilvdt, self.idp
        return (frame[self.iw], reference, 0.0 if il is None else frame[il],
                self.piston_area * (0.0 if ip is None else frame[ip]))

    def hydraulic(self, frame):
        """(lvdt, delta_p): the sensor inputs of `HydraulicController.step`."""
        il, ip = self.ilvdt, self.idp
        return 0.0 if il is None else frame[il], 0.0 if ip is None else frame[ip]


class CommandDelay:
    """The program command that drives the hydraulic loop at frame k over a link of `latency`
    d samples (plant_sim's ``io_latency``): the one answering frame k - d, 0 before the first.
    `hold` (the wall clock with d >= 1): a command not yet here is replaced by the last one
    received, as the rig's analog loop holds it, and counted in `held`; otherwise the frame
    waits for it (`for_frame` returns None)."""

    def __init__(self, latency, hold=False):
        self.latency, self.hold = latency, hold and latency > 0
        self._commands = {}          # sample j -> the command answering frame j, unused
        self._last = 0.0
        self.held = 0

    def add(self, j, u):
        """The command answering frame j."""
        self._commands[j] = self._last = u

    def for_frame(self, k):
        """The command for frame k, or None to wait for it; forgets the older ones (their
        frames were skipped)."""
        j = k - self.latency
        if j < 0:
            return 0.0
        for old in [i for i in self._commands if i < j]:
            del self._commands[old]
        if j in self._commands:
            return self._commands.pop(j)
        if self.hold:
            self.held += 1
            return self._last
        return None
