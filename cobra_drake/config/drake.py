"""The one place where a scenario maps onto Drake's own config structs."""

from pydrake.multibody.plant import MultibodyPlantConfig
from pydrake.systems.analysis import SimulatorConfig

from cobra_drake.config.schema import ScenarioConfig


def plant_config(config: ScenarioConfig) -> MultibodyPlantConfig:
    """The MultibodyPlantConfig a scenario asks for: discrete (SAP, `time_step`) or
    continuous (CENIC); Drake point or hydroelastic contact. Under the paper's ground
    law Drake computes no contact (the ground has no collision geometry)."""
    discrete = config.integrator.scheme == "discrete"
    return MultibodyPlantConfig(
        time_step=config.integrator.time_step if discrete else 0.0,
        discrete_contact_approximation=(
            config.integrator.discrete_contact_approximation if discrete else ""
        ),
        contact_model=(
            "hydroelastic_with_fallback" if config.contact.model == "hydroelastic" else "point"
        ),
    )


def simulator_config(config: ScenarioConfig) -> SimulatorConfig | None:
    """The SimulatorConfig a scenario asks for: CENIC with error control on a continuous
    plant; None (the Simulator as Drake makes it) on a discrete one, whose integrator
    only sees continuous state where `controller.ki` adds an integral."""
    if config.integrator.scheme == "cenic":
        return SimulatorConfig(
            integration_scheme="cenic",
            accuracy=config.integrator.accuracy,
            max_step_size=config.integrator.max_step,
            use_error_control=True,
        )
    return None
