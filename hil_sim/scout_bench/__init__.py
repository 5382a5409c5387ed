"""scout_bench: the measurements. Scripted runs of the real firmware on the simulated robot
through scout-host's own link (experiment), the benches behind `make bench` (hil, law_bench,
update_rate, profile) and the robustness drivers behind `make robustness` (robustness/)."""
