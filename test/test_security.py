"""The graph's access control (config/sros2): the policy against the nodes, and DDS-Security
where this install has it (docs/ros_notes.md section 8)."""
import os
import shutil
import sys
import xml.etree.ElementTree as ET

import pytest
import yaml

from ds_testbed.bag import read_bag
from helpers import REPO, ds_test, run

POLICY = REPO / 'config' / 'sros2' / 'policy.xml'
ALWAYS = {'rosout', 'parameter_events'}      # rcl's own publishers (not in node.publishers)


def _policy():
    """{node: {'publish', 'subscribe', 'reply'}: set of names} of the policy file."""
    out = {}
    for profile in ET.parse(POLICY).getroot().iter('profile'):
        grants = out.setdefault(profile.get('node'), {'publish': set(), 'subscribe': set(),
                                                     'reply': set()})
        for group in profile:
            for kind in grants:
                if group.get(kind) == 'ALLOW':
                    grants[kind] |= {item.text for item in group}
    return out


def _used(tmp_path, *overrides):
    """{node: {'publish', 'subscribe', 'reply'}} of every node of the sim and the rig graphs
    built on the default scenario with `overrides`, in sros2's names (no leading '/', the
    node's own services as '~/')."""
    import rclpy
    from ds_testbed.nodes.graph import node_classes
    from ds_testbed.nodes.hardware_bridge_node import HardwareBridgeNode
    from ds_testbed.nodes.ros_common import teardown
    context = rclpy.Context()
    args = ['--ros-args', '--params-file', str(REPO / 'config' / 'ds_default.yaml'),
            '-p', f'recorder:output:={tmp_path / "bag"}', '-p', 'hardware_bridge:rig_port:=9',
            '-p', f"hardware_bridge:rig_description:={REPO / 'config' / 'rig_open_loop.yaml'}",
            '-p', 'hardware_bridge:autostart:=false',
            '-p', f'frf_analyzer:output:={tmp_path / "frf"}']
    for item in overrides:
        args += ['-p', item]
    rclpy.init(args=args, context=context)
    nodes = []
    try:
        nodes = [cls(context=context) for cls in node_classes(True, True)]
        nodes.append(HardwareBridgeNode(context=context))
        return {n.get_name(): {
            'publish': {p.topic_name.lstrip('/') for p in n.publishers},
            'subscribe': {s.topic_name.lstrip('/') for s in n.subscriptions},
            'reply': {'~/' + s.srv_name.rsplit('/', 1)[1] for s in n.services}}
            for n in nodes}
    finally:
        teardown(nodes, context)


@pytest.mark.ros
def test_the_sros2_policy_grants_each_node_exactly_what_it_uses(tmp_path):
    """Every topic a node publishes or subscribes and every service it answers is granted to
    it, and nothing more: the union over the graph's configurations (lockstep with a
    recorder: plant_sim reads its progress; use_reference: ds_controller reads the
    excitation)."""
    policy = _policy()
    plain = _used(tmp_path / 'a')
    full = _used(tmp_path / 'b', 'with_recorder:=true', 'ds_controller:use_reference:=true')
    assert set(policy) == set(plain) == set(full)
    for node, grants in policy.items():
        for kind in grants:
            used = plain[node][kind] | full[node][kind]
            if kind == 'publish':
                used |= ALWAYS
            assert grants[kind] == used, (node, kind, grants[kind] ^ used)


def _security_probe(keystore):
    """The error of creating a node under DDS-Security with a keystore of empty files: the
    plugins' absence says so; with them, the node fails on the files instead."""
    enclave = keystore / 'enclaves'
    enclave.mkdir(parents=True)
    for name in ('identity_ca.cert.pem', 'cert.pem', 'key.pem', 'permissions_ca.cert.pem',
                 'governance.p7s', 'permissions.p7s'):
        (enclave / name).touch()
    env = {**os.environ, 'ROS_SECURITY_ENABLE': 'true', 'ROS_SECURITY_STRATEGY': 'Enforce',
           'ROS_SECURITY_KEYSTORE': str(keystore)}
    out = run([sys.executable, '-c', 'import rclpy; rclpy.init(); rclpy.create_node("p")'],
              60, env=env)
    return out.stderr


@pytest.mark.process
@pytest.mark.ros
def test_the_graph_runs_under_dds_security_where_fast_dds_has_it(tmp_path):
    """With a ROS install whose Fast DDS has security and the `ros2 security` tools: a
    keystore with an enclave per node from the policy, and the default DS test through
    scripts/ds_test.sh under Enforce. Skipped, saying why, where either is missing (the
    PyPI wheels of this project have no security libraries)."""
    if "doesn't have the security libraries" in _security_probe(tmp_path / 'probe'):
        pytest.skip('this Fast DDS has no security libraries (the PyPI wheels: DDS-Security '
                    'needs a Fast DDS built with -DSECURITY=ON; docs/ros_notes.md section 8)')
    if shutil.which('ros2') is None:
        pytest.skip('DDS-Security is present but the `ros2 security` tools (sros2) are not, '
                    'to make the keystore')
    keystore = tmp_path / 'keystore'
    for cmd in (['ros2', 'security', 'create_keystore', keystore],
                ['ros2', 'security', 'generate_artifacts', '-k', keystore, '-p', POLICY]):
        assert run(cmd, 300).returncode == 0
    data = yaml.safe_load((REPO / 'config' / 'ds_default.yaml').read_text())
    data['signal_generator']['ros__parameters'].update({'table.pre_roll': 0.25,
                                                        'table.post_roll': 0.5})
    scenario = tmp_path / 'short.yaml'
    scenario.write_text(yaml.safe_dump(data))
    out, run_dir = ds_test(scenario, env={'ROS_SECURITY_ENABLE': 'true',
                                          'ROS_SECURITY_STRATEGY': 'Enforce',
                                          'ROS_SECURITY_KEYSTORE': str(keystore)})
    assert out.returncode == 0, out.stdout + out.stderr
    assert read_bag(run_dir / 'bag').status == 'finished'
