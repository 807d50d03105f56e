"""Exceptions raised for bad user input.

Everything a user can get wrong (a mechanism file, a case name, a CLI range) raises a
:class:`FourbarInputError` whose message names the offending field and its value. The CLI turns
it into one line on stderr and exit status 2, without a traceback.
"""


class FourbarInputError(ValueError):
    """Invalid user input: the message names the field and the value."""


class MechanismError(FourbarInputError):
    """An invalid mechanism description (TOML file or dataclass arguments)."""


class ModeTrackingError(FourbarInputError):
    """The requested modes cannot be tracked as 2 pi-periodic functions over the crank cycle
    (a mode swaps label or returns with its sign flipped): a limit of the modal reduction that
    the user's choice of the number of modes runs into."""


class IllConditionedError(MechanismError):
    """A mechanism whose numbers double precision cannot resolve, e.g. one link so much stiffer
    than the others that their stiffness is lost in round-off in the assembled matrices (the
    remedy is ``rigid = true`` for that link)."""


class ResourceLimitError(FourbarInputError):
    """A computation whose estimated cost (memory, integration steps) exceeds a stated budget;
    the message names the estimate and the budget (both overridable by a parameter)."""
