"""`scout-host jog`: live Cartesian setpoints from the keyboard, streamed into the firmware's
queue (cli.py the command, loop.py the stream and its horizon, stepper.py the IK and limits,
keys.py the key sources)."""
