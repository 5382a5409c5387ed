"""`scout-host calibrate`: pot gain and offset, servo stiffness and (--damping) damping per
joint. command.py measures (the method in its docstring), poses.py says where the arms go,
fit.py fits, report.py writes and prints."""
from .command import register

__all__ = ["register"]
