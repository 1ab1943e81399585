"""The Polaroid sonar: chapter 8's probabilistic models, the simulator, and their fitting."""
