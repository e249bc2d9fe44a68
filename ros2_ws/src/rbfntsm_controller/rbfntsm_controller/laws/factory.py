"""Build a law from :class:`~rbfntsm_controller.params.ControllerParams`."""

from __future__ import annotations

from ..errors import InputError, ParameterError
from ..params import ControllerParams
from .base import ControlLaw
from .baselines import ComputedTorque, DynamicsModel, EffortPid, TimeDelayPd
from .rbfntsmstw import Rbfntsmstw
from .sliding import Ntsmc, SuperTwisting


def make_law(params: ControllerParams, *, law: str | None = None,
             model: DynamicsModel | None = None) -> ControlLaw:
    """The law ``law`` (default ``params.law``) with the gains of ``params``.

    ``model`` is needed by ``ctc`` only (computed torque uses the exact model).
    Raises ParameterError with the parameter's name when a value is invalid.
    """
    name = law or params.law
    if name != params.law:
        params = params.with_values({"law": name})
    limits = params["effort_limits"] or None
    tde = dict(mbar=params.mbar if params["mbar"] is not None else None,
               acceleration_filter=params["acceleration_filter"], effort_limits=limits)
    sliding = dict(lambda_=params["lambda"], gamma=params.gamma, **tde) \
        if params["lambda"] is not None else None
    try:
        if name == "ntsmc":
            return Ntsmc(k_sw=params["ntsmc.k_sw"], **sliding)
        if name == "stw":
            return SuperTwisting(alpha=params["stw.alpha"], beta=params["stw.beta"], **sliding)
        if name == "rbfntsmstw":
            section = {key.split(".", 1)[1]: value for key, value in params.values.items()
                       if key.startswith("rbfntsmstw.")}
            section["centre_range"] = tuple(section["centre_range"])
            return Rbfntsmstw(**section, **sliding)
        if name == "tdc":
            return TimeDelayPd(kp=params["tdc.kp"], kd=params["tdc.kd"], **tde)
        if name == "ctc":
            if model is None:
                raise ParameterError("law 'ctc' (computed torque) needs the robot model; "
                                     "it is available offline only")
            return ComputedTorque(model=model, kp=params["ctc.kp"], kd=params["ctc.kd"],
                                  effort_limits=limits)
        if name == "pid":
            return EffortPid(kp=params["pid.kp"], ki=params["pid.ki"], kd=params["pid.kd"],
                             k_ff=params["pid.k_ff"], i_clamp=params["pid.i_clamp"] or None,
                             effort_limits=limits)
    except InputError as exc:
        raise ParameterError(f"law '{name}': {exc}") from None
    raise ParameterError(f"unknown law {name!r}")
