"""From a robot description to a symbolic or compiled model, through the cache.

The one place the command line, the node, bag processing and calibration get their
models from, so that they all evaluate the same compiled expressions.
"""

from typing import Optional

from .compiled import compile_model, CompiledModel
from .model import DEFAULT_SIMPLIFY, derive_error_model, ErrorModel
from .robot import RobotDescription

#: The simplification the compiled model is built from: the structured form of the
#: same expressions (cheapest to derive, best shared subexpressions).
COMPILE_SIMPLIFY = 'none'


def symbolic_model(robot: RobotDescription, order: int = 2,
                   simplify: str = DEFAULT_SIMPLIFY) -> ErrorModel:
    """The derived symbolic model of ``robot``."""
    return derive_error_model(robot, order, simplify)


def compiled_model(robot: RobotDescription, order: int = 2,
                   cache_dir: Optional[str] = None, use_cache: bool = True,
                   warn=None) -> CompiledModel:
    """The compiled model of ``robot`` (orders 1 and 2)."""
    return compile_model(derive_error_model(robot, order, COMPILE_SIMPLIFY))
