"""The one exception type that the CLI turns into a single line and exit code 2."""


class HrlfdError(ValueError):
    """Bad input (config, demo, recipe, run directory): the message is one line naming the problem."""
