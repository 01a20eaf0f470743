"""The sensor channels of each plant and their SI units: the one list the plant model, the
scenario's parameter choices, the bag tools and the analysis all read (no numpy: light to
import)."""

__all__ = ['PLANT_CHANNELS', 'SENSOR_CHANNELS', 'CHANNEL_UNITS', 'channel_unit']

PLANT_CHANNELS = {
    'amd_on_table': ('lvdt', 'delta_p', 'amd_accel', 'table_accel', 'valve_command',
                     'load_cell'),
    'amd_ps': ('lvdt', 'delta_p', 'amd_accel', 'ps_accel', 'table_accel', 'valve_command',
               'load_cell'),
    'amd_ps_locked': ('amd_accel', 'ps_accel', 'table_accel', 'valve_command'),
    # followed by the soil channels of `ds_sim.laminar_box.channel_names`
    # (`ds_sim.testbed.plant_channels`)
    'laminar_box': ('lvdt', 'delta_p', 'amd_accel', 'table_accel', 'valve_command', 'load_cell',
                    'cap_accel', 'cap_disp', 'pile_head_moment'),
}
# every plant's fixed channels, in the order they first appear
SENSOR_CHANNELS = tuple(dict.fromkeys(c for channels in PLANT_CHANNELS.values()
                                      for c in channels))
CHANNEL_UNITS = {'lvdt': 'm', 'delta_p': 'Pa', 'amd_accel': 'm/s^2', 'ps_accel': 'm/s^2',
                 'table_accel': 'm/s^2', 'valve_command': 'V', 'load_cell': 'N',
                 'cap_accel': 'm/s^2', 'cap_disp': 'm', 'pile_head_moment': 'N m',
                 'program_command': 'm', 'amd_force': 'N'}
"""The SI unit of each fixed sensor channel, of the program command and of the AMD force."""
_SOIL_UNITS = {'soil_accel_': 'm/s^2', 'soil_disp_': 'm', 'soil_tau_': 'Pa', 'soil_ru_': '-'}


def channel_unit(name):
    """The SI unit of a channel, the laminar box's soil channels (named by depth) included;
    None for a name that is no channel."""
    if name in CHANNEL_UNITS:
        return CHANNEL_UNITS[name]
    return next((unit for prefix, unit in _SOIL_UNITS.items() if name.startswith(prefix)), None)
