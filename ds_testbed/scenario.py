"""Scenario files and node parameters: one definition for the ROS nodes and the runners.

A scenario is a ROS 2 parameters file (``--ros-args --params-file``): a ``/**`` section of values
shared by every node (e.g. ``fs``) and one section per node name. The in-process runner reads
the same file, so the three ways of running a scenario see identical parameters.

Each node has declared parameters (`Param`: default, unit, range or choices, read-only) and
*groups*: dotted parameters with a common prefix that are handed to a core constructor as a
mapping (``vs.f_hz`` -> ``vs_from_config({'f_hz': ...})``, ``amd.proof_mass`` -> an `AMDParams`
override, ``table.amplitude`` -> the signal library). A key that belongs to neither is refused
by name, so a typo never passes silently.
"""
import dataclasses
from pathlib import Path

import yaml

from ds_sim.channels import SENSOR_CHANNELS
from ds_sim.params import ParameterError, check_finite

__all__ = ['Param', 'NODE_PARAMS', 'NODE_GROUPS', 'parameter_unit', 'read_parameters_file',
           'load_scenario', 'resolve', 'node_parameters', 'config_dir']


# units of the scenario keys a sweep varies (a key's last parts; any name ending in _hz is Hz)
_KEY_UNITS = {'fs': 'Hz', 'f_min': 'Hz', 'f_max': 'Hz', 'mass': 'kg', 'total_mass': 'kg',
              'zeta': '-', 'ke_knob': '-', 'kp_knob': '-', 'compression': '-',
              'table.amplitude': 'm/s^2', 'reference.amplitude': 'm', 'pre_roll': 's',
              'post_roll': 's', 'fade_in': 's', 'duration': 's', 'io_latency': 'samples'}


def parameter_unit(key):
    """The SI unit of a scenario key such as ``ds_controller.vs.f_hz`` ('Hz'), or None when
    it is not known."""
    parts = key.split('.')
    for n in (2, 1):
        if len(parts) >= n and '.'.join(parts[-n:]) in _KEY_UNITS:
            return _KEY_UNITS['.'.join(parts[-n:])]
    for suffix, unit in (('_hz', 'Hz'), ('_deg', 'deg')):
        if parts[-1].endswith(suffix):
            return unit
    return None


@dataclasses.dataclass(frozen=True)
class Param:
    name: str
    default: object
    description: str
    low: float = None
    high: float = None
    choices: tuple = None

    def check(self, value):
        if isinstance(self.default, bool):
            if not isinstance(value, bool):
                raise ParameterError(self.name, value, 'true or false')
            return value
        if isinstance(self.default, (int, float)):
            if isinstance(value, bool):
                raise ParameterError(self.name, value, 'a number')
            value = check_finite(self.name, value)
            if isinstance(self.default, int):
                if value != int(value):
                    raise ParameterError(self.name, value, 'an integer')
                value = int(value)
            if (self.low is not None and value < self.low) or \
                    (self.high is not None and value > self.high):
                raise ParameterError(self.name, value, f'in [{self.low}, {self.high}]')
            return value
        if isinstance(self.default, str):
            if not isinstance(value, str):
                raise ParameterError(self.name, value, 'a string')
            if self.choices is not None and value not in self.choices:
                raise ParameterError(self.name, value, f'one of {list(self.choices)}')
            return value
        return value


_FS = Param('fs', 1024.0, 'sample rate [Hz]; must agree between all nodes', 64.0, 100000.0)
_TESTBED = Param('testbed_file', '', "testbed YAML ('' = the package's config/testbed.yaml)")
_CLOCK = Param('clock', 'lockstep', "'lockstep' (plant waits for each valve command) or 'wall' "
               '(plant ticks at fs on the wall clock; set it in /** for every node)',
               choices=('lockstep', 'wall'))
_WITH_RECORDER = Param('with_recorder', False, 'wait for the recorder to subscribe before the '
                       'first frame (set by the runners that record)')
_WITH_ANALYZER = Param('with_analyzer', False, 'wait for the frf_analyzer to subscribe to the '
                       'sensor frames before the first frame (set by the runners that analyse)')
_BENCH = Param('bench_mode', False, "a measurement with the interlock's limit.* beyond the "
               "testbed's rating (SafetyLimits.rating): named in the log, the bag and the "
               'summary; the hardware bridge refuses it for a rig not on this machine')
_RUN_ID = Param('run_id', '', "the run's identity, the same for every node (the runners draw "
                "a random one: ros_common.new_run_id); a status of another run id is "
                "dropped, and one that ends a test fails this one as cross-talk")
_TIMEOUT = Param('timeout', 10.0, 'seconds without the expected message before the test is '
                 'stopped as failed', 0.1, 3600.0)

NODE_PARAMS = {
    'plant_sim': (
        _RUN_ID,
        _FS, _TESTBED, _TIMEOUT,
        Param('plant', 'amd_ps', "testbed configuration ('laminar_box': chapter 5's soil and "
              'pile foundation, docs/sfsi.md)',
              choices=('amd_on_table', 'amd_ps', 'amd_ps_locked', 'laminar_box')),
        Param('fidelity', 'linear', 'plant model', choices=('linear', 'nonlinear')),
        _CLOCK,
        Param('substeps', 8, 'integrator sub-steps per sample (nonlinear plant; laminar_box: '
              'at least 12 at 1024 Hz)', 1, 1000),
        Param('seed', 0, 'seed of the sensor-noise generator', 0, 2 ** 31 - 1),
        Param('servovalve', True, 'include the servovalve dynamics (linear plant)'),
        _WITH_RECORDER,
        Param('clock_every', 16, 'publish /clock every n samples (16: 64 Hz at 1024 Hz; loop '
              'messages carry the exact sample time in their stamps)', 1, 100000),
        Param('max_missed', 100, "consecutive missed ticks that trip the test (clock "
              "'wall'): 100 ms held, as the hardware bridge's rig", 1, 100000),
        Param('start_timeout', 60.0, 'seconds for the other nodes to come up before the test '
              'is refused', 1.0, 3600.0),
        _WITH_ANALYZER,
        Param('io_latency', 0, 'the I/O latency d of the simulated link [samples], as the '
              "rig's (hardware_bridge.io_latency): the program command answering frame k "
              'drives the hydraulic loop from frame k + d, and the ds_controller designs for '
              'it. On the wall clock the DS controller then has d periods for each command; '
              'one not in time is held, as a rig holds it (docs/daq_protocol.md section 5)',
              0, 8),
    ),
    'hydraulic_controller': (
        _RUN_ID,
        _FS, _TESTBED, _TIMEOUT, _CLOCK, _WITH_RECORDER,
        Param('valve_saturation', 10.0, 'valve command limit [V]', 0.1, 100.0),
    ),
    'ds_controller': (
        _RUN_ID,
        _FS, _TESTBED, _TIMEOUT, _CLOCK, _WITH_RECORDER,
        Param('controller', 'tf', "design method: 'tf', 'ss', 'discrete' (designed in z, "
              "docs/design.md) or 'none' (reference only)",
              choices=('tf', 'ss', 'discrete', 'none')),
        Param('measured_channel', 'ps_accel', "sensor channel fed to H_uw as w ('cap_accel' "
              'for the laminar box)', choices=('ps_accel', 'table_accel', 'cap_accel')),
        Param('servovalve', True, 'design from eq. 3.14 (True) or eq. 3.13 (False)'),
        Param('fast_pole_hz', 1000.0, 'fast pole for causality [Hz]', 1.0, 1e6),
        Param('highpass_hz', 0.1, 'high-pass replacing integrators [Hz]', 1e-4, 100.0),
        Param('fix', 'residue', "how integrators (VS mass not M_t, non-proportional damping) "
              "are high-passed: 'residue' (only their partial-fraction terms) or 'paper' (the "
              'whole controller, eq. 4.21; docs/design.md)', choices=('residue', 'paper')),
        Param('design_loop', 'analog', "loop the 'discrete' design inverts: 'analog' (the "
              "rig's MTS 458 loop, w continuous), 'sampled' (plant_sim + hydraulic_controller: "
              "the loop closed at fs, w held, as the table's acceleration) or "
              "'sampled_continuous_w' (the loop closed at fs, w moving between samples, as the "
              "laminar box's cap acceleration)",
              choices=('analog', 'sampled', 'sampled_continuous_w')),
        Param('use_reference', False, "add the excitation's AMD reference to the command"),
        _BENCH,
    ),
    'signal_generator': (
        _RUN_ID,
        _FS, _TIMEOUT,
        Param('chunk_samples', 512, 'samples per excitation message', 1, 65536),
        Param('lead_samples', 65536, 'how far ahead of the plant the stream runs (default 64 s '
              'at 1024 Hz: a test of that length is sent before it starts, so streaming costs '
              'nothing during a wall-clock test)', 1, 10 ** 8),
    ),
    'hardware_bridge': (
        _RUN_ID,
        _FS, _WITH_RECORDER, _WITH_ANALYZER,
        Param('rig_description', '', 'scenario file whose plant_sim and hydraulic_controller '
              'sections describe the rig (channels; published for the analysis of the bag)'),
        Param('rig_host', '127.0.0.1', "the rig's real-time target (IPv4 address)"),
        Param('rig_port', 0, "the target's UDP port", 0, 65535),
        Param('link_key_file', '', "the lab's key of the rig link (hex digits, a file of mode "
              "600): every datagram authenticated (HMAC-SHA256, a nonce per session); '' = "
              'none, refused for a rig not on this machine (docs/daq_protocol.md)'),
        Param('link_timeout', 2.0, 'seconds for the rig to describe itself at configure',
              0.1, 600.0),
        Param('frame_timeout', 0.5, 'seconds without a sensor frame, once streaming, that '
              'trip the interlock', 0.001, 600.0),
        Param('max_missed', 100, 'consecutive ticks where the rig had no fresh command that '
              'trip the interlock', 1, 10 ** 8),
        Param('controller_location', 'target', "where the DS filter runs: 'target' (loaded "
              "onto the rig's target before START, run in its tick: no tick misses its "
              "command; the node's commands are its shadow, compared with what the target "
              "applied) or 'graph' (the ds_controller node; its commands go over the link, "
              "io_latency periods for each)", choices=('target', 'graph')),
        Param('io_latency', 2, "'graph': the I/O latency d of the link [samples]: the command "
              'answering frame k acts from tick k + d, so the command path has d periods; the '
              "ds_controller designs for it (docs/daq_protocol.md section 5)", 1, 64),
        Param('shadow_tolerance', 1e-9, "'target': the largest difference between the command "
              "the target applied and the ds_controller's shadow of it [V] (the emulator: 0, "
              'bit for bit; a target in float32: about 1e-6)', 0.0, 1.0),
        Param('max_command_age', 2, 'a command this many samples past its tick (k + d) is not '
              'sent (the rig holds the last one)', 0, 1000),
        Param('ramp_in_time', 0.25, 'the command is ramped in from zero over this time [s]',
              0.0, 60.0),
        Param('command_volts', 10.0, 'limit of the program command on the wire [V]', 0.01,
              100.0),
        Param('clock_every', 16, 'publish /clock every n samples', 1, 100000),
        Param('start_timeout', 60.0, 'seconds for the other nodes to come up after activate',
              1.0, 3600.0),
        Param('autostart', True, 'configure and activate at start (no lifecycle manager)'),
        _BENCH,
    ),
    'recorder': (
        _RUN_ID,
        Param('output', 'runs/bag', 'bag directory to create (must not exist)'),
        _TIMEOUT,
    ),
    'frf_analyzer': (
        _RUN_ID,
        Param('output', 'runs/frf', 'directory for live_frf.csv, .png, .md (created if '
              'missing; the run directory in ds_test.sh)'),
        _TIMEOUT,
        Param('target', 'auto', "what the response is compared with: 'auto' (from the "
              "scenario, as ds-analyze), 'vs' (H_Fw^VS), 'imitated' (eq. 4.25), 'eq_3_14' "
              '(the AMD model, controller off)', choices=('auto', 'vs', 'imitated', 'eq_3_14')),
        Param('input_channel', '', "input of the FRF ('' = the target's own): a sensor "
              "channel or 'program_command'", choices=('',) + SENSOR_CHANNELS +
              ('program_command',)),
        Param('output_channel', '', "output of the FRF ('' = the target's own): a sensor "
              "channel or 'amd_force' (= -load_cell [N])", choices=('',) + SENSOR_CHANNELS +
              ('amd_force',)),
    ),
}

# prefix -> (owner description) for the dotted groups each node accepts
NODE_GROUPS = {
    'plant_sim': ('amd', 'ps', 'soil', 'pile', 'noise', 'quantisation'),
    'hydraulic_controller': ('hydraulic',),
    'ds_controller': ('amd', 'hydraulic', 'vs', 'limit'),
    'signal_generator': ('table', 'reference'),
    'hardware_bridge': ('calibration', 'offset', 'limit'),
    'recorder': (),
    'frf_analyzer': (),
}


def config_dir():
    """The scenario directory: `config/` of the source tree or of the installed share."""
    from ds_sim.params import default_testbed_file
    return default_testbed_file().parent


def read_parameters_file(path):
    """The mapping of node sections a ROS 2 parameters file holds, as read from YAML."""
    try:
        with open(path, encoding='utf-8') as stream:
            data = yaml.safe_load(stream) or {}
    except (OSError, yaml.YAMLError) as exc:
        raise ParameterError('scenario', str(path), f'a readable parameters file ({exc})')
    if not isinstance(data, dict):
        raise ParameterError('scenario', str(path), 'a mapping of node sections')
    return data


def load_scenario(source):
    """Read a ROS 2 parameters file (or take its content, a mapping, as read from YAML);
    returns {node_name: {param: value}} with ``/**`` merged in.

    Values are kept flat (``vs.f_hz``), as rcl sees them. Nested mappings under
    ``ros__parameters`` are flattened with dots, as ROS does.
    """
    if isinstance(source, dict):
        data, label = source, 'scenario'
    else:
        data, label = read_parameters_file(source), Path(source).name
    shared, nodes = {}, {}
    for section, body in data.items():
        if not isinstance(body, dict) or 'ros__parameters' not in body:
            raise ParameterError(f'{label}:{section}', body,
                                 "a section with 'ros__parameters:'")
        flat = _flatten(body['ros__parameters'] or {})
        name = str(section).lstrip('/')
        if name in ('**', '*'):
            shared.update(flat)
        elif name in NODE_PARAMS:
            nodes[name] = flat
        else:
            raise ParameterError(f'{label}:{section}', None,
                                 f'a node section: /** or one of {sorted(NODE_PARAMS)}')
    return {node: {**shared, **nodes.get(node, {})} for node in NODE_PARAMS}


def _flatten(mapping, prefix=''):
    out = {}
    for key, value in mapping.items():
        name = f'{prefix}{key}'
        if isinstance(value, dict):
            out.update(_flatten(value, name + '.'))
        else:
            out[name] = value
    return out


def node_parameters(node):
    return {p.name: p for p in NODE_PARAMS[node]}


def resolve(node, values):
    """Check a node's flat parameter values; returns (params, groups).

    `params` has every declared parameter (default where not given), `groups` maps each group
    prefix to the mapping of its dotted keys. Keys of other nodes' shared ``/**`` section that
    this node does not use are ignored only if some node declares them.
    """
    spec = node_parameters(node)
    groups = {g: {} for g in NODE_GROUPS[node]}
    params = {name: p.default for name, p in spec.items()}
    known_elsewhere = {p.name for ps in NODE_PARAMS.values() for p in ps}
    prefixes_elsewhere = {g for gs in NODE_GROUPS.values() for g in gs}
    for key, value in values.items():
        if key in spec:
            params[key] = spec[key].check(value)
            continue
        head, _, rest = key.partition('.')
        if rest and head in groups:
            groups[head][rest] = value
        elif key in known_elsewhere or (rest and head in prefixes_elsewhere):
            continue                                 # a shared value meant for another node
        else:
            raise ParameterError(f'{node}.{key}', value,
                                 f'a parameter of {node}: {sorted(spec)} or a group '
                                 f'{sorted(groups)}.*')
    return params, groups
