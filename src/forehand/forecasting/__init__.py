"""Hand forecasting: Ego4D FHP data, UniFormer, losses, training and evaluation."""
