"""Type stubs of the compiled half of gelcollapse (python/src/lib.rs). Use the functions of the
gelcollapse package itself; these take a case as JSON and return JSON text or raw dicts."""

from typing import Any, Dict, List, Optional, Tuple

def version() -> str: ...
def default_cache() -> Optional[str]: ...
def check_case(case: str) -> Tuple[str, List[Tuple[str, str, str]]]: ...
def run(
    case: str,
    solver: Optional[str] = ...,
    t_end: Optional[float] = ...,
    times: Optional[List[float]] = ...,
    log_times: Optional[bool] = ...,
    rtol: Optional[float] = ...,
    atol: Optional[float] = ...,
    cfl: Optional[float] = ...,
    dt: Optional[float] = ...,
    max_steps: Optional[int] = ...,
    allow_large_output: bool = ...,
) -> Dict[str, Any]: ...
def converge(
    case: str,
    cells: Optional[List[int]] = ...,
    t_end: Optional[float] = ...,
    times: Optional[List[float]] = ...,
    solver: Optional[str] = ...,
    rtol: Optional[float] = ...,
    atol: Optional[float] = ...,
    assumed_order: Optional[float] = ...,
    jobs: Optional[int] = ...,
) -> str: ...
def validate(
    case: str,
    cfl: Optional[List[float]] = ...,
    dt: Optional[List[float]] = ...,
    t_end: Optional[float] = ...,
    times: Optional[List[float]] = ...,
    rtol: Optional[float] = ...,
    atol: Optional[float] = ...,
    tol: Optional[float] = ...,
    spatial: bool = ...,
) -> str: ...
def compare(
    case: str,
    t: List[float],
    h: List[float],
    profiles: Optional[List[List[float]]] = ...,
    profile_times: Optional[List[float]] = ...,
    delay_time: Optional[float] = ...,
    reference_cells: Optional[List[int]] = ...,
    reference_transport: Optional[str] = ...,
    solver: Optional[str] = ...,
    rtol: Optional[float] = ...,
    max_times: Optional[int] = ...,
    cache: Optional[str] = ...,
    jobs: Optional[int] = ...,
) -> str: ...
