"""
The errors every layer raises for input it cannot use, and their one-line form for users.

See docs/architecture.md, "Layers", and docs/reliability.md, "Command line".
"""


class InputError(Exception):
    """An input (a path, an option, a topic) that cannot be used, with a one-line reason."""


class MessageError(ValueError):
    """A message that cannot be used, with the reason."""


def one_line(error: Exception) -> str:
    """
    Return the first line of an error's message (its type's name when it has none).

    An OS error as ``path: reason``, without Python's ``[Errno N]``.
    """
    if isinstance(error, OSError) and error.strerror:
        paths = ' -> '.join(str(name) for name in (error.filename, error.filename2)
                            if name is not None)
        return f'{paths}: {error.strerror}' if paths else error.strerror
    text = str(error).strip().splitlines()
    return text[0] if text else type(error).__name__
