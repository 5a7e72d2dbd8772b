"""What the experiments' summaries hold."""


def summary_keys(value):
    """Every key of an experiment summary's figures, nested (not inside 'applied')."""
    if isinstance(value, dict):
        for key, v in value.items():
            yield key
            if key != 'applied':
                yield from summary_keys(v)
    elif isinstance(value, list):
        for v in value:
            yield from summary_keys(v)
