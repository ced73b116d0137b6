"""Time-delay control (TDC): AFC-CA without the filter on its estimate, under its own name.

Source: K. Youcef-Toumi and O. Ito, "A time delay controller for systems with unknown dynamics",
ASME J. Dynamic Systems, Measurement and Control 112(1), 1990, pp. 133–142: with a constant
nominal inertia M̄ the control u_k = u_{k−1} + M̄(a_k − θ̈_{k−1}) cancels the unknown dynamics with
the values they had one sample earlier. Unfiltered AFC-CA (eq. 7–10 with Q̂ = Q') is the same law
with M̄ = IN = K_in·diag(H): T_k = IN·a_k − (IN·θ̈_{k−1} − T_{k−1}). No code is duplicated:
:class:`TimeDelayController` *is* :class:`controllers.afc.AFCCAController` with the filter off;
tests/test_controllers.py::test_afc_equals_time_delay_control checks the law term by term.
"""

from __future__ import annotations

import dataclasses

from controllers.afc import AFCCAController, AFCCAParams
from controllers.base import DEFAULT_BANDWIDTH, Gain

__all__ = ["TimeDelayController", "TimeDelayParams", "DEFAULT_TDC_K_IN"]

# K_in (= M̄ / diag(H)) picked by benchmarks/tuning/experiment.py (docs/results/tuning.json, "tdc"): the lowest
# ATE on the nominal robot in the paper's scenario among the K_in of a grid that stay stable,
# without a torque-limit cycle, on the nominal robot and on robots 20 % lighter and heavier.
# Without a filter the loop is stable only for small K_in (REPORT.md, filter study).
DEFAULT_TDC_K_IN = 0.1175


@dataclasses.dataclass(frozen=True)
class TimeDelayParams(AFCCAParams):
    """TDC parameters: AFC-CA's, with the filter off (``filter_tau`` must stay None).

    Attributes:
      k_in: M̄ = K_in·diag(H), the nominal inertia of the TDC law (kg·m² per axis), > 0.
      filter_tau: None (TDC has no filter; use :class:`AFCCAController` for one).
      bandwidth, kp, kd: the PD outer loop of eq. (2)–(4), λ = 30/s.
    """

    k_in: Gain = DEFAULT_TDC_K_IN
    filter_tau: None = None
    bandwidth: Gain = DEFAULT_BANDWIDTH
    kp: Gain | None = None
    kd: Gain | None = None

    def __post_init__(self) -> None:
        if self.filter_tau is not None:
            raise ValueError(f"filter_tau: time-delay control has no filter (got {self.filter_tau!r}); "
                             "use AFCCAController for a filtered estimate")
        super().__post_init__()


class TimeDelayController(AFCCAController):
    """Time-delay control = :class:`AFCCAController` with ``filter_tau=None`` (see the module doc).

    Sensors: the accelerometers (θ̈ of the last step) and the current sensors (T of the last
    step), as AFC-CA; encoders for the outer loop.
    """

    params_type = TimeDelayParams
