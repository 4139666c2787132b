"""The exceptions the CLI turns into a single line (exit 2; a :class:`NonFiniteError`: exit 3). They live here,
apart from the modules that raise them, so that the CLI catches them without importing torch."""


class HrlfdError(ValueError):
    """Bad input (config, demo, recipe, run directory): the message is one line naming the problem."""


class DemoError(ValueError):
    """A demonstration that cannot be used; the message is one line naming the demo and the problem."""


class NonFiniteError(HrlfdError):
    """A loss, gradient or parameter became NaN or ±inf."""
