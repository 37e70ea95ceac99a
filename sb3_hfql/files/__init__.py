"""Everything that reads or writes a file, each read bounded before it allocates.

- :mod:`~sb3_hfql.files.atomic`: atomic writes (temporary, fsync, rename), folder locks, checks
  of output paths;
- :mod:`~sb3_hfql.files.bounded_npz`: NPZ archives read with their sizes checked first;
- :mod:`~sb3_hfql.files.safe_yaml`: YAML as plain data, with size, alias and depth limits;
- :mod:`~sb3_hfql.files.export`: the pickle-free JSON + NPZ export (``HFQL.export`` /
  ``HFQL.from_export``), with checksums and optional HMAC signatures.
"""
