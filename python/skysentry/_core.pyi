# Hand-written stub of the native module, checked against the built module by
# `python -m mypy.stubtest skysentry._core` in CI. Keep signatures in sync with the
# `#[pyo3(signature = ...)]` attributes in crates/skysentry-py/src/*.rs.
# Sections: detection (detect.rs), decision (decide.rs), simulation (sim.rs).

__version__: str

# --- detection (crates/skysentry-py/src/detect.rs) ---

from typing import final

import numpy as np
import numpy.typing as npt

_Peak = tuple[int, int]
_Patch = tuple[list[tuple[int, int]], list[float]]

def morphology(image: npt.NDArray[np.generic], *, se: str = "rect:5", polarity: str = "dark") -> npt.NDArray[np.float32]: ...
def structuring_element(se: str) -> npt.NDArray[np.bool_]: ...

@final
class HmmFilter:
    def __new__(
        cls,
        height: int,
        width: int,
        *,
        patches: list[_Patch],
        p_enter: float,
        p_exit: float,
        scale: float = 1.0,
        mask: npt.NDArray[np.bool_] | None = None,
    ) -> HmmFilter: ...
    def step(self, y: npt.NDArray[np.float32]) -> list[tuple[float, _Peak, float, _Peak, float]]: ...
    def reset(self) -> None: ...
    def posterior(self, index: int = 0) -> npt.NDArray[np.float32]: ...
    def log_out(self, index: int = 0) -> float: ...
    @property
    def n_filters(self) -> int: ...

@final
class Detector:
    def __new__(
        cls,
        height: int,
        width: int,
        *,
        polarity: str,
        se: str,
        patches: list[_Patch],
        p_enter: float,
        p_exit: float,
        scale: float = 1.0,
        thresholds: dict[str, float] | None = None,
        mask: npt.NDArray[np.bool_] | None = None,
    ) -> Detector: ...
    def step(
        self, frame: npt.NDArray[np.generic]
    ) -> tuple[int, float, _Peak, float, _Peak, float, float, _Peak, list[tuple[str, int, int, float]]]: ...
    def reset(self) -> None: ...
    def posterior(self, index: int = 0) -> npt.NDArray[np.float32]: ...
    def log_out(self, index: int = 0) -> float: ...
    def morphology_output(self) -> npt.NDArray[np.float32]: ...
    @property
    def frame_index(self) -> int: ...
    @property
    def n_filters(self) -> int: ...

# --- decision (crates/skysentry-py/src/decide.rs) ---

# --- simulation (crates/skysentry-py/src/sim.rs) ---
