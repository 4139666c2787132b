"""The agents the recipes build: their networks, losses and optimizers, one module per family."""
