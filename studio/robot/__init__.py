"""Robot models: the BIT-6NAZA six-wheel kinematics (a Sawyer arm module can sit beside it).

Descriptions are data in the top-level ``robots/`` folder; this package reads them.
"""

from studio.robot.bit6naza import WHEEL_NAMES, Bit6NazaParams, load_bit6naza

__all__ = ["WHEEL_NAMES", "Bit6NazaParams", "load_bit6naza"]
