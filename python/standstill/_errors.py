"""The exception classes of standstill's bad-input errors, and python-control's types.

``DimensionError`` (an array of the wrong shape) and ``ArgumentError`` (an argument
that is not one of the accepted values) derive from ``ValueError``, so that one
``except ValueError`` catches every bad input as before.

python-control raises ``control.ControlDimension`` and ``control.ControlArgument`` in
the same situations. So that code written for python-control catches standstill's
errors too, without this package depending on (or importing) python-control: when an
error is raised while the module ``control`` is imported, the instance raised is of a
subclass that also derives from the matching python-control class. A handler
``except control.ControlDimension`` can only run once ``control`` is imported, so it
sees every error it should; before that, and without python-control, the plain class
is raised. ``except standstill.DimensionError`` catches both.

The compiled core (``_core``) builds its instances through :func:`_new`.
"""

from __future__ import annotations

import sys

# No `typing` import: it would cost more than the rest of `import standstill` (the
# annotations are strings, `from __future__ import annotations`, and not evaluated).

__all__ = ["ArgumentError", "DimensionError"]


class DimensionError(ValueError):
    """An array argument has the wrong shape or number of dimensions.

    The message names the argument and gives the expected and the actual shape. Derives
    from ``ValueError``; while python-control is imported, the instance raised also
    derives from ``control.ControlDimension``.
    """

    __module__ = "standstill"

    def __reduce__(self) -> tuple:
        return (_new, ("dimension", *self.args), self.__dict__ or None)


class ArgumentError(ValueError):
    """An argument is not one of the accepted values or combinations.

    For example an unknown name or option, a number outside its range or a weight that
    is not symmetric. Derives from ``ValueError``; while python-control is imported, the
    instance raised also derives from ``control.ControlArgument`` (itself a
    ``TypeError`` in python-control 0.10).
    """

    __module__ = "standstill"

    def __reduce__(self) -> tuple:
        return (_new, ("argument", *self.args), self.__dict__ or None)


# kind -> (standstill's class, the name of python-control's class).
_KINDS: dict[str, tuple[type[ValueError], str]] = {
    "dimension": (DimensionError, "ControlDimension"),
    "argument": (ArgumentError, "ControlArgument"),
}

# (kind, python-control's class) -> the subclass deriving from both; a new entry if
# `control` is reloaded and its classes are new objects.
_combined: dict[tuple[str, type], type[ValueError]] = {}


def _class_for(kind: str) -> type[ValueError]:
    """The class to raise for `kind` now: combined with python-control's if imported."""
    base, control_name = _KINDS[kind]
    # Only look: importing python-control here would cost its import time on the first
    # error, and nobody can catch its classes before importing it anyway.
    control = sys.modules.get("control")
    control_class = getattr(control, control_name, None) if control is not None else None
    if not (isinstance(control_class, type) and issubclass(control_class, Exception)):
        return base
    key = (kind, control_class)
    combined = _combined.get(key)
    if combined is None:
        combined = type(
            base.__name__,
            (base, control_class),
            {
                "__module__": base.__module__,
                "__qualname__": base.__qualname__,
                "__doc__": base.__doc__,
            },
        )
        _combined[key] = combined
    return combined


def _new(kind: str, *args: object) -> ValueError:
    """An instance of the class for `kind` ("dimension" or "argument") with `args`.

    Also the reconstructor of pickled instances, so that an error sent from a worker
    process is of python-control's type exactly when python-control is imported where
    it arrives.
    """
    return _class_for(kind)(*args)
