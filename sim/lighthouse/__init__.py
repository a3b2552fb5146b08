"""Lighthouse models for tests and simulation: pulse schedules (:mod:`.schedule`), OOTX
reference coder (:mod:`.ootx`), virtual lighthouse pair (:mod:`.vlh`), recording replayer
(:mod:`.replay`) and the Verilator harness (:mod:`.verilator`)."""
