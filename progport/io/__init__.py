"""Safe file I/O: atomic writes, checksums, paths kept inside an output folder."""
