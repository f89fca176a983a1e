"""ConfigError: a config field with a value it does not take, named so a caller can map it.

The command lines map :attr:`ConfigError.field` to their own option (``EvalConfig.mus`` is
``--mu``) and print :meth:`ConfigError.named` with it: no error text is parsed back.
"""

from __future__ import annotations


class ConfigError(ValueError):
    """``owner.field`` does not take its value.

    Attributes:
        owner: the config class, e.g. ``"EvalConfig"``.
        field: the field, e.g. ``"mus"``.
        problem: what is wrong. Of a check of the config itself, the rest of a sentence that
            starts with the field (``"must be >= 1, got 0"``); of an error that another object
            raised for the field's value (``refused``), that error's text.
        refused: the value was refused by another object (an env, a policy, the track).
    """

    def __init__(self, owner: str, field: str, problem: str, *, refused: bool = False) -> None:
        self.owner = owner
        self.field = field
        self.problem = problem
        self.refused = refused
        super().__init__(self.named(f"{owner}.{field}"))

    @classmethod
    def of(cls, owner: str, field: str, err: Exception) -> ConfigError:
        """The field's value refused with ``err`` (a ValueError of the object that took it)."""
        return cls(owner, field, str(err), refused=True)

    def named(self, name: str) -> str:
        """The message with ``name`` (e.g. a command-line flag) standing for the field."""
        return f"{name}: {self.problem}" if self.refused else f"{name} {self.problem}"
