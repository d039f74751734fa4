"""The + quadrotor: rotors on the body axes (x, y, -x, -y), rotor 1 (forward) clockwise."""
from sim.motion.frames import Frame, alternating, ring

FRAME = Frame("quad_plus", lambda arm_m: (ring(4, 0.0, arm_m), alternating(4)), "+ quadrotor")
