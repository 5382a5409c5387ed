"""scout_hil: the firmware-in-the-loop simulator of the Scout robot.

bridge.Bridge drives the scout-bridge process (the firmware on a simulated ATmega2560);
servo, pot and plant model the servos, potentiometers and arms (dynamics from scout_model);
scout_model.Payload says what the arms carry; sim.HilSim closes the loop between them; `start()` (api.py) is the entry point for programs.
"""

from .api import HilRun, SimSerial, start
from scout_model.payload import Payload

from .bridge import Bridge, BridgeError, TickReply
from .pot import PotBank, PotParams, adc_counts
from .servo import ServoBank, ServoParams

__all__ = ["start", "HilRun", "SimSerial", "Bridge", "BridgeError", "TickReply", "PotBank", "PotParams", "adc_counts",
           "ServoBank", "ServoParams", "Payload"]
