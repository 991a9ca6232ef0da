"""State estimation: mo-cap pose + IMU fused into position, velocity, attitude and body rate.

See ``README.md`` in this folder for the interface.
"""

from quad_control.estimation.estimator import EstimateState, Estimator, EstimatorParams

__all__ = ["EstimateState", "Estimator", "EstimatorParams"]
