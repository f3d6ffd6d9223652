"""Shared fixtures. Simulations here are short: slow studies are marked `slow`."""

import os
from pathlib import Path

import pytest

from cobra_drake.config import ScenarioConfig, load_scenario

REPO_ROOT = Path(__file__).resolve().parents[1]

SCENARIOS = REPO_ROOT / "scenarios"

# Notebooks and examples read this to shorten their runs under test.
os.environ.setdefault("COBRA_DRAKE_TEST", "1")


@pytest.fixture(autouse=True, scope="session")
def fresh_caches():
    """Each session starts with the package's caches empty: mutmut forks its test runs
    from a process that already ran the suite, and a cached result would hide a mutant."""
    import sys

    for name, module in list(sys.modules.items()):
        if name.startswith("cobra_drake"):
            for value in list(vars(module).values()):
                if callable(getattr(value, "cache_clear", None)):
                    value.cache_clear()


@pytest.fixture
def paper_config() -> ScenarioConfig:
    """The paper scenario without recording or figures (tests shorten `duration`)."""
    config = load_scenario(SCENARIOS / "paper_tumble.yaml")
    config.output.recording = False
    config.output.figures = False
    return config


@pytest.fixture(scope="module")
def cobra():
    """The free COBRA plant and its tumbling posture (analysis.energy.cobra)."""
    from cobra_drake.analysis import energy

    return energy.cobra()


@pytest.fixture(scope="module")
def chain(cobra):
    """The generated symbolic full-chain programs of `cobra`."""
    from cobra_drake.analysis import energy

    return energy.generate_chain(cobra)


def twice_as_heavy():
    """The default robot with every module's mass and inertia doubled (same geometry)."""
    from cobra_drake.config import ModelConfig

    base = ModelConfig()
    return ModelConfig(
        head_mass=2 * base.head_mass,
        body_mass=2 * base.body_mass,
        tail_mass=2 * base.tail_mass,
        head_inertia=[2 * x for x in base.head_inertia],
        body_inertia=[2 * x for x in base.body_inertia],
        tail_inertia=[2 * x for x in base.tail_inertia],
    )
