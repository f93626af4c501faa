"""The SROS2 policy of docs/sros2.md grants each node exactly the topics it uses.

The policy file is the one ``ros2 security create_permission`` reads; here it is checked
against the suite's description (the nodes' publishers and subscribers) and the doc's commands
against the enclaves. SROS2 itself (``ros2 security``, an enforcing DDS) is not installed here.
"""

from pathlib import Path
import re
import xml.etree.ElementTree as ElementTree

from spot_gripper.config import load_yaml, node_parameters
from spot_gripper_ros import suite_description as suite

WORKSPACE = Path(__file__).resolve().parents[1]
POLICY = WORKSPACE / 'docs' / 'sros2' / 'spot_gripper.policy.xml'
DOC = WORKSPACE / 'docs' / 'sros2.md'


def granted(profile: ElementTree.Element, tag: str, permission: str) -> set[str]:
    return {element.text for block in profile.iter(tag) if block.get(permission) == 'ALLOW'
            for element in block}


def test_every_node_has_an_enclave_granting_its_own_topics_and_no_other():
    enclaves = {e.get('path'): e for e in ElementTree.parse(POLICY).getroot().iter('enclave')}
    assert set(enclaves) == {f'/spot_gripper/{name}' for name in [*suite.NODES,
                                                                   'ros2_bag_record']}
    basics = {'rosout', 'parameter_events'}
    for name, interface in suite.NODES.items():
        (profile,) = enclaves[f'/spot_gripper/{name}'].iter('profile')
        assert profile.get('node') == name
        publish = {t.name for t in interface.publishes if t.when != 'debug'}
        subscribe = ({t.name for t in interface.subscribes} if name != 'recorder'
                     else set(suite.RECORDED_TOPICS))
        lifecycle = {'~transition_event'} if interface.lifecycle else set()
        assert granted(profile, 'topics', 'publish') == publish | basics | lifecycle, name
        assert granted(profile, 'topics', 'subscribe') == subscribe | {'parameter_events'}
        assert {n.replace('~/', '~') for s in interface.services for n in s.names()} <= granted(
            profile, 'services', 'reply')
        assert {n for c in interface.clients for n in c.names()} == granted(
            profile, 'services', 'request')


def test_the_actuator_bank_may_answer_the_operator_reset_of_each_of_its_servos():
    # the bank serves ~/<joint>/reset for every joint of its file: under SROS2 a service the
    # policy does not grant cannot be answered, and a servo given up could not be re-armed
    path = WORKSPACE / 'config' / 'actuator_bank.yaml'
    joints = node_parameters(load_yaml(path), 'actuator_bank', str(path))['joints']
    enclaves = {e.get('path'): e for e in ElementTree.parse(POLICY).getroot().iter('enclave')}
    (profile,) = enclaves['/spot_gripper/actuator_bank'].iter('profile')
    assert {f'~{joint}/reset' for joint in joints} <= granted(profile, 'services', 'reply')


def test_only_the_controller_may_command_the_actuator_bank():
    enclaves = ElementTree.parse(POLICY).getroot().iter('enclave')
    commanders = [e.get('path') for e in enclaves
                  if 'actuator_bank/command' in granted(e, 'topics', 'publish')]
    assert commanders == ['/spot_gripper/joint_controller']


def test_the_doc_creates_an_enclave_for_every_node_of_the_policy():
    text = DOC.read_text()
    created = set(re.findall(r'create_enclave \S+ (/spot_gripper/\w+)', text))
    permitted = set(re.findall(r'create_permission \S+ (/spot_gripper/\w+)', text))
    enclaves = {e.get('path') for e in ElementTree.parse(POLICY).getroot().iter('enclave')}
    assert created == enclaves and permitted == enclaves
    for variable in ('ROS_SECURITY_KEYSTORE', 'ROS_SECURITY_ENABLE', 'ROS_SECURITY_STRATEGY'):
        assert variable in text
    assert '--enclave' in text
