"""The joint names of the SPOT arm and gripper: the one place that knows them.

Angles are radians; gripper angles are positive in the closing direction on both fingers
(paper Sec. V.A.2).
"""

ARM_JOINTS: tuple[str, ...] = ('shoulder', 'elbow', 'wrist')
GRIPPER_JOINTS: tuple[str, ...] = (
    'left_proximal',
    'left_distal',
    'right_proximal',
    'right_distal',
)
ALL_JOINTS: tuple[str, ...] = ARM_JOINTS + GRIPPER_JOINTS


def check_gripper_joint(name: str) -> str:
    """Return ``name`` if it is a gripper joint, else raise ``ValueError`` naming the choices."""
    if name not in GRIPPER_JOINTS:
        raise ValueError(f'unknown gripper joint {name!r}; expected one of {GRIPPER_JOINTS}')
    return name
