"""Momentum observers (cobra_drake/systems/*_observer.py, station/observers.py): physics,
wiring and errors."""

import math

import numpy as np
import pytest
from pydrake.common.value import Value
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce_, MultibodyPlant
from pydrake.systems.analysis import Simulator
from pydrake.systems.controllers import PidController
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput, Saturation

from cobra_drake.analysis import observer_metrics as OM
from cobra_drake.config import load_scenario
from cobra_drake.errors import ConfigError
from cobra_drake.robot.plant import add_cobra, cobra_parts
from cobra_drake.robot.posture import hexagon_posture
from cobra_drake.robot.state_kinematics import state_kinematics
from cobra_drake.run.runner import Run, run_scenario
from cobra_drake.run.timeseries import timeseries
from cobra_drake.systems import centroidal_observer as OB
from cobra_drake.systems import plant_dynamics as PD
from cobra_drake.systems.force_sum import ForceList
from cobra_drake.systems.generalized_observer import GeneralizedMomentumObserver

SCENARIO = OM.__file__.rsplit("cobra_drake", 1)[0] + "scenarios/paper_tumble.yaml"


def _airborne(
    overrides=(), duration=0.12, force=None, module="L05", latched=True, joint_offset_deg=0.0
):
    """The tumbling diagram with the loop spinning 20 m above the ground (no contact);
    unlatched, the joints start `joint_offset_deg` off the posture so the controller
    works hard (latched they cannot: the loop must start closed). An optional constant
    `force` (N, world) acts on `module`'s CoM through the diagram's external_forces
    input, unknown to the observer. Returns (config, parts, observer, state and torque
    logs)."""
    config = load_scenario(
        SCENARIO,
        [
            "initial.gap=20",
            "initial.spin_rate=6",
            "initial.rolling=false",
            "observer.generalized=false",
            "observer.after_run=false",  # the observer as a system: its log and ports
            "output.recording=false",
            f"initial.latched={latched}",
            *overrides,
        ],
    )
    run = Run(config)
    parts, root = run.station, run.root
    plant_context = parts.plant.GetMyMutableContextFromRoot(root)
    bodies, joints = cobra_parts(parts.plant, parts.instance)
    for k, joint in enumerate(joints):
        joint.set_angle(
            plant_context,
            joint.get_angle(plant_context) + math.radians(joint_offset_deg) * (-1) ** k,
        )
    forces = []
    if force is not None:
        applied = ExternallyAppliedSpatialForce_[float]()
        applied.body_index = parts.plant.GetBodyByName(module, parts.instance).index()
        applied.p_BoBq_B = np.zeros(3)
        applied.F_Bq_W = SpatialForce(np.zeros(3), np.asarray(force, float))
        forces.append(applied)
    parts.diagram.GetInputPort("external_forces").FixValue(root, Value[ForceList](forces))
    assert run.advance(duration) == "finished"
    log = parts.diagram.GetSubsystemByName("observer_log").FindLog(root)
    state = parts.diagram.GetSubsystemByName("state_log").FindLog(root)
    torque = parts.diagram.GetSubsystemByName("torque_log").FindLog(root)
    return config, parts, log, state, torque


def _points(parts, x_log, module):
    """`module`'s CoM at each logged state, m."""
    plant, context = parts.plant, parts.plant.CreateDefaultContext()
    body = plant.GetBodyByName(module, parts.instance)
    out = []
    for x in x_log.T:
        plant.SetPositionsAndVelocities(context, x)
        out.append(plant.EvalBodyPoseInWorld(context, body).translation())
    return np.array(out)


def _moment_about_com(parts, x_log, force, module):
    """(p_module - p_com) x force at each logged state, N m."""
    plant, context = parts.plant, parts.plant.CreateDefaultContext()
    body = plant.GetBodyByName(module, parts.instance)
    out = []
    for x in x_log.T:
        plant.SetPositionsAndVelocities(context, x)
        p_cm = plant.CalcCenterOfMassPositionInWorld(context, [parts.instance])
        out.append(np.cross(plant.EvalBodyPoseInWorld(context, body).translation() - p_cm, force))
    return np.array(out)


@pytest.mark.parametrize(
    "latched,kp,kd,offset",
    [(True, 60.0, 1.5, 0.0), (False, 20.0, 0.5, 15.0), (False, 300.0, 8.0, 15.0)],
)
def test_constant_force_on_free_floating_robot_is_recovered_whatever_the_gains(
    latched, kp, kd, offset
):
    """A known constant force on the spinning robot in free fall is recovered, force
    and moment about the CoM: latched (weld forces and the joints' holding torques are
    internal) and unlatched with the posture controller, at low and high gains,
    pulling the joints back from 15 deg off (the torques are internal)."""
    force = np.array([4.0, -3.0, 6.0])
    config, parts, log, state, torque = _airborne(
        [f"controller.kp={kp}", f"controller.kd={kd}"],
        force=force,
        latched=latched,
        joint_offset_deg=offset,
    )
    assert np.abs(torque.data()).max() > (0.05 if latched else 2.0)  # internal torques
    settled = log.sample_times() > 30.0 / config.observer.gain  # transient e^-30
    est = log.data()[:, settled]
    assert config.observer.rate * config.integrator.time_step == 1.0  # the discrete form
    assert np.abs(est[OB.FORCE] - force[:, None]).max() < 1e-6 * np.linalg.norm(force)
    # The plant applies the force where the module was at the start of each step; the
    # expected moment uses where it is at the end (a few mm away).
    moment = _moment_about_com(parts, state.data()[:, settled], force, "L05")
    assert np.abs(moment).max() > 0.5  # the moment arm is not trivial
    assert np.abs(est[OB.MOMENT].T - moment).max() < 0.01 * np.abs(moment).max()
    # The force has a normal component, so the observer takes it for contact: its
    # centre of pressure is where the force's line of action meets the ground plane.
    n = parts.X_WG.rotation().col(2)
    p_app = _points(parts, state.data()[:, settled], "L05")
    expected = p_app - np.outer(p_app @ n / (force @ n), force)
    com, _, _, centres, _, axes, _ = state_kinematics(
        parts.plant, parts.instance, state.data()[:, settled]
    )
    observer = parts.diagram.GetSubsystemByName("centroidal_observer")
    cop, _ = observer.estimates_from(est.T, com, centres, axes)
    assert np.abs(cop - expected).max() < 0.05 * np.linalg.norm(p_app - expected, axis=1).min()


def test_told_kick_is_left_out_and_untold_kick_is_estimated():
    kick = [
        "kicks=[{start: 0.02, duration: 0.06, magnitude: 8.0, shape: constant, "
        "direction: [0, 1, 0], module: L03}]"
    ]
    _, _, told, _, _ = _airborne(kick)
    _, _, untold, _, _ = _airborne(kick + ["observer.told_kicks=false"])
    t = told.sample_times()
    during = (t > 0.03) & (t < 0.08)
    assert np.abs(told.data()[OB.FORCE][:, during]).max() < 0.1
    np.testing.assert_allclose(
        untold.data()[OB.FORCE][:, during].T, [[0, 8.0, 0]] * during.sum(), atol=0.1
    )


def _open_chain(tau_ext, time_step, rate, duration=0.06):
    """COBRA unlatched, floating under gravity, spinning, joints held by PID from 15 deg
    off the hexagon; a constant generalised force `tau_ext` on the plant (discrete with
    `time_step` > 0, else continuous, integrated to 1e-7 accuracy). Returns the plant,
    the observer, and the state and estimate logs."""
    builder = DiagramBuilder()
    plant = builder.AddSystem(MultibodyPlant(time_step))
    instance = add_cobra(plant)
    plant.Finalize()
    _, joints = cobra_parts(plant, instance)
    q0 = np.array(hexagon_posture().q)
    idx = [j.index() for j in joints]
    source = builder.AddSystem(ConstantVectorSource(np.concatenate([q0, np.zeros(11)])))
    pid = builder.AddSystem(
        PidController(
            plant.MakeStateSelectorMatrix(idx),
            plant.MakeActuatorSelectorMatrix(idx),
            np.full(11, 60.0),
            np.zeros(11),
            np.full(11, 1.5),
        )
    )
    builder.Connect(plant.get_state_output_port(), pid.get_input_port_estimated_state())
    builder.Connect(source.get_output_port(), pid.get_input_port_desired_state())
    # The plant clamps actuation at the effort limit: saturate first, as the diagram does.
    limit = builder.AddSystem(Saturation(np.full(11, -10.6), np.full(11, 10.6)))
    builder.Connect(pid.get_output_port_control(), limit.get_input_port())
    builder.Connect(limit.get_output_port(), plant.get_actuation_input_port())
    tau = builder.AddSystem(ConstantVectorSource(tau_ext))
    builder.Connect(tau.get_output_port(), plant.get_applied_generalized_force_input_port())
    gm = builder.AddSystem(
        GeneralizedMomentumObserver(plant, gain=3000.0, rate=rate, time_step=time_step)
    )
    builder.Connect(plant.get_state_output_port(), gm.GetInputPort("state"))
    builder.Connect(limit.get_output_port(), gm.GetInputPort("actuation"))
    est = LogVectorOutput(gm.get_output_port(), builder, 1.0 / rate)
    xlog = LogVectorOutput(plant.get_state_output_port(), builder, 1.0 / rate)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    if time_step == 0:
        simulator.get_mutable_integrator().set_target_accuracy(1e-7)
    root = simulator.get_mutable_context()
    context = plant.GetMyMutableContextFromRoot(root)
    for k, joint in enumerate(joints):
        joint.set_angle(context, q0[k] + math.radians(15.0) * (-1) ** k)
        joint.set_angular_rate(context, 2.0 * (-1) ** k)
    base = plant.GetBodyByName("L01", instance)
    from pydrake.multibody.math import SpatialVelocity

    plant.SetFreeBodySpatialVelocity(
        context, base, SpatialVelocity([1.0, 5.0, -2.0], [0.5, 0, 1.0])
    )
    simulator.Initialize()
    simulator.AdvanceTo(duration)
    return plant, gm, xlog.FindLog(root), est.FindLog(root)


@pytest.mark.parametrize("time_step,rate,tolerance", [(1e-3, 1000.0, 1e-6), (0.0, 10000.0, 0.03)])
def test_open_chain_residual_observer_recovers_a_known_generalized_force(
    time_step, rate, tolerance
):
    """The joint-space observer recovers a constant generalised force on the swinging,
    spinning open chain: exactly (discrete form) on the 1 ms SAP plant; within 3 % in
    the De Luca form (with C^T v) on a continuous plant, whose error is the zero-order
    hold of the known torques over the 0.1 ms period (it shrinks with the period)."""
    rng = np.random.default_rng(3)
    tau_ext = np.concatenate([rng.normal(0, 0.5, 3), rng.normal(0, 3.0, 3), rng.normal(0, 0.8, 11)])
    plant, gm, xlog, est = _open_chain(tau_ext, time_step, rate)
    assert gm.discrete_form == (time_step > 0)
    settled = est.sample_times() > 0.01
    err = np.abs(est.data()[:, settled] - tau_ext[:, None]).max()
    assert err < tolerance * np.abs(tau_ext).max()
    if time_step == 0:
        # The C^T v term matters here: had the observer used C v (Drake's bias term),
        # the estimate would be off by C^T v - C v, far beyond the error above.
        context, scratch = plant.CreateDefaultContext(), plant.CreateDefaultContext()
        gap = []
        for x in xlog.data()[:, settled].T:
            plant.SetPositionsAndVelocities(context, x)
            ctv = PD.coriolis_transpose_times_v(plant, context, scratch)
            gap.append(np.abs(ctv - plant.CalcBiasTerm(context)).max())
        assert min(gap) > 10 * err


def test_coriolis_transpose_term_matches_autodiff_and_the_christoffel_identity():
    """dM/dt v by central differences equals AutoDiffXd's; for each joint coordinate
    (q_i with v_i = qdot_i), (C^T v)_i = 1/2 v^T (dM/dq_i) v."""
    plant = MultibodyPlant(0.0)
    add_cobra(plant)
    plant.Finalize()
    context, scratch = plant.CreateDefaultContext(), plant.CreateDefaultContext()
    rng = np.random.default_rng(7)
    q = plant.GetPositions(context)
    q[:4] = rng.normal(size=4)
    q[:4] /= np.linalg.norm(q[:4])
    q[7:] = rng.uniform(-1, 1, 11)
    plant.SetPositions(context, q)
    v = rng.normal(0, 2.0, plant.num_velocities())
    plant.SetVelocities(context, v)
    fd = PD.mdot_times_v(plant, context, scratch)
    exact = PD.mdot_times_v_autodiff(plant, context)
    np.testing.assert_allclose(fd, exact, rtol=0, atol=1e-6 * np.abs(exact).max())
    ctv = PD.coriolis_transpose_times_v(plant, context, scratch)
    h = 1e-6
    for i in range(11):
        qp, qm = q.copy(), q.copy()
        qp[7 + i] += h
        qm[7 + i] -= h
        plant.SetPositions(scratch, qp)
        Mp = plant.CalcMassMatrix(scratch)
        plant.SetPositions(scratch, qm)
        Mm = plant.CalcMassMatrix(scratch)
        christoffel = 0.5 * v @ ((Mp - Mm) / (2 * h)) @ v
        assert ctv[6 + i] == pytest.approx(christoffel, rel=1e-5, abs=1e-7)
    assert np.abs(ctv[3:6]).max() < 1e-6  # base translation: linear momentum is conserved
    assert np.abs(ctv - plant.CalcBiasTerm(context)).max() > 0.1  # C^T v is not C v


def test_paper_scenario_meets_the_targets_and_controller_gains_do_not_matter(paper_config):
    """1 s of the paper's tumble (three contact periods with hard impacts), at the
    default gains and with a softer posture controller: the contact estimate meets the
    issue's targets either way (the trajectories differ; the accuracy does not)."""
    results = []
    for kp in (60.0, 30.0):
        paper_config.duration = 1.0
        paper_config.controller.kp = kp
        result = run_scenario(paper_config, record=False)
        assert result.error is None
        n = result.station.X_WG.rotation().col(2)
        m = OM.contact_metrics(result.timeseries, n, paper_config.observer.contact_threshold)
        assert m["contact_samples"] > 500
        assert m["force_rel_rms"] < 0.10
        assert m["cop_error_median"] < 1e-3  # m (0.10 to 0.12 mm measured; the target 2 cm)
        assert m["module_correct_single_side"] >= 0.90
        results.append(m)
    assert abs(results[0]["force_rel_rms"] - results[1]["force_rel_rms"]) < 0.05
    df = result.timeseries
    for col in (
        "est_grf_z",
        "est_moment_y",
        "est_cop_x",
        "est_contact_module",
        "true_moment_y",
        "true_contact_module",
        "gm_est_J01_w",
        "gm_true_J01_w",
    ):
        assert col in df.columns


def test_noise_is_seeded_and_costs_accuracy(paper_config):
    paper_config.duration = 0.4
    runs = {}
    for key, sets in {
        "clean": {},
        "noisy": {"noise_velocity": 2e-3},
        "again": {"noise_velocity": 2e-3},
    }.items():
        for name, value in sets.items():
            setattr(paper_config.observer, name, value)
        df = run_scenario(paper_config, record=False).timeseries
        runs[key] = df
    np.testing.assert_array_equal(runs["noisy"]["est_grf_z"], runs["again"]["est_grf_z"])
    # The physics is the same; only what the observer sees differs.
    np.testing.assert_array_equal(runs["noisy"]["grf_z"], runs["clean"]["grf_z"])
    n = np.array([math.sin(math.radians(10)), 0, math.cos(math.radians(10))])
    clean = OM.contact_metrics(runs["clean"], n)["force_rel_rms"]
    noisy = OM.contact_metrics(runs["noisy"], n)["force_rel_rms"]
    assert noisy > 2 * clean


@pytest.mark.parametrize("noise_position", [0.0, 1e-3])
def test_logged_centre_of_pressure_and_module_are_the_observers_outputs(
    paper_config, noise_position
):
    """The table's est_cop and est_contact_module, computed after the run from the
    logged wrench and the state the observer saw, equal what the observer's `estimate`
    port gives online at the same instant (noisy state included)."""
    paper_config.duration = 0.29  # ends during a vertex impact, in contact
    paper_config.observer.noise_position = noise_position
    paper_config.observer.after_run = False  # the observer as a system, with its ports
    run = Run(paper_config)
    run.advance(paper_config.duration)
    parts, root = run.station, run.root
    observer = parts.diagram.GetSubsystemByName("centroidal_observer")
    online = observer.GetOutputPort("estimate").Eval(observer.GetMyContextFromRoot(root))
    last = timeseries(parts, root).iloc[-1]
    assert last["t"] == pytest.approx(paper_config.duration)
    assert online[OB.MODULE] > 0 and last["est_contact_module"] == online[OB.MODULE]
    np.testing.assert_allclose([last[f"est_grf_{a}"] for a in "xyz"], online[OB.FORCE])
    np.testing.assert_allclose([last[f"est_cop_{a}"] for a in "xyz"], online[OB.COP], atol=1e-12)


def test_observer_can_be_switched_off(paper_config):
    paper_config.duration = 0.05
    paper_config.observer.enabled = False
    result = run_scenario(paper_config, record=False)
    assert not result.station.diagram.HasSubsystemNamed("centroidal_observer")
    assert not any(c.startswith(("est_", "gm_")) for c in result.timeseries.columns)


@pytest.mark.parametrize(
    "field,value,message",
    [
        ("gain", 0, "observer.gain: must be > 0"),
        ("gain", -5, "observer.gain: must be > 0"),
        ("rate", 0, "observer.rate: must be > 0"),
        ("rate", 300, "observer.rate: the period"),  # with match_plant_step off, below
        ("noise_velocity", -1, "observer.noise_velocity: must be >= 0"),
        ("contact_threshold", 0, "observer.contact_threshold: must be > 0"),
    ],
)
def test_bad_observer_settings_are_one_line_errors(field, value, message):
    with pytest.raises(ConfigError, match=message.replace(".", r"\.")):
        load_scenario(SCENARIO, [f"observer.{field}={value}", "observer.match_plant_step=false"])


def test_observer_follows_a_changed_plant_step():
    config = load_scenario(SCENARIO, ["integrator.time_step=2e-3"])
    assert config.observer.update_rate(config.integrator) == pytest.approx(500.0)


def test_observer_systems_reject_bad_gain_and_rate():
    plant = MultibodyPlant(1e-3)
    add_cobra(plant)
    plant.Finalize()
    with pytest.raises(ConfigError, match="gain"):
        GeneralizedMomentumObserver(plant, gain=0.0, rate=1000.0)
    with pytest.raises(ConfigError, match="rate"):
        GeneralizedMomentumObserver(plant, gain=100.0, rate=0.0)


def test_observe_command_writes_metrics(tmp_path):
    import json

    from cobra_drake.cli.main import main

    out = tmp_path / "obs"
    assert main(["observe", SCENARIO, "--out", str(out), "--set", "duration=0.6"]) == 0
    metrics = json.loads((out / "observer_metrics.json").read_text())
    assert metrics["contact"]["force_rel_rms"] < 0.10
    assert 0 <= metrics["contact"]["module_correct"] <= 1
    assert "est_grf_x" in (out / "timeseries.csv").read_text().splitlines()[0]


@pytest.mark.parametrize(
    "overrides",
    [
        [],
        ["observer.noise_position=1e-4", "observer.noise_velocity=1e-3"],
        ["kicks=[{start: 0.1, duration: 0.05, magnitude: 30.0}]"],
        ["kicks=[{start: 0.1, duration: 0.05, magnitude: 30.0}]", "observer.told_kicks=false"],
        ["output.log_period=0.005"],
        ["output.log_period=0.0005"],  # finer than the step: the systems, online
    ],
)
def test_estimates_after_the_run_are_the_observers_online(overrides):
    """The estimates computed after the run from the logged states (observer.after_run,
    the default) are those of the observers as systems in the diagram, column by
    column, to round-off (1e-10 of the column's largest value): with contact, sensor
    noise, a told and an untold kick, and logs coarser than the plant step (finer
    logs keep the systems: between updates an estimate depends on the time since the
    last)."""
    tables = {}
    finer = "output.log_period=0.0005" in overrides
    for after_run in (True, False):
        config = load_scenario(SCENARIO, ["duration=0.4", "output.recording=false", *overrides])
        config.observer.after_run = after_run
        result = run_scenario(config, record=False)
        used = after_run and not finer
        assert result.station.addon("observers").after_run == used
        assert result.station.diagram.HasSubsystemNamed("centroidal_observer") != used
        tables[after_run] = result.timeseries
    fast, online = tables[True], tables[False]
    columns = [c for c in online.columns if c.startswith(("est_", "gm_est_"))]
    assert len(columns) == 10 + 17 and list(fast.columns) == list(online.columns)
    for c in columns:
        a, b = fast[c].to_numpy(float), online[c].to_numpy(float)
        np.testing.assert_array_equal(np.isnan(a), np.isnan(b), err_msg=c)
        scale = np.nanmax(np.abs(b)) if np.isfinite(b).any() else 0.0
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-10 * scale + 1e-12, err_msg=c)
    assert fast["est_grf_z"].abs().max() > 10  # there was contact to estimate


def test_the_continuous_form_also_leaves_a_told_kick_out():
    """The observer's continuous form (here sampling every 2nd plant step, so not the
    discrete form) subtracts a told kick's force and its moment about the CoM as the
    discrete form does: airborne, told, the estimate stays near zero; untold, it is the
    kick (within the continuous form's O(time step) error on a discrete plant)."""
    kick = [
        "kicks=[{start: 0.02, duration: 0.06, magnitude: 8.0, shape: constant, "
        "direction: [0, 1, 0], module: L03}]",
        "observer.match_plant_step=false",
        "observer.rate=500",
    ]
    _, parts, told, _, _ = _airborne(kick)
    assert not parts.diagram.GetSubsystemByName("centroidal_observer").discrete_form
    _, _, untold, _, _ = _airborne(kick + ["observer.told_kicks=false"])
    t = told.sample_times()
    during = (t > 0.03) & (t < 0.08)
    assert np.abs(told.data()[OB.FORCE][:, during]).max() < 0.2
    assert np.abs(told.data()[OB.MOMENT][:, during]).max() < 0.2
    np.testing.assert_allclose(
        untold.data()[OB.FORCE][:, during].T, [[0, 8.0, 0]] * during.sum(), atol=0.2
    )
    assert np.abs(untold.data()[OB.MOMENT][:, during]).max() > 1.0  # the kick's moment


def test_centre_of_pressure_and_module_ports_match_drakes_contacts(paper_config):
    """The `center_of_pressure` and `contact_module` ports, during a vertex impact,
    against Drake's own point-contact results at the same instant: the centre of
    pressure is within 1 cm of the normal-force-weighted mean of Drake's contact points
    (1.5 mm measured), the module is the body of Drake's contact point nearest it."""
    from cobra_drake.robot.model import MODULE_NAMES

    paper_config.duration = 0.29  # ends during a vertex impact, in contact
    paper_config.observer.after_run = False  # the observer as a system, with its ports
    run = Run(paper_config)
    run.advance(paper_config.duration)
    parts, root = run.station, run.root
    observer = parts.diagram.GetSubsystemByName("centroidal_observer")
    context = observer.GetMyContextFromRoot(root)
    plant = parts.plant
    contacts = plant.get_contact_results_output_port().Eval(plant.GetMyContextFromRoot(root))
    n = parts.X_WG.rotation().col(2)
    touching, points, weights = [], [], []
    for i in range(contacts.num_point_pair_contacts()):
        info = contacts.point_pair_contact_info(i)
        for body in (plant.get_body(info.bodyA_index()), plant.get_body(info.bodyB_index())):
            if body.name() in MODULE_NAMES:
                touching.append(MODULE_NAMES.index(body.name()) + 1)
        points.append(info.contact_point())
        weights.append(abs(info.contact_force() @ n))
    assert touching and len(touching) == len(points)  # in contact, each with the ground
    cop = observer.GetOutputPort("center_of_pressure").Eval(context)
    drake_cop = np.average(points, axis=0, weights=weights)
    assert np.linalg.norm(cop - drake_cop) < 0.01, (cop, drake_cop)
    # The module: the one whose Drake contact point is nearest that centre of pressure.
    gaps = np.linalg.norm(np.array(points) - drake_cop, axis=1)
    module = observer.GetOutputPort("contact_module").Eval(context)
    assert module.shape == (1,) and int(module[0]) == touching[int(np.argmin(gaps))]
