"""The one exception type users see.

Every error caused by bad input (a malformed file, a wrong shape, an unknown option) is raised as
:class:`SuitTrackError` with a message that names the file or field and what was expected. The command-line
apps print it as a single ``error: ...`` line and exit with a non-zero status, without a traceback.
"""


class SuitTrackError(Exception):
    """Bad input: the message names the file or field and what was expected."""
