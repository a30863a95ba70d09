"""LfD Studio: learning from demonstration, from Kinect recordings to a simulated robot.

The package follows one data flow (see ``docs/architecture.md``)::

    recording files -> skeleton -> demonstrations -> skill -> plan -> run -> metrics

``studio.skeleton`` reads and cleans recordings, ``studio.learn`` learns skills (arrays only),
``studio.robot`` and ``studio.control`` model and drive the robots, and ``studio.pipeline`` ties
them together for the faces (``studio.cli``, later ``studio.api`` and ``studio.ui``).
"""

from studio.errors import StudioError

__all__ = ["StudioError", "__version__"]
__version__ = "0.1.0"
