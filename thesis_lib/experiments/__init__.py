"""The thesis's experiments as functions writing ``data/derived/`` (a module per chapter)."""
