"""How things move: timing (ruckig, blends, fillets), the kinematic rollout and the simulated quadrotor
(vehicle, controller, wind, flight)."""

__all__ = ["trajectory", "blend", "fillet", "rollout", "vehicle", "control", "wind", "flight",
           "frames"]
