"""The simulated crowds by mode (``SimConfig.crowd``): ``"reactive"`` the social force model
(:class:`deepmotion.simulator.crowd.ReactiveCrowd` with ``CrowdConfig()``), ``"power_law"``
the same crowd with the time-to-collision term, tuned (``ReactiveCrowd`` with
``CROWD_MODELS["power_law"]``), ``"orca"`` ORCA (:class:`deepmotion.simulator.orca_crowd.OrcaCrowd`);
all on the same plan and rules. :func:`crowd_model_of` is each mode's parameters by default."""

from __future__ import annotations

from deepmotion.data.scene import Scene
from deepmotion.errors import DeepMotionError
from deepmotion.simulator.config import SimConfig
from deepmotion.simulator.constants import SIMULATED_CROWDS
from deepmotion.simulator.crowd import (
    CROWD_MODELS,
    CrowdConfig,
    CrowdPlan,
    ReactiveCrowd,
    SimulatedCrowd,
)
from deepmotion.simulator.orca_crowd import OrcaConfig, OrcaCrowd

# The interaction model (CrowdConfig.model) of each simulated crowd mode's parameters.
MODE_MODELS = {"reactive": "social_force", "power_law": "power_law", "orca": "social_force"}


def crowd_model_of(mode: str) -> CrowdConfig:
    """The crowd parameters of the simulated crowd ``mode`` when none are given: the tuned
    social force crowd (``"reactive"``; its rules also ORCA's, ``"orca"``: goals, leaving,
    speed caps), the tuned power-law crowd (``"power_law"``)."""
    if mode not in MODE_MODELS:
        raise DeepMotionError(
            f"a simulated crowd is one of {', '.join(SIMULATED_CROWDS)}, got {mode!r}"
        )
    return CROWD_MODELS[MODE_MODELS[mode]]


def new_crowd(
    mode: str,
    scene: Scene,
    plan: CrowdPlan,
    config: CrowdConfig,
    sim: SimConfig,
    orca: OrcaConfig | None = None,
) -> SimulatedCrowd:
    """The crowd of ``mode`` (one of :data:`SIMULATED_CROWDS`) on ``plan``; ``orca``: ORCA's
    settings (``mode="orca"`` only, default ``OrcaConfig()``). ``"power_law"`` takes
    parameters of that model (``CrowdConfig(model="power_law")``)."""
    if mode == "power_law" and config.model != "power_law":
        raise DeepMotionError(
            "the power_law crowd needs power-law parameters (CrowdConfig(model='power_law'), "
            f"e.g. CROWD_MODELS['power_law']), got model={config.model!r}"
        )
    if mode in ("reactive", "power_law"):
        return ReactiveCrowd(scene, plan, config, sim)
    if mode == "orca":
        return OrcaCrowd(scene, plan, config, sim, orca)
    raise DeepMotionError(
        f"a simulated crowd is one of {', '.join(SIMULATED_CROWDS)}, got {mode!r}"
    )
