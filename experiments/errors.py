"""The toolkit's own error type: the CLI prints it as one line and exits 2."""


class BeltlabError(Exception):
    """Bad input or a failed run, with a message meant for the user."""


class ConfigError(BeltlabError):
    """A config key or a command-line flag has a value that is not allowed."""

    def __init__(self, source: str, key: str, value: object, allowed: str):
        self.source, self.key, self.value, self.allowed = source, key, value, allowed
        shown = "(missing)" if value is MISSING else repr(value)
        super().__init__(f"{source}: {key} = {shown}: {allowed}")

    def noted(self, note: str) -> "ConfigError":
        """The same error with ``note`` on what is allowed (what else made the value wrong)."""
        return type(self)(self.source, self.key, self.value, f"{self.allowed} ({note})")

    def __reduce__(self):  # rebuilt from its parts (a Dask worker's error reaches the client whole)
        return type(self), (self.source, self.key, None if self.value is MISSING else self.value,
                            self.allowed)


class RunFailed(BeltlabError):
    """A run that started and could not go on: a non-finite state, no Newton convergence, or a
    tension outside its physical range.  The CLI prints it as one line and exits 3."""


MISSING = object()
ARGUMENTS = "arguments"  # the source of a value a Python caller passed (the CLI names its flag instead)
FLAGS = {"law": "--law", "integrator": "--integrator", "dt": "--dt", "t_end": "--t-end",
         "elements": "--elements", "output_interval": "--output-interval", "max_start": "--start-time",
         "points": "--points", "laws": "--laws", "integrators": "--integrators", "profiles": "--profiles",
         "law_name": "LAW", "out": "--out", "path": "FILE", "data": "DATA"}


def on_command_line(e: ConfigError) -> ConfigError:
    """A Python caller's bad argument as the command-line flag that passed it."""
    if e.source == ARGUMENTS and e.key in FLAGS:
        return ConfigError("command line", FLAGS[e.key], e.value, e.allowed)
    return e
