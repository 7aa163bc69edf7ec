"""The exceptions of the bag package."""


class BagFormatError(ValueError):
    """A bag cannot be written as asked (bad path, bad option, unknown topic), or a recorded
    value is not in the bag format (QoS text)."""


class BagReadError(ValueError):
    """A path is not a readable bag, or a bag cannot be recovered as asked."""


class DefinitionNotFoundError(LookupError):
    """No definition file exists for a type."""
