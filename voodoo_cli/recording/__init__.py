"""Reading and writing recorded sessions (``../shared/recording-format.md``)."""
