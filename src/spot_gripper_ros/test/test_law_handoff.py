"""The joint controller builds each law once: the validation's law is the one that runs.

A parameter set is validated by building the laws it names (relations, the L1 stability
condition); the apply step takes the law the validation built instead of building it again.
"""

from rclpy.parameter import Parameter

from spot_gripper.config import config_path, flatten, load_yaml, node_parameters
from spot_gripper.controllers import LAWS
from spot_gripper_ros.joint_controller import JointController
from spot_gripper_ros.testing import Probe

JOINT = 'left_proximal'


def counting(monkeypatch, kind: str) -> list[object]:
    """Count the laws of ``kind`` built from now on; return the list they are added to."""
    built: list[object] = []
    law = LAWS[kind]
    original = law.__init__

    def init(self, *args, **kwargs):
        original(self, *args, **kwargs)
        built.append(self)

    monkeypatch.setattr(law, '__init__', init)
    return built


def test_a_switch_and_the_start_build_the_running_law_once(monkeypatch):
    params = node_parameters(load_yaml(config_path('controllers/pid.yaml')), 'joint_controller')
    pids = counting(monkeypatch, 'pid')
    l1s = counting(monkeypatch, 'l1')
    with Probe('law_handoff_probe') as probe:
        node = probe.host(JointController, parameter_overrides=[
            Parameter(name, value=value) for name, value in flatten(params).items()])
        joints = node.get_parameter('joints').value
        # at start: one pid per joint, built by the validation and running in its loop
        assert len(pids) == len(joints)
        assert [node._loops[j].law for j in joints] == pids
        before = len(l1s)  # the validation also checks every inactive law once
        (result,) = node.set_parameters([Parameter(f'{JOINT}.type', value='l1')])
        assert result.successful, result.reason
        assert node._loops[JOINT].kind == 'l1'
        assert len(l1s) == before + 1  # the switch builds its l1 once
        assert node._loops[JOINT].law is l1s[-1]
