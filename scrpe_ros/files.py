"""Files that are either whole or absent: write to a temporary file, then rename."""

import contextlib
import os
import tempfile


@contextlib.contextmanager
def atomic_open(path: str, mode: str = 'w', **kwargs):
    """
    Open a temporary file beside ``path``; on success it replaces ``path``.

    The data is flushed and synced before the rename, so a crash leaves either the
    old file or the new one; on an exception the temporary file is removed and
    ``path`` is untouched. ``mode`` is 'w' or 'wb'; other arguments go to open().
    """
    directory = os.path.dirname(os.path.abspath(path))
    handle, tmp = tempfile.mkstemp(prefix=f'.{os.path.basename(path)}.', suffix='.tmp',
                                   dir=directory)
    try:
        with os.fdopen(handle, mode, **kwargs) as stream:
            yield stream
            stream.flush()
            os.fsync(stream.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
