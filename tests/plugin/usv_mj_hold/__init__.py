"""``hold_pd``: a PD law on the tracking error, as a third-party controller kind.

tau = M R^T (eta_d'' - kp e1 - kd e2 - Delta_hat), e1 = eta - eta_d, e2 = eta' - eta_d'. Importing
this module registers the kind; usv-mj imports it through the ``usv_mj.controllers`` entry point.
"""
from usv_mj.controllers.common import Controller, saturate, tracking_errors
from usv_mj.registry import CONTROLLERS
from usv_mj.specs import field, spec


class HoldPD(Controller):
    name = "hold_pd"

    def __init__(self, s, *, dt, params, n):
        super().__init__(dt=dt, params=params, n=n, tau_max=s.tau_max)
        self.kp, self.kd = s.kp, s.kd

    def compute(self, t, eta, nu, ref, delta_hat):
        e1, e2, cs = tracking_errors(eta, nu, ref)
        return saturate(self.input_map.force(cs, ref[:, 2] - self.kp * e1 - self.kd * e2 - delta_hat), self.tau_max)


@CONTROLLERS.register("hold_pd", build=lambda s, *, dt, params, n: HoldPD(s, dt=dt, params=params, n=n))
@spec
class HoldPDSpec:
    """PD on the tracking error (a plugin's controller)."""

    kp: float = field(1.0, unit="1/s^2", gt=0, doc="position gain")
    kd: float = field(2.0, unit="1/s", gt=0, doc="velocity gain")
    tau_max: tuple[float, float, float] | None = field(None, unit="N, N, N m", gt=0, doc="per-axis saturation")
