"""Every error this package raises on bad input, and every exit code its commands return.

One module, as python-control's ``exception.py``: each class says what went wrong in one line
that names the value and the limit; the commands print that line (never a traceback) and exit
with the code below. All are ``ValueError``s except where noted, so a caller may catch broadly.
:func:`exact` writes the numbers of those lines: a value never reads as its own bound.
"""

import math

# Exit codes of every executable (planar_arm, plant, controller, recorder, arm).
EXIT_OK = 0
EXIT_REFUSED = 1  # understood, but no: gains break a condition, a node cannot start
EXIT_MISMATCH = EXIT_REFUSED  # planar_arm reproduce: a case disagrees with the paper
EXIT_FAILED = EXIT_REFUSED  # the recorder could not write or close its bag
EXIT_BAD_INPUT = 2  # malformed input: a usage error, an unreadable file, an unknown name
EXIT_DIVERGED = 3  # the simulation stopped: the state or the command stopped being finite
# planar_arm stopped by signal N (SIGINT, SIGTERM): 128 + N, the shell's convention; the nodes
# (plant, controller, recorder, arm) end on those signals with EXIT_OK.
EXIT_SIGNAL_BASE = 128


class ModelError(ValueError):
    """A model parameter is missing, not a number, or out of its range."""


class SimulationError(RuntimeError):
    """The state or the command stopped being finite; the message says when and where."""


class LawError(ValueError):
    """A law cannot be built from the given name or gains."""


class GainError(ValueError):
    """The input is not a well-formed request: not numbers, wrong size, unknown law."""


class RangeError(ValueError):
    """A model range is malformed; the message names it and what is allowed."""


class ConfigError(ValueError):
    """A parameter has the wrong shape or value; the message names it and what is allowed."""


class LaunchArgumentError(ValueError):
    """A launch argument or demo option with a value the pair cannot start with."""


class StartupError(Exception):
    """The node cannot start with the parameters it was given (exit code 1)."""


class BagError(ValueError):
    """The bag cannot be analysed; the message says why in one line (exit code 2)."""


class Interrupted(BaseException):
    """SIGINT or SIGTERM during a planar_arm command (exit code EXIT_SIGNAL_BASE + N).

    A BaseException, as KeyboardInterrupt is: no ``except Exception`` on the way swallows it.
    """

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum


class UsageError(Exception):
    """Bad input from the command line: printed as one line, exit code 2."""


class OutputPathError(ValueError):
    """An output cannot be made at the path given: the message names the path and the limit."""


class StepLimitError(ValueError):
    """An offline run would take more steps (duration / dt) than the cap."""


def exact(x: float) -> str:
    """Return ``x`` as ``%g`` writes it, with as many more digits as it takes to read back as x.

    For every value and bound in a refusal: ``%g`` alone writes 1000001 as 1e+06, which is its
    own bound, so the message would not show what breaks it.
    """
    x = float(x)
    if math.isnan(x):
        return 'nan'
    for digits in range(6, 17):
        text = f'{x:.{digits}g}'
        if float(text) == x:
            return text
    return f'{x:.17g}'  # 17 significant digits read back as any double
