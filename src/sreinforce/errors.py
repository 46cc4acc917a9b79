"""User-facing errors: the CLI prints their message on one line and exits with code 2."""


class UserError(ValueError):
    """A mistake the user can fix (bad flag, unknown environment, invalid run directory)."""


class Interrupted(UserError):
    """Training stopped by Ctrl-C after a checkpoint was written (CLI exit code 130)."""
