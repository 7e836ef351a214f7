"""exotools: model-based walking control of powered lower-limb exoskeletons."""

__version__ = "0.1.0"
