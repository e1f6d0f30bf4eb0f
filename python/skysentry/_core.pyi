# Hand-written stub of the native module, checked against the built module by
# `python -m mypy.stubtest skysentry._core` in CI. Keep signatures in sync with the
# `#[pyo3(signature = ...)]` attributes in crates/skysentry-py/src/*.rs.
# Sections: detection (detect.rs), decision (decide.rs), simulation (sim.rs).

__version__: str

# --- detection (crates/skysentry-py/src/detect.rs) ---

# --- decision (crates/skysentry-py/src/decide.rs) ---

# --- simulation (crates/skysentry-py/src/sim.rs) ---
