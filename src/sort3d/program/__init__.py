"""The program IR, its executor and execution traces."""

from .executor import Binding, ExecutionError, ExecutionResult, execute
from .ir import CallStep, GoBetweenStep, GoNearStep, PickStep, Program, VarRef, var
from .trace import StepTrace, format_trace

__all__ = [
    "Binding",
    "CallStep",
    "ExecutionError",
    "ExecutionResult",
    "GoBetweenStep",
    "GoNearStep",
    "PickStep",
    "Program",
    "StepTrace",
    "VarRef",
    "execute",
    "format_trace",
    "var",
]
