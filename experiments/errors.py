"""The toolkit's own error type: the CLI prints it as one line and exits 2."""


class BeltlabError(Exception):
    """Bad input or a failed run, with a message meant for the user."""


class ConfigError(BeltlabError):
    """A config key or a command-line flag has a value that is not allowed."""

    def __init__(self, source: str, key: str, value: object, allowed: str):
        self.source, self.key, self.value, self.allowed = source, key, value, allowed
        shown = "(missing)" if value is MISSING else repr(value)
        super().__init__(f"{source}: {key} = {shown}: {allowed}")

    def __reduce__(self):  # rebuilt from its parts (a Dask worker's error reaches the client whole)
        return type(self), (self.source, self.key, None if self.value is MISSING else self.value,
                            self.allowed)


MISSING = object()
