"""scout_host: the host toolchain (`scout-host`)."""
