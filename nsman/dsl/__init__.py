"""The NS-MAN DSL: primitive library as data, programs, type checker, stack executor, backends."""

from nsman.dsl.backends import Backend, SymbolicBackend, UnknownConcept
from nsman.dsl.executor import ActionRequest, ExecutionResult, Failure, TraceStep, execute
from nsman.dsl.primitives import PRIMITIVES, Primitive, Type
from nsman.dsl.program import Program, ProgramParseError, Step, parse_program
from nsman.dsl.typecheck import ProgramTypeError, check

__all__ = [
    "PRIMITIVES", "ActionRequest", "Backend", "ExecutionResult", "Failure", "Primitive", "Program",
    "ProgramParseError", "ProgramTypeError", "Step", "SymbolicBackend", "TraceStep", "Type",
    "UnknownConcept", "check", "execute", "parse_program",
]
