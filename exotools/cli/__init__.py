"""The `exotools` command line."""
