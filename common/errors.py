"""One root for every error flatbeam raises on purpose.

A caller (the CLI above all) catches :class:`FlatbeamError` and shows its
one-line message; anything else escaping is a bug. The ValueError /
RuntimeError bases keep ``except ValueError`` in user code working.
"""
from __future__ import annotations

from collections.abc import Sequence

#: The CLI's exit statuses (README, "Errors"): 2 a bad input or a failed computation (one line,
#: nothing written), 3 a check that ran and failed (a limit VIOLATED, a regression out of
#: tolerance), 1 an internal error (a bug), 130 interrupted (Ctrl-C).
EXIT_OK = 0
EXIT_INTERNAL = 1
EXIT_INPUT = 2
EXIT_CHECK_FAILED = 3
EXIT_INTERRUPTED = 130


class FlatbeamError(Exception):
    """Root of flatbeam's errors: the message is one line for the user.

    A caller catches this one class to tell flatbeam's refusals from bugs: the command line shows the
    message and exits 2 (anything else escaping is an internal error, exit 1).

    Parameters
    ----------
    message : str
        One line, ``name = value: rule`` where an input is at fault.
    """


class InputError(FlatbeamError, ValueError):
    """An argument is out of its allowed range (names the parameter, the value and the rule).

    Also a ``ValueError``, so ``except ValueError`` in user code keeps working. Raised before any
    work starts and before anything is written.

    Parameters
    ----------
    message : str
        One line naming the parameter, its value and the rule it breaks, e.g.
        ``beam.L = '1e400': must be in [0.001, 100] m``.
    """


class BeamError(InputError):
    """The beam description is invalid."""


class PlanError(InputError):
    """The transfer cannot be planned as asked (bad transfer, divergent series, ...)."""


class NumericalError(FlatbeamError, ArithmeticError):
    """A computation did not reach the accuracy it promises."""


class FmuBuildError(FlatbeamError, RuntimeError):
    """Compiling, packaging or validating an FMU failed.

    ``compiler_output`` holds the compiler's messages, ``problems`` the list
    returned by fmpy.validate_fmu.
    """

    def __init__(self, message: str, *, compiler_output: str = "", problems: Sequence[str] = ()):
        super().__init__(message)
        self.compiler_output = compiler_output
        self.problems = list(problems)


class CosimError(FlatbeamError, RuntimeError):
    """An FMU refused a call or returned a non-finite value during co-simulation."""
