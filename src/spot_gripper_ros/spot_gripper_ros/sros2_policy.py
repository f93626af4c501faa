"""The SROS2 policy of the suite (``docs/sros2/spot_gripper.policy.xml``), from its description.

One enclave per node, granting the topics and services of
:data:`spot_gripper_ros.interface.NODES` and no other. ``python -m spot_gripper_ros.generated``
writes the file (with the README's tables); ``test/test_generated_files.py`` fails when it is
stale.
"""

from spot_gripper.topics import RECORDED_TOPICS
from spot_gripper_ros.interface import DEBUG, ENCLAVE_ROOT, NODES

#: Every node's own topics and services (rosout, parameters), granted in each profile.
_NODE_BASICS_PUBLISH = ('rosout', 'parameter_events')
_NODE_BASICS_SUBSCRIBE = ('parameter_events',)
_NODE_BASICS_REPLY = ('~describe_parameters', '~get_parameter_types', '~get_parameters',
                      '~get_type_description', '~list_parameters', '~set_parameters',
                      '~set_parameters_atomically')
_LIFECYCLE_REPLY = ('~change_state', '~get_available_states', '~get_available_transitions',
                    '~get_state', '~get_transition_graph')


def enclave_topics(executable: str) -> tuple[list[str], list[str]]:
    """Return the topics ``executable`` may publish and subscribe to (its own, no debug)."""
    if executable == 'ros2_bag_record':
        return [], sorted(RECORDED_TOPICS)
    interface = NODES[executable]
    publish = sorted({t.name for t in interface.publishes if t.when != DEBUG})
    subscribe = sorted({t.name for t in interface.subscribes if t.when != DEBUG})
    if executable == 'recorder':
        subscribe = sorted(RECORDED_TOPICS)
    return publish, subscribe


def sros2_policy() -> str:
    """Return the SROS2 policy of the suite: one enclave per node, its topics only."""
    def block(tag: str, kind: str, permission: str, names) -> list[str]:
        if not names:
            return []
        # sros2 writes a node's private names as ~name
        inner = [f'            <{kind}>{name.replace("~/", "~")}</{kind}>' for name in names]
        return [f'          <{tag} {permission}="ALLOW">', *inner, f'          </{tag}>']

    lines = ['<?xml version="1.0" encoding="UTF-8"?>',
             '<!-- Generated from spot_gripper_ros/interface.py by',
             '     python -m spot_gripper_ros.generated; a test fails when it is stale.',
             '     One enclave per node; each may publish and subscribe to its own topics',
             '     only. -->',
             '<policy version="0.2.0">', '  <enclaves>']
    for executable in [*NODES, 'ros2_bag_record']:
        publish, subscribe = enclave_topics(executable)
        interface = NODES.get(executable)
        reply = list(_NODE_BASICS_REPLY)
        request: list[str] = []
        if interface is not None:
            reply += [name for service in interface.services for name in service.names()]
            request += [name for client in interface.clients for name in client.names()]
            if interface.lifecycle:
                reply += list(_LIFECYCLE_REPLY)
                publish = sorted({*publish, '~transition_event'})
        lines += [f'    <enclave path="{ENCLAVE_ROOT}/{executable}">', '      <profiles>',
                  f'        <profile ns="/" node="{executable}">',
                  *block('topics', 'topic', 'publish', sorted({*publish,
                                                               *_NODE_BASICS_PUBLISH})),
                  *block('topics', 'topic', 'subscribe', sorted({*subscribe,
                                                                 *_NODE_BASICS_SUBSCRIBE})),
                  *block('services', 'service', 'reply', reply),
                  *block('services', 'service', 'request', request),
                  '        </profile>', '      </profiles>', '    </enclave>']
    lines += ['  </enclaves>', '</policy>', '']
    return '\n'.join(lines)

