"""`cobra-drake model`: write the COBRA SDF."""

from pathlib import Path

from cobra_drake.cli.common import add_model_arguments


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "model",
        help="write the COBRA SDF from the model config",
        description="Writes the COBRA model (SDF with Drake extensions) generated from the "
        "paper's parameters, or from the `model:` group of a scenario.",
    )
    p.add_argument("--out", type=Path, required=True, help="SDF file to write")
    add_model_arguments(p)
    p.set_defaults(run=run_model)


def run_model(args) -> int:
    from cobra_drake.config import load_scenario
    from cobra_drake.robot.model import write_sdf
    from cobra_drake.robot.posture import hexagon_posture

    config = load_scenario(args.scenario, args.overrides)
    path = write_sdf(args.out, config.model)
    posture = hexagon_posture(config.model, config.posture.yaw_deg)
    print(
        f"wrote {path}; closed tumbling posture: closure error "
        f"{posture.position_error:.2e} m, {posture.angle_error:.2e} rad"
    )
    return 0
