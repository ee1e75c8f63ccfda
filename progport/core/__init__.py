"""The contracts at the bottom of every layer: records, workspace geometry, vocabulary and splits."""
