"""scout_hil: the firmware-in-the-loop simulator of the Scout robot.

bridge.Bridge drives the scout-bridge process (the firmware on a simulated ATmega2560);
servo, pot and plant model the servos, potentiometers and arms (dynamics from scout_codegen);
sim.HilSim closes the loop between them; `start()` (api.py) is the entry point for programs.
"""

from .api import HilRun, SimSerial, start
from .bridge import Bridge, BridgeError, TickReply
from .pot import PotBank, PotParams, adc_counts
from .servo import ServoBank, ServoParams

__all__ = ["start", "HilRun", "SimSerial", "Bridge", "BridgeError", "TickReply", "PotBank", "PotParams", "adc_counts",
           "ServoBank", "ServoParams"]
