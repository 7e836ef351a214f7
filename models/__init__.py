"""The parameter files of the exoskeleton, patients and other robots (TOML), shipped in the wheel."""
