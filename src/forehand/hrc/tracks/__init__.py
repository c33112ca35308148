"""The track forecaster in the cell: what it sees (hand tracks and the work as a cell knows it),
recording training data from simulated shifts, the forecaster the loop calls, its evaluation.

The network and its training are :mod:`forehand.forecasting.track_model` and
:mod:`forehand.forecasting.track_train` (torch, no cell); this package turns a cell into their
tensors and their outputs back into a :class:`~forehand.forecasting.forecast.HandForecast` with
workpiece occupancy.
"""
