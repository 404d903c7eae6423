"""What the driver scripts share: an operator call that reports the error a user would see."""


def attempt(operator, **kwargs) -> str | None:
    """Call ``operator``; its error message (what Blender reports), or None if it finished."""
    try:
        operator(**kwargs)
    except RuntimeError as exc:
        return str(exc)
    return None
