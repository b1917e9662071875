"""Estimation: sensor frames -> `VehicleEstimate` behind the `Estimator` interface."""
