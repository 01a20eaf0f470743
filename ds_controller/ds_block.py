"""The DS controller as a block: program command u = H_uw w + reference, through the interlock.

This is the behaviour of the ds_controller node without ROS. The controller is designed once,
at configure time, from the controller's *own* AMD design model (which need not be the plant).
"""
from .design import design_controller
from .safety import Interlock

__all__ = ['DSControllerBlock']


class DSControllerBlock:
    """Per sample: ``step(w, reference, lvdt, force) -> u`` [m].

    Parameters
    ----------
    design : ControllerDesign or None
        None is ``controller: none``: the program command is the open-loop reference alone
        (characterisation tests, the harmonic protocol of chapter 5).
    limits : SafetyLimits
    fs : float
        Sample rate [Hz], used by the interlock's rate check and ramp.
    """

    def __init__(self, design, limits, fs):
        self.design = design
        self.filter = design.filter() if design is not None else None
        self.interlock = Interlock(limits, fs)

    @classmethod
    def from_models(cls, amd_model, vs, limits, fs, method='tf', **design_options):
        """Design H_uw for `vs` on `amd_model` (or no controller when `vs` is None)."""
        design = None if vs is None else design_controller(amd_model, vs, fs=fs, method=method,
                                                           **design_options)
        return cls(design, limits, fs)

    def reset(self):
        if self.filter is not None:
            self.filter.reset()
        self.interlock.reset()

    def skip(self, w, samples):
        """Samples whose frames never came (wall clock): the filter advances over them with w
        held, and the interlock's sample count with it (its rate check spans them); no
        command."""
        if self.filter is not None:
            for _ in range(samples):
                self.filter.step(w)
        self.interlock.k += samples

    def step(self, w, reference=0.0, lvdt=0.0, force=0.0):
        u = reference if self.filter is None else self.filter.step(w) + reference
        return self.interlock.step(u, lvdt, force)
