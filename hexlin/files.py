"""Output files and file references: moved to :mod:`hexlin.io.files`.

This name stays so that ``from hexlin.files import atomic_write`` (and the package's own
``from ..files import ...``) keeps working; the code lives in :mod:`hexlin.io.files`.
"""

from .io.files import (ALLOW_OUTSIDE_REFERENCES, MAX_FILE_BYTES, PARTIAL_SUFFIX,  # noqa: F401
                       atomic_write, atomic_write_all, clean_stale_partials, figure_writer,
                       json_writer, npz_writer, output_file, output_folder, read_bytes,
                       read_text, referenced_file, run_lock, text_writer, write_plant)
