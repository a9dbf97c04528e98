"""Keep numba's cache of the compiled loops in step with their sources.

numba keys a cached function by the stamp of its own file only, not by the files of the
functions it inlines: after an edit or an upgrade of ``terms.py``, ``rows.py`` or
``banded.py``, the cached ``compiled._advance`` would still run the old code.  On import the
package's cache is cleared when a digest of its sources has changed.  (The element loops of
the laws carry such a digest in their own files: see ``elements.loop_module_source``.)
"""

from __future__ import annotations

import hashlib
from pathlib import Path

STAMP = "numba-sources.sha256"
HERE = Path(__file__).resolve().parent


def refresh(folder: Path = HERE) -> bool:
    """Clear the numba cache in ``folder``/__pycache__ if the sources changed since it was
    written; whether it was cleared.  A read-only install is left alone (numba then keeps its
    cache elsewhere, and cannot have cached these files)."""
    digest = hashlib.sha256(b"".join(p.read_bytes() for p in sorted(folder.glob("*.py")))).hexdigest()
    cache = folder / "__pycache__"
    stamp = cache / STAMP
    try:
        if stamp.exists() and stamp.read_text() == digest:
            return False
        for f in (*cache.glob("*.nbi"), *cache.glob("*.nbc")):
            f.unlink(missing_ok=True)
        cache.mkdir(exist_ok=True)
        stamp.write_text(digest)
    except OSError:
        return False
    return True


refresh()  # on import, before any compiled loop loads from the cache
