"""SFSI analysis of laminar-box tests (chapter 5, section 5.4; issue 6).

From the sensor frame of a ``laminar_box`` test (soil channels named by depth,
``soil_accel_{d}mm``, ``soil_tau_{d}mm``, ``soil_ru_{d}mm``, d in mm; ``cap_accel``,
``table_accel``), for one run or several compared on one plot:

- the cyclic stress ratio per layer by eq. 5.1 from each layer's peak absolute acceleration,
  with the 0.2 onset line (Fig. 5.10d), and beside it the model's own equivalent ratio
  0.65 tau_max / sigma'_v0 from the shear stresses it computed (a cross-check the lab cannot
  make);
- the system frequency and damping from free vibration (Fig. 5.10b): in each window where the
  base is quiet, a damped sinusoid fitted to the cap's ring-down after a kick;
- the accelerations at the cap and at the layer nearest 3 ft and r_u at a few depths
  (Fig. 5.9);
- the four numbers chapter 5 compares between superstructures (`open_loop_metrics`: the peak
  cap and 3 ft accelerations, the CSR of the upper layer and over the profile), which are also
  the columns of a `ds-sweep` of laminar-box tests.

The functions on arrays are ROS-free; `sfsi_run` and `write_sfsi` are the glue to a
`RunResult` (in process or `bag.read_bag`). Depths come from the channel names, so they
are rounded to the millimetre.
"""
import csv
import dataclasses
import itertools
import math
import re
from pathlib import Path

import numpy as np
import scipy.ndimage
import scipy.optimize

from ds_sim.params import ParameterError, check_positive
from ds_sim.soil import G, overburden, cyclic_stress_ratio
from .build import soil_model

__all__ = ['PLANT', 'ONSET_CSR', 'DEPTH_3FT', 'RU_DEPTHS', 'QUIET_ACCEL', 'MIN_QUIET_S',
           'depth_channels', 'nearest_channel', 'CSRProfile', 'csr_profile', 'quiet_windows',
           'DampedSine', 'fit_damped_sine', 'fit_damped_sines', 'RingDown', 'free_vibrations',
           'SFSIRun', 'is_sfsi', 'sfsi_run', 'run_csr', 'open_loop_metrics',
           'run_free_vibrations', 'gaps_at_kicks', 'write_sfsi']

PLANT = 'laminar_box'
ONSET_CSR = 0.2                 # onset of liquefaction for the paper's sand and cycles (5.4)
DEPTH_3FT = 0.9144              # [m]: the soil accelerometer of Fig. 5.9d, about 3 ft deep
UPPER_LAYER = 0.3               # [m]: "the upper layer of the soil" where the CSR is read (5.4)
RU_DEPTHS = (0.9144, 1.8288, 3.048)     # [m]: r_u shown at 3, 6 and 10 ft
QUIET_ACCEL = 0.005 * G         # [m/s^2]: the base is quiet below 0.005 g ...
MIN_QUIET_S = 1.0               # ... for at least this long [s]
_QUANTITIES = ('accel', 'disp', 'tau', 'ru')
_SOIL_CHANNEL = re.compile(r'^soil_([a-z]+)_(\d+)mm$')


def depth_channels(channels, quantity):
    """(depths [m], names) of the channels ``soil_{quantity}_{d}mm``, shallowest first."""
    if quantity not in _QUANTITIES:
        raise ParameterError('quantity', quantity, f'one of {list(_QUANTITIES)}')
    found = sorted((int(m.group(2)), name) for name in channels
                   if (m := _SOIL_CHANNEL.match(name)) and m.group(1) == quantity)
    return np.array([d for d, _ in found], dtype=float) / 1000.0, [n for _, n in found]


def nearest_channel(channels, quantity, depth):
    """The ``soil_{quantity}_{d}mm`` channel nearest `depth` [m]."""
    depths, names = depth_channels(channels, quantity)
    if not names:
        raise ParameterError('channels', list(channels), f'soil_{quantity}_<d>mm channels (a '
                             f"'{PLANT}' sensor frame)")
    return names[int(np.argmin(np.abs(depths - depth)))]


@dataclasses.dataclass(frozen=True, eq=False)
class CSRProfile:
    """CSR per layer (eq. 5.1) and the model's stresses per shear spring."""

    layer_depth: np.ndarray     # layer centres [m]
    a_max: np.ndarray           # peak absolute acceleration of each layer [m/s^2]
    csr: np.ndarray             # eq. 5.1 [-]
    spring_depth: np.ndarray    # shear-spring midpoints [m]
    tau_max: np.ndarray         # peak |tau| of each spring [Pa]
    sigma_v0_eff: np.ndarray    # sigma'_v0 at the spring [Pa]
    ru_max: np.ndarray          # peak r_u of each spring [-] (NaN: no channel)

    @property
    def csr_model(self):
        """0.65 tau_max / sigma'_v0: the model's own equivalent cyclic stress ratio."""
        return 0.65 * self.tau_max / self.sigma_v0_eff


def csr_profile(layer_depth, layer_accel, spring_depth, spring_tau, spring_ru, soil):
    """`CSRProfile` from the layers' absolute accelerations (samples x layers) [m/s^2] and the
    springs' shear stresses [Pa] and r_u (samples x springs; `spring_ru` None or with NaN
    columns where not measured): CSR = 0.65 (a_max/g) (sigma_v0/sigma'_v0) (W_L + W_S)/W_S
    (eq. 5.1, `ds_sim.soil.cyclic_stress_ratio`), and tau_max / sigma'_v0 per spring."""
    a_max = np.max(np.abs(np.asarray(layer_accel, dtype=float)), axis=0)
    spring_depth = np.asarray(spring_depth, dtype=float)
    tau_max = np.max(np.abs(np.asarray(spring_tau, dtype=float)), axis=0)
    ru_max = (np.full(spring_depth.shape, math.nan) if spring_ru is None
              else np.max(np.asarray(spring_ru, dtype=float), axis=0))
    return CSRProfile(np.asarray(layer_depth, dtype=float), a_max,
                      cyclic_stress_ratio(a_max, layer_depth, soil), spring_depth, tau_max,
                      overburden(soil, spring_depth)[1], ru_max)


def quiet_windows(base_accel, fs, level=QUIET_ACCEL, min_duration=MIN_QUIET_S):
    """[(start, stop)] sample ranges (stop excluded) where |base_accel| < `level` [m/s^2] for
    at least `min_duration` [s]."""
    check_positive('quiet_accel', level)
    check_positive('min_quiet_s', min_duration)
    quiet = np.abs(np.asarray(base_accel, dtype=float)) < level
    edges = np.flatnonzero(np.diff(np.concatenate([[0], quiet.astype(np.int8), [0]])))
    starts, stops = edges[::2], edges[1::2]
    keep = stops - starts >= min_duration * fs
    return list(zip(starts[keep].tolist(), stops[keep].tolist()))


@dataclasses.dataclass(frozen=True)
class DampedSine:
    """x(t) = e^(-zeta w_n t) (B cos w_d t + C sin w_d t) + c, w_d = w_n sqrt(1 - zeta^2)."""

    frequency_hz: float         # damped, f_d = w_d / 2 pi: the record's frequency
    damping_ratio: float        # zeta
    amplitude: float            # sqrt(B^2 + C^2), at the first sample
    offset: float               # c
    r_squared: float            # 1 - SS_res / SS_tot of the fit

    @property
    def natural_frequency_hz(self):
        return self.frequency_hz / math.sqrt(1.0 - self.damping_ratio ** 2)


def _spectral_peak(x, fs, f_min, f_max):
    """Frequency [Hz] of the peak of the Hann-windowed spectrum, zero-padded 8 times."""
    n = len(x)
    nfft = 1 << max(14, math.ceil(math.log2(8 * n)))
    spectrum = np.abs(np.fft.rfft((x - np.mean(x)) * np.hanning(n), nfft))
    freq = np.fft.rfftfreq(nfft, 1.0 / fs)
    band = (freq >= f_min) & (freq <= f_max)
    return float(freq[band][np.argmax(spectrum[band])])


def fit_damped_sines(x, fs, modes=1, f_min=0.5, f_max=None, f_seed=None):
    """Fit a sum of `modes` damped sinusoids and an offset to the free decay `x` sampled at
    `fs` [Hz]; returns one `DampedSine` per mode, by frequency, each with the fit's offset and
    R^2.

    Least squares (`scipy.optimize.least_squares`) on each mode's f_d and decay rate
    sigma = zeta w_n, the amplitudes and the offset solved linearly at each step (variable
    projection); seeded with `f_seed` or the spectral peak in [`f_min`, `f_max`] (default
    0.45 fs) and the decay of the per-period peaks (log decrement); two modes from the seeds
    (0.87 f0, f0) and (f0, 1.15 f0), the better kept. zeta = sigma / sqrt(sigma^2 + w_d^2)."""
    x = np.asarray(x, dtype=float)
    f_max = 0.45 * fs if f_max is None else f_max
    if not 0.0 < f_min < f_max <= 0.5 * fs:
        raise ParameterError('f_min, f_max', (f_min, f_max), f'0 < f_min < f_max <= fs/2 = '
                             f'{0.5 * fs:g} Hz')
    if modes not in (1, 2):
        raise ParameterError('modes', modes, '1 or 2')
    f0 = _spectral_peak(x, fs, f_min, f_max) if f_seed is None else float(f_seed)
    period = max(2, int(round(fs / f0)))
    if len(x) < 2 * period:
        raise ParameterError('x', f'{len(x)} samples', f'>= two periods of {f0:.4g} Hz '
                             f'({2 * period} samples)')
    t = np.arange(len(x)) / fs
    cycles = len(x) // period
    peaks = np.max(np.abs(x[:cycles * period] - np.mean(x)).reshape(cycles, period), axis=1)
    t_peaks = (np.arange(cycles) + 0.5) * period / fs
    sigma0 = max(-np.polyfit(t_peaks, np.log(np.maximum(peaks, 1e-300)), 1)[0],
                 0.01 * 2 * math.pi * f0)

    def basis(theta):
        columns = [np.ones_like(t)]
        for f, sigma in np.reshape(theta, (-1, 2)):
            decay, wt = np.exp(-sigma * t), 2 * math.pi * f * t
            columns += [decay * np.cos(wt), decay * np.sin(wt)]
        return np.column_stack(columns)

    def residual(theta):
        phi = basis(theta)
        return phi @ np.linalg.lstsq(phi, x, rcond=None)[0] - x

    best = None
    for seed in ([f0],) if modes == 1 else ([0.87 * f0, f0], [f0, 1.15 * f0]):
        seed = np.clip(seed, f_min, f_max)
        sol = scipy.optimize.least_squares(
            residual, np.ravel([[f, sigma0] for f in seed]),
            bounds=([f_min, 0.0] * modes, [f_max, np.inf] * modes),
            x_scale=[f0, sigma0] * modes, method='trf')
        if best is None or sol.cost < best.cost:
            best = sol
    coef = np.linalg.lstsq(basis(best.x), x, rcond=None)[0]
    total = float(np.sum((x - np.mean(x)) ** 2))
    r2 = 1.0 - float(np.sum(best.fun ** 2)) / total if total > 0 else math.nan
    fits = [DampedSine(float(f_d), float(sigma / math.hypot(sigma, 2 * math.pi * f_d)),
                       float(math.hypot(*coef[1 + 2 * i:3 + 2 * i])), float(coef[0]), r2)
            for i, (f_d, sigma) in enumerate(np.reshape(best.x, (-1, 2)))]
    return sorted(fits, key=lambda fit: fit.frequency_hz)


def fit_damped_sine(x, fs, f_min=0.5, f_max=None, f_seed=None):
    """`fit_damped_sines` with one mode: a `DampedSine`."""
    return fit_damped_sines(x, fs, 1, f_min, f_max, f_seed)[0]


@dataclasses.dataclass(frozen=True)
class RingDown:
    """One free-vibration window, the spectral peak of its ring-down (from the kick's end to
    the window's end), the damped sinusoids fitted to it (`modes`, by frequency) and `fit`,
    the system's first mode: the lowest of those carrying at least a fifth of the largest
    amplitude."""

    window_start_s: float
    window_end_s: float
    fit_start_s: float
    fit_end_s: float
    spectral_peak_hz: float
    modes: tuple

    @property
    def fit(self):
        largest = max(m.amplitude for m in self.modes)
        return next(m for m in self.modes if m.amplitude >= 0.2 * largest)


def free_vibrations(cap_accel, base_accel, fs, amd_command=None, quiet_accel=QUIET_ACCEL,
                    min_quiet_s=MIN_QUIET_S, min_ring=None, settle_periods=0.5,
                    end_fraction=0.05, f_min=0.5, f_max=None, modes=2):
    """Frequency and damping of the cap in each free-vibration window (Fig. 5.10b).

    A window is a `quiet_windows` range of `base_accel`. In it the ring-down starts where the
    kick ends: the last sample with |`amd_command`| above 1 % of its peak in the window (the
    AMD's reference pulse), or without a command there the largest |cap_accel| (about its
    median); then `settle_periods` periods later, to where the cap's one-period envelope
    falls below `end_fraction` of its value at the start, or the window's end. A window whose
    cap rings with less than `min_ring` [m/s^2] (default `quiet_accel`) at that start, or for
    fewer than two periods, is skipped. The ring-down is fitted with `modes` damped sinusoids
    (2: the laminar box's cap rings in two close modes, the cap on its piles and the soil
    column). Returns a list of `RingDown`, in time order."""
    cap = np.asarray(cap_accel, dtype=float)
    command = None if amd_command is None else np.abs(np.nan_to_num(amd_command))
    min_ring = quiet_accel if min_ring is None else min_ring
    f_max = 0.45 * fs if f_max is None else f_max
    out = []
    for i0, i1 in quiet_windows(base_accel, fs, quiet_accel, min_quiet_s):
        y = cap[i0:i1] - np.median(cap[i0:i1])
        kick = None if command is None else command[i0:i1]
        if kick is not None and kick.max() > 0.0:
            origin = int(np.flatnonzero(kick > 0.01 * kick.max())[-1])
        else:
            origin = int(np.argmax(np.abs(y)))
        f0 = _spectral_peak(y[origin:], fs, f_min, f_max)
        period = max(2, int(round(fs / f0)))
        start = origin + int(round(settle_periods * period))
        envelope = scipy.ndimage.maximum_filter1d(np.abs(y), period)
        if start >= len(y) or envelope[start] < min_ring:
            continue
        below = np.flatnonzero(envelope[start:] < end_fraction * envelope[start])
        stop = start + int(below[0]) if below.size else len(y)
        if stop - start < 2 * period:
            continue
        fits = fit_damped_sines(y[start:stop], fs, modes, f_min, f_max, f_seed=f0)
        out.append(RingDown(i0 / fs, i1 / fs, (i0 + start) / fs, (i0 + stop) / fs, f0,
                            tuple(fits)))
    return out


@dataclasses.dataclass(frozen=True, eq=False)
class SFSIRun:
    """A laminar-box test: its label, sample data (`RunResult`) and soil (`SoilParams`)."""

    label: str
    result: object
    soil: object


def is_sfsi(result):
    """True for a test of the laminar box (plant_sim.plant 'laminar_box')."""
    return result.resolved.get('plant_sim', ({}, {}))[0].get('plant') == PLANT


def sfsi_run(result, label):
    """`SFSIRun` of a test, its soil rebuilt from the plant_sim configuration
    (`build.soil_model`); refuses a test of another plant."""
    if not is_sfsi(result):
        plant = result.resolved.get('plant_sim', ({}, {}))[0].get('plant')
        raise ParameterError('plant_sim.plant', plant, f"'{PLANT}' for the SFSI analysis (run "
                             f"{label!r})")
    return SFSIRun(label, result, soil_model(*result.resolved['plant_sim']))


def _columns(result, names):
    return np.column_stack([result.channel(n) for n in names])


def run_csr(run):
    """`csr_profile` of a run's soil channels."""
    result = run.result
    layer_depth, accel = depth_channels(result.channels, 'accel')
    spring_depth, tau = depth_channels(result.channels, 'tau')
    if not accel or not tau:
        raise ParameterError('channels', list(result.channels), 'soil_accel_<d>mm and '
                             f"soil_tau_<d>mm channels (a '{PLANT}' sensor frame)")
    nan = np.full(len(result.frames), math.nan)
    ru = np.column_stack([result.channel(n) if n in result.channels else nan
                          for n in (t.replace('soil_tau_', 'soil_ru_', 1) for t in tau)])
    return csr_profile(layer_depth, _columns(result, accel), spring_depth, _columns(result, tau),
                       ru, run.soil)


def _steady_base_line(result):
    """(f [Hz], mask of samples) of a harmonic base excitation at full amplitude: the
    generator's frequency, and where the base acceleration's rms over one period is within
    1 % of its largest (fades, pre- and post-roll left out); None for any other base."""
    table = result.resolved.get('signal_generator', ({}, {}))[1].get('table', {})
    if table.get('type') not in ('sine', 'harmonic'):
        return None
    f = float(table['frequency'])
    period = max(1, int(round(result.fs / f)))
    mean_square = scipy.ndimage.uniform_filter1d(result.channel('table_accel') ** 2, period)
    rms = np.sqrt(np.maximum(mean_square, 0.0))     # the running sum's rounding: not below 0
    return f, rms >= 0.99 * rms.max()


def open_loop_metrics(run):
    """What section 5.4 compares between superstructures, of one run: ``cap_accel_peak`` and
    ``soil_accel_3ft_peak`` (the layer nearest `DEPTH_3FT`) [m/s^2], ``csr_upper`` (the largest
    eq. 5.1 CSR of the layers above `UPPER_LAYER`) and ``csr_max`` (over the profile) [-]; and
    for a harmonic base ``stroke_phase_deg``, the AMD stroke's phase to the cap's acceleration
    at the base's frequency over its full-amplitude samples [deg, in (-180, 180], positive: the
    stroke leads; NaN for another base]. A passive superstructure's relative displacement leads
    the acceleration of its base by 0 to 180 degrees: near 0 well below the excitation
    frequency, near 180 well above it."""
    r, p = run.result, run_csr(run)
    cap = r.channel('cap_accel')
    phase = math.nan
    line = _steady_base_line(r)
    if line is not None:
        f, steady = line
        k = np.flatnonzero(steady)              # Hann-weighted: no leakage of -f into f
        e = np.hanning(k.size) * np.exp(-2j * np.pi * f * k / r.fs)
        phase = float(np.degrees(np.angle(np.dot(r.channel('lvdt')[k], e) / np.dot(cap[k], e))))
    return {'cap_accel_peak': float(np.max(np.abs(cap))),
            'soil_accel_3ft_peak': float(np.max(np.abs(r.channel(
                nearest_channel(r.channels, 'accel', DEPTH_3FT))))),
            'csr_upper': float(np.max(p.csr[p.layer_depth <= UPPER_LAYER])),
            'csr_max': float(np.max(p.csr)),
            'stroke_phase_deg': phase}


def run_free_vibrations(run, **options):
    """`free_vibrations` of a run's cap_accel against its table_accel, the kicks from its
    program command."""
    r = run.result
    return free_vibrations(r.channel('cap_accel'), r.channel('table_accel'), r.fs,
                           r.program_command, **options)


def gaps_at_kicks(source, quiet_s=0.1):
    """The pile-soil gap each free-vibration kick rings down in: a ``laminar_box`` scenario (a
    file, or its content as a mapping) run in process, and `LaminarBox.gap_width()` at the
    first sample of each kick, the first non-zero sample of the AMD's program command
    (``reference.*``) after at least `quiet_s` [s] of zeros, before the kick has moved
    anything. Returns (the kicks' times [s], the p-y nodes' depths [m], the gaps [m], one row
    per kick). No channel records the gap: it is the state of the soil's faces."""
    from .excitation import build_excitation
    from .runner import resolve_scenario, run_scenario
    resolved = resolve_scenario(source)
    if resolved['plant_sim'][0]['plant'] != PLANT:
        raise ParameterError('plant_sim.plant', resolved['plant_sim'][0]['plant'],
                             f"'{PLANT}' (the gap is the laminar box's)")
    excitation = build_excitation(*resolved['signal_generator'])
    live = np.flatnonzero(excitation.reference != 0.0)
    gaps = np.diff(live, prepend=-np.inf) > quiet_s * excitation.fs
    kicks = live[gaps]
    at_kicks, widths, boxes = set(kicks.tolist()), {}, []

    def probe(k, plant):
        if k in at_kicks:
            widths[k] = plant.model.gap_width()
            boxes[:] = [plant.model]

    run_scenario(source, resolved, probe=probe)
    rows = np.array([widths[k] for k in kicks.tolist() if k in widths])
    depths = boxes[0].pile_depth[boxes[0].pile_depth > 0.0] if boxes else np.empty(0)
    return kicks[:len(rows)] / excitation.fs, depths, rows


def _pyplot():
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    return plt


def _plot_csr(runs, profiles, path):
    """Fig. 5.10d: CSR (eq. 5.1) against depth, one line per run, the model's equivalent
    ratio dashed, the 0.2 onset line; beside it the peak r_u."""
    plt = _pyplot()
    fig, (ax, ax_ru) = plt.subplots(1, 2, figsize=(10, 6), sharey=True,
                                    gridspec_kw={'width_ratios': [2, 1]})
    for i, (run, p) in enumerate(zip(runs, profiles)):
        color = f'C{i}'
        ax.plot(p.csr, p.layer_depth, 'o-', ms=3, lw=1, color=color, label=run.label)
        ax.plot(p.csr_model, p.spring_depth, '--', lw=0.8, color=color,
                label=f"{run.label}: model 0.65 τmax/σ'v0")
        ax_ru.plot(p.ru_max, p.spring_depth, 'o-', ms=3, lw=1, color=color, label=run.label)
    ax.axvline(ONSET_CSR, color='k', lw=1, ls=':', label=f'onset of liquefaction ({ONSET_CSR})')
    ax.set_xlabel('CSR [-] (eq. 5.1)')
    ax.set_ylabel('depth [m]')
    ax.invert_yaxis()
    ax.legend(fontsize=8)
    ax_ru.set_xlabel('peak r_u [-]')
    ax_ru.set_xlim(0.0, 1.05)
    for a in (ax, ax_ru):
        a.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _plot_frequencies(runs, rings, path):
    """Fig. 5.10b: frequency and damping per free-vibration window; against time for one
    run, against the window's number across a series of runs in order."""
    plt = _pyplot()
    fig, (ax_f, ax_z) = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    one = len(runs) == 1
    x = [r.window_start_s for r in rings[0]] if one else \
        np.arange(1, 1 + sum(len(ring) for ring in rings))
    every = [r for ring in rings for r in ring]
    ax_f.plot(x, [r.spectral_peak_hz for r in every], 's', mfc='none', color='0.4',
              label='spectral peak')
    for ax, values in ((ax_f, [r.fit.frequency_hz for r in every]),
                       (ax_z, [100 * r.fit.damping_ratio for r in every])):
        ax.plot(x, values, '-', color='0.6', lw=0.8)
        first = 0
        for i, (run, ring) in enumerate(zip(runs, rings)):
            if ring:
                ax.plot(x[first:first + len(ring)], values[first:first + len(ring)], 'o',
                        color=f'C{i}', label=f'{run.label}: fit' if ax is ax_f else None)
            first += len(ring)
    if not one:
        ax_z.xaxis.get_major_locator().set_params(integer=True)
    ax_f.set_ylabel('frequency f_d [Hz]')
    ax_z.set_ylabel('damping ratio [%]')
    ax_z.set_xlabel('window start [s]' if one else 'free-vibration test (in order)')
    ax_f.legend(fontsize=8)
    for a in (ax_f, ax_z):
        a.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _history_channels(result, ru_depths):
    """cap_accel, the soil acceleration nearest 3 ft and r_u nearest each of `ru_depths`."""
    ru = dict.fromkeys(nearest_channel(result.channels, 'ru', d) for d in ru_depths)
    return ['cap_accel', nearest_channel(result.channels, 'accel', DEPTH_3FT), *ru]


def _plot_histories(runs, channels, path):
    """Fig. 5.9: cap and soil accelerations and r_u, one line per run on shared axes."""
    plt = _pyplot()
    rows = max(len(c) for c in channels)
    fig, axes = plt.subplots(rows, 1, figsize=(11, 2.4 * rows), sharex=True, squeeze=False)
    for i, (run, names) in enumerate(zip(runs, channels)):
        for ax, name in zip(axes[:, 0], names):
            ax.plot(run.result.time, run.result.channel(name), lw=0.7, color=f'C{i}',
                    label=f'{run.label}: {name}')
    units = ['cap acceleration [m/s²]', 'soil acceleration [m/s²]'] + ['r_u [-]'] * (rows - 2)
    for ax, unit in zip(axes[:, 0], units):
        ax.set_ylabel(unit)
        ax.grid(alpha=0.3)
        ax.legend(loc='upper left', fontsize=7)
    axes[-1, 0].set_xlabel('time [s]')
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _write_csv(path, header, rows):
    with open(path, 'w', encoding='utf-8', newline='') as stream:
        writer = csv.writer(stream)
        writer.writerow(header)
        writer.writerows(['' if isinstance(v, float) and math.isnan(v) else
                          f'{v:.8g}' if isinstance(v, float) else v for v in row]
                         for row in rows)


def _csr_rows(run, p):
    _, accel = depth_channels(run.result.channels, 'accel')
    _, tau = depth_channels(run.result.channels, 'tau')
    nan = math.nan
    for name, z, a, csr in zip(accel, p.layer_depth, p.a_max, p.csr):
        yield [run.label, name, float(z), float(a), float(csr), nan, nan, nan, nan]
    for name, z, t, s, c, ru in zip(tau, p.spring_depth, p.tau_max, p.sigma_v0_eff,
                                    p.csr_model, p.ru_max):
        yield [run.label, name, float(z), nan, nan, float(t), float(s), float(c), float(ru)]


def _argmax(values, depths):
    i = int(np.nanargmax(values))
    return float(values[i]), float(depths[i])


_SUMMARY = ('run', 'peak base accel [g]', 'peak cap accel [g]', 'peak soil accel near 3 ft [g]',
            'max CSR (eq. 5.1)', 'layers with CSR >= 0.2', "max 0.65 tau_max/sigma'_v0",
            'max r_u', 'free-vibration ring-downs')


def _summary(run, p, ring, names):
    """The values of `_SUMMARY` for a run."""
    r = run.result
    csr, z_csr = _argmax(p.csr, p.layer_depth)
    model, z_model = _argmax(p.csr_model, p.spring_depth)
    ru, z_ru = (_argmax(p.ru_max, p.spring_depth) if not np.all(np.isnan(p.ru_max))
                else (math.nan, math.nan))
    onset = p.layer_depth[p.csr >= ONSET_CSR]
    f_d, peak = [x.fit.frequency_hz for x in ring], [x.spectral_peak_hz for x in ring]
    zeta = [100 * x.fit.damping_ratio for x in ring]
    return (run.label, f'{np.max(np.abs(r.channel("table_accel"))) / G:.4f}',
            f'{np.max(np.abs(r.channel("cap_accel"))) / G:.4f}',
            f'{np.max(np.abs(r.channel(names[1]))) / G:.4f} ({names[1]})',
            f'{csr:.3f} at {z_csr:.3f} m',
            f'{onset[0]:.3f}-{onset[-1]:.3f} m ({onset.size})' if onset.size else 'none',
            f'{model:.3f} at {z_model:.3f} m', f'{ru:.3f} at {z_ru:.3f} m',
            f'{len(ring)}: first mode f_d ' + ', '.join(f'{f:.3f}' for f in f_d) +
            ' Hz (spectral peak ' + ', '.join(f'{f:.3f}' for f in peak) + ' Hz), zeta ' +
            ', '.join(f'{z:.1f}' for z in zeta) +
            f' %, R^2 >= {_floor3(min(x.fit.r_squared for x in ring)):.3f}' if ring else 'none')


def _floor3(x):
    """x rounded down to 3 decimals: a lower bound printed stays one."""
    return math.floor(1000.0 * x) / 1000.0


def write_sfsi(runs, out_dir, frequencies=None, ru_depths=RU_DEPTHS, **free_vibration):
    """Write the SFSI analysis of `runs` (`SFSIRun`, in order) into `out_dir`:
    ``sfsi_csr.csv/png`` (Fig. 5.10d), ``sfsi_free_vibration.csv/png`` (Fig. 5.10b, when a
    ring-down was found), ``sfsi_time_histories.csv/png`` (Fig. 5.9) and ``sfsi.md``.

    `frequencies`: True = the free-vibration windows are required (refused if no run has
    one), False = not looked for, None = shown when found. `free_vibration`: options of
    `free_vibrations` (quiet_accel, min_quiet_s, ...). Returns the summary lines."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    profiles = [run_csr(run) for run in runs]
    rings = [run_free_vibrations(run, **free_vibration) if frequencies is not False else []
             for run in runs]
    if frequencies and not any(rings):
        level = free_vibration.get('quiet_accel', QUIET_ACCEL)
        quiet = free_vibration.get('min_quiet_s', MIN_QUIET_S)
        raise ParameterError('frequencies', True, 'a free-vibration window: |table_accel| < '
                             f'quiet_accel = {level:g} m/s^2 for >= min_quiet_s = {quiet:g} s '
                             'with a ring-down of cap_accel; none in runs '
                             f'{[r.label for r in runs]}')
    channels = [_history_channels(run.result, ru_depths) for run in runs]

    csr_csv, csr_png = out_dir / 'sfsi_csr.csv', out_dir / 'sfsi_csr.png'
    _write_csv(csr_csv, ['run', 'channel', 'depth_m', 'a_max_m_s2', 'csr_eq_5_1', 'tau_max_pa',
                         'sigma_v0_eff_pa', 'csr_model', 'ru_max'],
               itertools.chain.from_iterable(_csr_rows(r, p) for r, p in zip(runs, profiles)))
    _plot_csr(runs, profiles, csr_png)
    written = [f'CSR profile: {csr_csv}, {csr_png}']

    th_csv, th_png = out_dir / 'sfsi_time_histories.csv', out_dir / 'sfsi_time_histories.png'
    columns = [(run, name) for run, names in zip(runs, channels) for name in ['time_s', *names]]
    series = [run.result.time if name == 'time_s' else run.result.channel(name)
              for run, name in columns]
    _write_csv(th_csv, [f'{run.label}/{name}' for run, name in columns],
               ([math.nan if v is None else float(v) for v in row]
                for row in itertools.zip_longest(*series)))
    _plot_histories(runs, channels, th_png)
    written.append(f'time histories: {th_csv}, {th_png}')

    md = ['# SFSI analysis (laminar box, chapter 5)', '',
          f'CSR by eq. 5.1 per layer from its peak acceleration (onset of liquefaction at '
          f"{ONSET_CSR}); the model's own 0.65 tau_max / sigma'_v0 per shear spring beside it. "
          'Depths from the channel names (to the mm).', '',
          '| ' + ' | '.join(_SUMMARY) + ' |', '|' + ' --- |' * len(_SUMMARY)]
    table = [_summary(*args) for args in zip(runs, profiles, rings, channels)]
    md += ['| ' + ' | '.join(row) + ' |' for row in table]
    md += ['', f'![CSR profile]({csr_png.name})', '', f'![time histories]({th_png.name})']
    if any(rings):
        fv_csv, fv_png = out_dir / 'sfsi_free_vibration.csv', out_dir / 'sfsi_free_vibration.png'
        _write_csv(fv_csv, ['run', 'window', 'window_start_s', 'window_end_s', 'fit_start_s',
                            'fit_end_s', 'spectral_peak_hz', 'mode', 'frequency_hz',
                            'natural_frequency_hz', 'damping_ratio', 'amplitude_m_s2',
                            'r_squared', 'first_mode'],
                   ([run.label, i, r.window_start_s, r.window_end_s, r.fit_start_s,
                     r.fit_end_s, r.spectral_peak_hz, j, m.frequency_hz, m.natural_frequency_hz,
                     m.damping_ratio, m.amplitude, m.r_squared, m is r.fit]
                    for run, ring in zip(runs, rings) for i, r in enumerate(ring)
                    for j, m in enumerate(r.modes)))
        _plot_frequencies(runs, rings, fv_png)
        written.append(f'free vibration: {fv_csv}, {fv_png}')
        md += ['', 'Free vibration: two damped modes fitted to the cap acceleration after each '
               'kick while the base is quiet; the first mode is the one shown (both, with R^2 '
               'and the spectral peak, in the CSV; a low R^2 says two modes do not describe '
               'the ring-down).', '',
               f'![free vibration]({fv_png.name})']
    summary = out_dir / 'sfsi.md'
    summary.write_text('\n'.join(md) + '\n')
    lines = ['; '.join(f'{k}: {v}' for k, v in zip(_SUMMARY, row)) for row in table]
    return lines + written + [f'SFSI summary: {summary}']
