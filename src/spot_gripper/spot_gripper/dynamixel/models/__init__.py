"""The servo models the driver and the emulator know, keyed by model number.

One module per model holds its :class:`~spot_gripper.dynamixel.control_table.ServoModel`
(control table, units, what it has), as DynamixelSDK keeps one ``control_table/*.model`` file
per model. Adding a servo model is one module here, its line in :data:`MODELS` and its test;
the codec, the bank, the audit, the scan and the emulator read everything else from it.
"""

from spot_gripper.dynamixel.control_table import ServoModel
from spot_gripper.dynamixel.models.mx28_protocol1 import MX28_PROTOCOL1
from spot_gripper.dynamixel.models.mx28_protocol2 import MX28_PROTOCOL2
from spot_gripper.dynamixel.models.xm430_w350 import XM430_W350

MODELS: tuple[ServoModel, ...] = (MX28_PROTOCOL2, MX28_PROTOCOL1, XM430_W350)
BY_NUMBER: dict[int, ServoModel] = {model.model_number: model for model in MODELS}
#: The product names, each once (a parameter file's ``servo_model``); the first is the default.
MODEL_NAMES: tuple[str, ...] = tuple(dict.fromkeys(model.name for model in MODELS))
DEFAULT_NAME = MODEL_NAMES[0]

__all__ = ['BY_NUMBER', 'DEFAULT_NAME', 'MODELS', 'MODEL_NAMES', 'MX28_PROTOCOL1',
           'MX28_PROTOCOL2', 'XM430_W350', 'by_number', 'find', 'resolve']


def by_number(model_number: int) -> ServoModel | None:
    """Return the model a ping's model number names (None: not one this driver knows)."""
    return BY_NUMBER.get(model_number)


def find(name: str, protocol: float) -> ServoModel:
    """Return the model ``name`` on ``protocol``; raise ValueError naming what exists."""
    for model in MODELS:
        if model.name == name and model.protocol == protocol:
            return model
    known = ', '.join(f'{m.name} on Protocol {m.protocol}' for m in MODELS)
    raise ValueError(f'no {name} servo speaks Protocol {protocol}; known: {known}')


def resolve(protocol: float, model_number: int | None = None) -> ServoModel:
    """Return the model ``model_number`` (default: the MX-28 of ``protocol``).

    Raises ValueError for a model number not known here or one that does not speak
    ``protocol``.
    """
    if model_number is None:
        return find(DEFAULT_NAME, protocol)
    model = by_number(model_number)
    if model is None:
        known = ', '.join(f'{m.model_number} ({m.name})' for m in MODELS)
        raise ValueError(f'no servo model {model_number}; known: {known}')
    if model.protocol != protocol:
        raise ValueError(f'the {model.label} does not speak Protocol {protocol}')
    return model
