"""scout_codegen: the emitters. A law from scout_model -> C and Python units, and the wire
contract's header (with the robot's calibration), written to build/gen at build time.

The model's public names stay importable from here too: user scripts were written against
`scout_codegen.load_robot`, `sdc`, `exact_sdre_gain` and `psa_law` before the model had a
package of its own (these are the same objects, not copies)."""
from scout_model import (Robot, RobotDescriptionError, exact_sdre_gain, load_robot, load_spec,
                         make_law, psa_law, sdc)

__all__ = ["Robot", "RobotDescriptionError", "exact_sdre_gain", "load_robot", "load_spec",
           "make_law", "psa_law", "sdc"]
