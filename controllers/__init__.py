"""Drake LeafSystems of the walking controller: virtual-constraint PD with domain scheduling,
foot-placement regulation, contact sensing and pelvis pushes."""
