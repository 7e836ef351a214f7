"""Building the lumped human + exoskeleton model: parameters, URDF, loaders, standing."""
