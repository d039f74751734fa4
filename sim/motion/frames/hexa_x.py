"""The X hexarotor: six rotors every 60 degrees from 30, neighbours spinning opposite ways."""
from sim.motion.frames import Frame, alternating, ring

FRAME = Frame("hexa_x", lambda arm_m: (ring(6, 30.0, arm_m), alternating(6)), "X hexarotor")
