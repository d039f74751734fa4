"""The X quadrotor (the Crazyflie 2.x): rotors at 45, 135, 225 and 315 degrees, rotor 1 clockwise."""
from sim.motion.frames import Frame, alternating, ring

FRAME = Frame("quad_x", lambda arm_m: (ring(4, 45.0, arm_m), alternating(4)), "X quadrotor")
