"""Domain errors. The CLI shows any `WtkitError` as one red line and exits with code 2."""


class WtkitError(Exception):
    """Base class for errors caused by user input or the user's files (not bugs)."""


class ConfigError(WtkitError, ValueError):
    """A configuration field has an invalid value, or an unknown key was given."""


class DataError(WtkitError):
    """A dataset, label file or prediction file is malformed."""


class WeightsError(WtkitError):
    """Weights cannot be found, downloaded, verified or safely loaded."""
