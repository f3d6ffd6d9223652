"""Typed scenario configs: the schema (`schema`), loading and overrides (`loading`), and
the mapping onto Drake's config structs (`drake`). The common names are here too."""

from cobra_drake.config.loading import (
    apply_override,
    check_tree,
    config_from_tree,
    dump_scenario,
    load_scenario,
    read_tree,
)
from cobra_drake.config.schema import (
    CONTACT_MODELS,
    MANEUVER_COMMANDS,
    MANEUVER_MODES,
    ContactConfig,
    ControllerConfig,
    EnvironmentConfig,
    InitialConfig,
    IntegratorConfig,
    KickConfig,
    LimitsConfig,
    ManeuverCommand,
    ManeuverConfig,
    ModelConfig,
    ObserverConfig,
    OutputConfig,
    PaperGroundConfig,
    PostureConfig,
    ScenarioConfig,
    ToppleConfig,
)

__all__ = [
    "CONTACT_MODELS", "MANEUVER_COMMANDS", "MANEUVER_MODES", "ContactConfig",
    "ControllerConfig", "EnvironmentConfig", "InitialConfig", "IntegratorConfig",
    "KickConfig", "LimitsConfig", "ManeuverCommand", "ManeuverConfig", "ModelConfig",
    "ObserverConfig", "OutputConfig", "PaperGroundConfig", "PostureConfig", "ScenarioConfig",
    "ToppleConfig", "apply_override", "check_tree", "config_from_tree", "dump_scenario",
    "load_scenario", "read_tree",
]
