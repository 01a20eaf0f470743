"""Build each node's core block from its resolved parameters (`ds_testbed.scenario.resolve`).

The ROS nodes and the in-process runner both call these functions, so the same scenario gives
the same blocks, and the same numbers, whichever way it runs. The hydraulic controller
(`ds_testbed.testbed_file`) and the excitation (`ds_testbed.excitation`) are built in modules of
their own, which import no plant model and no python-control: their nodes start in a fraction
of the time.
"""
from ds_controller.ds_block import DSControllerBlock
from ds_controller.safety import SafetyLimits
from ds_controller.vs import vs_from_config
from ds_sim.amd import AMDParams, amd_linear, amd_sampled
from ds_sim.amd_ps import PSParams
from ds_sim.params import ParameterError, from_mapping
from ds_sim.laminar_box import PileParams
from ds_sim.soil import SoilParams
from ds_sim.testbed import TestbedPlant, plant_channels
from .testbed_file import hydraulic_gains, testbed_section

__all__ = ['testbed_models', 'soil_model', 'pile_model', 'build_plant', 'build_vs',
           'interlock_limits', 'interlock_rating', 'build_ds_controller']


def _section_model(cls, params, groups):
    """A `TestbedSection` dataclass from its section of the testbed file with the scenario's
    group of the same name (``amd.*``, ``soil.*``, ...) over it."""
    name = cls.section
    return from_mapping(cls, {**testbed_section(params, name),
                              **groups.get(name, {})}, name)


def testbed_models(params, groups):
    """AMDParams and PSParams from the testbed file with the scenario's ``amd.*`` and ``ps.*``."""
    return _section_model(AMDParams, params, groups), _section_model(PSParams, params, groups)


def soil_model(params, groups):
    """SoilParams of the laminar box from the testbed file with the scenario's ``soil.*``."""
    return _section_model(SoilParams, params, groups)


def pile_model(params, groups):
    """PileParams of the laminar box from the testbed file with the scenario's ``pile.*``."""
    return _section_model(PileParams, params, groups)


def build_plant(params, groups):
    amd, ps = testbed_models(params, groups)
    box = params['plant'] == 'laminar_box'
    for name in ('soil', 'pile'):
        if groups.get(name) and not box:
            raise ParameterError(name, groups[name], "nothing unless plant is 'laminar_box'")
    return TestbedPlant(params['plant'], params['fidelity'], amd, ps, params['fs'],
                        servovalve=params['servovalve'], substeps=params['substeps'],
                        noise=groups.get('noise'), quantisation=groups.get('quantisation'),
                        seed=params['seed'], soil=soil_model(params, groups) if box else None,
                        pile=pile_model(params, groups) if box else None)


def sensor_channels(params, groups):
    """The sensor-frame channel names of a plant_sim configuration (the laminar box's soil
    channels from its ``soil.*``)."""
    box = params['plant'] == 'laminar_box'
    return plant_channels(params['plant'], soil_model(params, groups) if box else None)


def build_vs(params, groups):
    """The VS of a ds_controller configuration (its mass defaults to that node's M_t)."""
    return vs_from_config(groups.get('vs', {}), testbed_models(params, groups)[0].proof_mass)


# ds_controller.design_loop: the hold of w in the sampled loop designed for (None: the rig's
# analog loop, `amd_linear`)
DESIGN_LOOP_W_HOLD = {'analog': None, 'sampled': 'zoh', 'sampled_continuous_w': 'foh'}


def interlock_limits(groups, amd, bench_mode=False):
    """The `SafetyLimits` of a node's ``limit.*`` group (the DS controller's, the bridge's),
    each within the rating of the testbed with AMD `amd` (`SafetyLimits.rating`): a scenario
    can tighten the interlock, never switch it off. `bench_mode` lifts the rating (a
    measurement, named as such in the log, the bag and the summary; never on a rig)."""
    limits = from_mapping(SafetyLimits, groups.get('limit', {}), 'limit')
    beyond = limits.beyond(interlock_rating(amd))
    if beyond and not bench_mode:
        name, value, most, unit = beyond[0]
        raise ParameterError(f'limit.{name}', value, f"in (0, {most:.6g}] {unit}, the "
                             "testbed's rating (bench_mode: true lifts it, for a measurement "
                             'off the rig)')
    return limits


def interlock_rating(amd):
    """The most the interlock's limits may be on the testbed of AMD `amd`."""
    return SafetyLimits.rating(amd.mid_stroke,
                               amd.piston_area * (amd.supply_pressure - amd.return_pressure))


def build_ds_controller(params, groups, delay_samples=0):
    """The DS controller block, designed from the node's own AMD model and VS for a loop whose
    command acts `delay_samples` after its frame (the link's latency: 0 in plant_sim's
    lockstep loop and for a filter on the rig's target)."""
    amd, _ = testbed_models(params, groups)
    limits = interlock_limits(groups, amd, params['bench_mode'])
    if params['controller'] == 'none':
        if groups.get('vs'):
            raise ParameterError('vs', groups['vs'], "nothing when controller is 'none'")
        return DSControllerBlock(None, limits, params['fs'])
    vs = build_vs(params, groups)
    gains = hydraulic_gains(params, groups)
    model = amd_linear(amd, gains, servovalve=params['servovalve'])
    w_hold = DESIGN_LOOP_W_HOLD[params['design_loop']]
    loop = None if w_hold is None else amd_sampled(amd, gains, params['fs'],
                                                   servovalve=params['servovalve'],
                                                   w_hold=w_hold)
    return DSControllerBlock.from_models(model, vs, limits, params['fs'],
                                         method=params['controller'],
                                         fast_pole_hz=params['fast_pole_hz'],
                                         highpass_hz=params['highpass_hz'],
                                         integrators=params['fix'],
                                         delay_samples=delay_samples, loop=loop,
                                         w_hold=w_hold or 'zoh')


