"""Navigation: the error-state EKF (compiled loop, covariance steps, alignment, results)."""
