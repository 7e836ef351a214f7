"""How a simulated robot lands its steps: the measures of a run's logs, the probe walks and the
ground's drop test, and the `gait landing` study that writes them."""
