"""Exceptions with a one-line message meant for the user.

The CLI turns an :class:`InputError` into one line on stderr and exit status 2.
"""


class InputError(ValueError):
    """Bad user input: the message names the field and the allowed range, on one line."""


class ConvergenceError(RuntimeError):
    """A solver did not converge; the message gives the residual reached."""


class SimulationError(RuntimeError):
    """A simulation became unphysical (NaN, excessive overlap); the message names step and particle."""
