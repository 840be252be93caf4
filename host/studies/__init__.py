"""Studies: batch runs of the models and the emulated firmware (batch runner, Bees, energy, teach, dual-arm, Monte Carlo)."""  # noqa: E501
