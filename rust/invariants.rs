//! The physics invariants of MODEL.md §5 and the accuracy checks of the integrators,
//! run on the full model. Each is written so that a frame, sign or inertia error fails it.

use crate::aero::{AeroModel, WingFlowInput};
use crate::config::ModelConfig;
use crate::disturbance::WindField;
use crate::dynamics::tests::{
    assert_matches_reference, every_constraint, loaded_inputs, tight, tumbling_state,
};
use crate::dynamics::{Constraint, Dof, ExternalInputs, Model, WingFrame};
use crate::integrate::AdaptiveOptions;
use crate::kinematics::{KinematicsConfig, KinematicsTarget, WingModifiers};
use crate::math::quat_to_matrix;
use crate::sim::Simulator;
use crate::state::{State, STATE_LEN};
use nalgebra::{Matrix3, Vector3};

fn config(gravity: bool, aero: bool) -> ModelConfig {
    let mut c = ModelConfig::default();
    c.physics.gravity = gravity;
    c.physics.aerodynamics = aero;
    c
}

fn wingbeat(sim: &Simulator) -> f64 {
    1.0 / sim.model().config().kinematics.frequency_hz
}

/// Largest wing-momentum scale over a wingbeat: Σ m_k |V_k| and Σ |r_k × m_k V_k|.
fn momentum_scale(sim: &Simulator) -> (f64, f64) {
    let m = sim.model().morphology().wing.mass_kg;
    let r = sim.model().morphology().wing.span_m;
    let v = 2.0 * std::f64::consts::PI * 29.46 * r;
    (2.0 * m * v, 2.0 * m * v * r)
}

/// Invariant 1: No gravity, no air: total linear and angular momentum are constant while the wings flap.
#[test]
fn momentum_is_conserved_without_external_forces() {
    let mut sim = Simulator::new(&config(false, false)).unwrap();
    sim.set_state(&tumbling_state()).unwrap();
    let before = sim.diagnostics().momentum;
    let t_end = 3.0 * wingbeat(&sim);
    sim.integrate_adaptive_to(t_end, &tight()).unwrap();
    let after = sim.diagnostics().momentum;
    let (ps, hs) = momentum_scale(&sim);
    let dp = (after.linear_momentum - before.linear_momentum).norm() / ps;
    let dh = (after.angular_momentum - before.angular_momentum).norm() / hs;
    assert!(dp < 1e-9, "linear momentum drift {dp}");
    assert!(dh < 1e-9, "angular momentum drift {dh}");
    // the body really moved about (the wings shake it)
    assert!((sim.velocity() - Vector3::new(0.3, -0.1, 0.2)).norm() > 1e-3);
    // and RK4 at the default step keeps it to its truncation error, shrinking with the step
    let mut drift = vec![];
    for n in [40u32, 80] {
        let mut c = config(false, false);
        c.integration.steps_per_wingbeat = n;
        let mut s = Simulator::new(&c).unwrap();
        s.set_state(&tumbling_state()).unwrap();
        s.run_steps(3 * n as u64).unwrap();
        let m = s.diagnostics().momentum;
        drift.push((m.angular_momentum - before.angular_momentum).norm() / hs);
    }
    assert!(
        drift[0] < 1e-4 && drift[1] < drift[0] / 8.0,
        "RK4 drift {drift:?}"
    );
}

/// Invariant 2: Gravity only: the system centre of mass falls at exactly g.
#[test]
fn system_centre_of_mass_falls_at_g() {
    let mut sim = Simulator::new(&config(true, false)).unwrap();
    sim.set_state(&tumbling_state()).unwrap();
    let m0 = sim.diagnostics().momentum;
    let v0 = m0.linear_momentum / sim.model().total_mass();
    let t_end = 2.0 * wingbeat(&sim);
    sim.integrate_adaptive_to(t_end, &tight()).unwrap();
    let m1 = sim.diagnostics().momentum;
    let g = Vector3::new(0.0, 0.0, 9.80665);
    let expected = m0.system_cm + v0 * t_end + g * (0.5 * t_end * t_end);
    let err = (m1.system_cm - expected).norm();
    assert!(err < 1e-11, "centre of mass off by {err} m");
    let v1 = m1.linear_momentum / sim.model().total_mass();
    assert!((v1 - v0 - g * t_end).norm() < 1e-9);
}

/// Invariant 3: Mirror-symmetric kinematics and a symmetric start keep the lateral states at zero;
/// an asymmetric stroke does not (so the check can fail).
#[test]
fn mirror_symmetry_keeps_lateral_states_zero() {
    // v, p, r, Y and the quaternion's x and z parts (zero exactly when roll = yaw = 0,
    // even if the body pitches through 90°)
    let lateral = |sim: &Simulator| {
        let y = sim.state();
        [
            y.velocity.y,
            y.angular_velocity.x,
            y.angular_velocity.z,
            y.position.y,
            y.attitude[1],
            y.attitude[3],
        ]
        .iter()
        .fold(0.0f64, |a, b| a.max(b.abs()))
    };
    for kin in [KinematicsConfig::default(), KinematicsConfig::sinusoidal()] {
        let mut c = config(true, true);
        c.kinematics = kin;
        let mut sim = Simulator::new(&c).unwrap();
        let mut y = State::rest();
        y.velocity = Vector3::new(0.2, 0.0, -0.1);
        y.angular_velocity.y = 3.0;
        sim.set_state(&y).unwrap();
        sim.run_steps(5 * sim.steps_per_wingbeat() as u64).unwrap();
        assert!(lateral(&sim) < 1e-12, "lateral states {}", lateral(&sim));
        // longitudinal states did move
        assert!(sim.velocity().x.abs() + sim.velocity().z.abs() > 1e-3);
    }
    let mut sim = Simulator::new(&config(true, true)).unwrap();
    let mut target = KinematicsTarget::nominal(29.46);
    target.right.stroke_offset_rad = 0.05;
    sim.blend_kinematics(target, 0.0).unwrap();
    sim.run_steps(2 * sim.steps_per_wingbeat() as u64).unwrap();
    assert!(
        lateral(&sim) > 1e-4,
        "asymmetric stroke gave no lateral motion"
    );
}

/// Invariant 4: Wings frozen: a torque-free rigid body conserves energy and angular momentum, and
/// its angular velocity obeys Euler's equations of the composite inertia.
#[test]
fn frozen_wings_make_a_torque_free_rigid_body() {
    let mut sim = Simulator::new(&config(false, false)).unwrap();
    let frozen = WingModifiers {
        stroke_scale: 0.0,
        deviation_scale: 0.0,
        feathering_scale: 0.0,
        stroke_offset_rad: 0.3,
        ..Default::default()
    };
    let target = KinematicsTarget {
        frequency_hz: 29.46,
        right: frozen,
        left: frozen,
    };
    sim.blend_kinematics(target, 0.0).unwrap();
    sim.set_state(&tumbling_state()).unwrap();
    let d0 = sim.diagnostics();
    assert!(d0.wing_angles[0].rate.iter().all(|r| *r == 0.0));
    sim.integrate_adaptive_to(0.2, &tight()).unwrap();
    let d1 = sim.diagnostics();
    let e0 = d0.momentum.kinetic_energy;
    let de = (d1.momentum.kinetic_energy - e0).abs() / e0;
    assert!(de < 1e-10, "energy drift {de}");
    let dh = (d1.momentum.angular_momentum - d0.momentum.angular_momentum).norm()
        / d0.momentum.angular_momentum.norm();
    assert!(dh < 1e-10, "angular momentum drift {dh}");
    // RK4 conserves energy to its truncation error too
    let mut s = Simulator::new(&config(false, false)).unwrap();
    s.blend_kinematics(target, 0.0).unwrap();
    s.set_state(&tumbling_state()).unwrap();
    s.run_for(0.2).unwrap();
    let de_rk4 = (s.diagnostics().momentum.kinetic_energy - e0).abs() / e0;
    assert!(de_rk4 < 1e-6, "RK4 energy drift {de_rk4}");
}

/// Invariant 5: Massless wings: the model reduces to one rigid body carrying the aerodynamic loads.
#[test]
fn massless_wings_reduce_to_a_single_rigid_body() {
    let mut c = config(true, true);
    c.wing.mass_mg = 0.0;
    let model = Model::new(&c).unwrap();
    let sim = Simulator::from_model(model.clone(), WindField::calm());
    let m = model.morphology().body_mass_kg;
    let inertia: Matrix3<f64> = model.morphology().body_inertia_kgm2;
    for (i, t) in [0.003, 0.011, 0.02].into_iter().enumerate() {
        let mut y = tumbling_state();
        y.angular_velocity.x += i as f64;
        let angles = sim.kinematics().evaluate(t);
        let mut dy = State::zeros();
        let wind = Vector3::new(0.4, -0.2, 0.1);
        let ext = ExternalInputs {
            force_body: Vector3::new(1e-3, 2e-3, -1e-3),
            moment_body: Vector3::new(1e-6, -2e-6, 3e-6),
            wind_inertial: wind,
        };
        let aero = model.derivative(&y, &angles, &ext, &mut dy);
        let rot = quat_to_matrix(&y.attitude);
        let (v, w) = (y.velocity, y.angular_velocity);
        let frames = [
            model.wing_frame(0, &angles[0]),
            model.wing_frame(1, &angles[1]),
        ];
        let aero2 = model.aero_loads(&frames, &v, &w, &(rot.transpose() * wind));
        assert!(aero.force.norm() > 1e-4, "aero force should be present");
        assert!((aero.force - aero2.force).norm() < 1e-15);
        let g = rot.transpose() * Vector3::new(0.0, 0.0, 9.80665);
        let v_dot = (aero2.force + ext.force_body) / m + g - w.cross(&v);
        let w_dot = inertia.try_inverse().unwrap()
            * (aero2.moment + ext.moment_body - w.cross(&(inertia * w)));
        assert!((dy.velocity - v_dot).norm() < 1e-9 * v_dot.norm());
        assert!((dy.angular_velocity - w_dot).norm() < 1e-9 * w_dot.norm());
    }
}

/// Start of the convergence runs: moving forward and pitching.
fn convergence_start() -> State {
    let mut y = State::rest();
    y.velocity.x = 0.1;
    y.angular_velocity.y = 5.0;
    y
}

/// Max over the state of |a − b| in table N units (quaternion as is).
fn scaled_difference(sim: &Simulator, a: &State, b: &State) -> f64 {
    let u = sim.model().units();
    let (a, b) = (a.to_array(), b.to_array());
    let mut err: f64 = 0.0;
    for i in 0..STATE_LEN {
        let scale = match i {
            0..=2 => u.length_m,
            3..=6 => 1.0,
            7..=9 => u.velocity_mps,
            _ => u.angular_velocity_radps,
        };
        err = err.max((a[i] - b[i]).abs() / scale);
    }
    err
}

/// Errors of RK4 over two wingbeats at each of `steps` steps per wingbeat against the
/// adaptive Dormand–Prince reference.
fn rk4_errors(base: &ModelConfig, steps: &[u32]) -> Vec<f64> {
    let mut sim = Simulator::new(base).unwrap();
    sim.set_state(&convergence_start()).unwrap();
    let opts = AdaptiveOptions {
        rtol: 1e-13,
        atol: 1e-15,
        ..Default::default()
    };
    sim.integrate_adaptive_to(2.0 / base.kinematics.frequency_hz, &opts)
        .unwrap();
    let reference = *sim.state();
    steps
        .iter()
        .map(|&n| {
            let mut c = base.clone();
            c.integration.steps_per_wingbeat = n;
            let mut s = Simulator::new(&c).unwrap();
            s.set_state(&convergence_start()).unwrap();
            s.run_steps(2 * n as u64).unwrap();
            scaled_difference(&s, s.state(), &reference)
        })
        .collect()
}

/// Least-squares slope of log2(error) against log2(steps).
fn observed_order(steps: &[u32], errs: &[f64]) -> f64 {
    let xs: Vec<f64> = steps.iter().map(|n| (*n as f64).log2()).collect();
    let ys: Vec<f64> = errs.iter().map(|e| e.log2()).collect();
    let n = xs.len() as f64;
    let (mx, my) = (xs.iter().sum::<f64>() / n, ys.iter().sum::<f64>() / n);
    let sxy: f64 = xs.iter().zip(&ys).map(|(x, y)| (x - mx) * (y - my)).sum();
    let sxx: f64 = xs.iter().map(|x| (x - mx) * (x - mx)).sum();
    -sxy / sxx
}

/// Invariant 6a: RK4 converges at fourth order against the adaptive reference on the multibody
/// dynamics (flapping wings, gravity; every inertial coupling term exercised).
#[test]
fn rk4_converges_at_fourth_order_on_the_multibody_dynamics() {
    let steps = [20u32, 40, 80, 160];
    let errs = rk4_errors(&config(true, false), &steps);
    eprintln!("no air: steps {steps:?} errors {errs:?}");
    for w in errs.windows(2) {
        let order = (w[0] / w[1]).log2();
        assert!(
            (3.8..4.3).contains(&order),
            "observed order {order}, errors {errs:?}"
        );
    }
}

/// Invariant 6b: With the aerodynamics on, the order is four too, once the step resolves the stroke
/// reversals (where the inner strips' airspeed passes near zero and the angle of attack
/// swings quickly, the quasi-steady forces have large high derivatives).
#[test]
fn rk4_converges_at_fourth_order_on_the_full_model() {
    let steps = [80u32, 160, 320, 640];
    let errs = rk4_errors(&config(true, true), &steps);
    eprintln!("full model: steps {steps:?} errors {errs:?}");
    let order = observed_order(&steps, &errs);
    assert!(
        (3.5..5.0).contains(&order),
        "observed order {order}, errors {errs:?}"
    );
    assert!(errs[0] < 1e-4, "error at 80 steps/wingbeat {}", errs[0]);
}

/// The right wing's span-axis point at `y_span` (m) on a body moving at `v_body`,
/// `omega_body` (body axes; the wing in `frame`, hinged at `hinge`): the body's part of the
/// point's velocity, the whole velocity (both computed directly in 3-D), and the core's
/// inflow `(ux, uz)` there, checked against the direct velocity in wing axes.
fn span_point_inflow(
    frame: &WingFrame,
    hinge: Vector3<f64>,
    v_body: Vector3<f64>,
    omega_body: Vector3<f64>,
    y_span: f64,
) -> (Vector3<f64>, Vector3<f64>, (f64, f64)) {
    let input = WingFlowInput {
        body_from_wing: frame.body_from_wing,
        hinge,
        side: 1.0,
        hinge_air_velocity: v_body + omega_body.cross(&hinge),
        wing_angular_velocity: omega_body + frame.omega_rel,
        span_acceleration: [Vector3::zeros(); 2],
    };
    let rho = frame.body_from_wing * Vector3::new(0.0, y_span, 0.0);
    let body_part = v_body + omega_body.cross(&(hinge + rho));
    let point = body_part + frame.omega_rel.cross(&rho);
    let (ux, uz) = AeroModel::inflow_at_radius(&input, y_span);
    let local = frame.body_from_wing.transpose() * point;
    assert!((ux - local.x).abs() < 1e-12 && (uz - local.z).abs() < 1e-12);
    (body_part, point, (ux, uz))
}

/// The general 3-D inflow reduces to the study's stroke-plane component form
/// (its eqs 11–14 in this code's signs: φ forward, velocities of the wing through the air).
#[test]
fn inflow_reduces_to_the_study_component_form() {
    let mut c = config(true, true);
    c.kinematics = KinematicsConfig::sinusoidal();
    let model = Model::new(&c).unwrap();
    let sim = Simulator::from_model(model.clone(), WindField::calm());
    let b = model.morphology().body_from_stroke_plane;
    let hinge = model.morphology().hinge_right_m;
    // body motion, stroke-plane components
    let (u, v, w) = (0.3, -0.2, 0.15);
    let (p, q, r) = (2.0, -1.5, 3.0);
    let omega_sp = Vector3::new(p, q, r);
    let omega_body = b * omega_sp;
    // body-CM velocity chosen so that the hinge moves at (u, v, w)_sp
    let v_hinge_body = b * Vector3::new(u, v, w);
    let v_body = v_hinge_body - omega_body.cross(&hinge);
    for t in [0.002, 0.006, 0.013] {
        let a = sim.kinematics().evaluate(t)[0];
        let (phi, phidot, alpha) = (a.angle[0], a.rate[0], a.angle[2]);
        assert!(a.angle[1] == 0.0);
        let frame = model.wing_frame(0, &a);
        for y_span in [0.01, 0.03] {
            let (_, point, (ux, uz)) = span_point_inflow(&frame, hinge, v_body, omega_body, y_span);
            // component form in the stroke plane
            let v_hori = y_span * phidot + u * phi.cos() - v * phi.sin() - y_span * r;
            let v_vert = w + y_span * (p * phi.cos() - q * phi.sin());
            let e_phi = b * Vector3::new(phi.cos(), -phi.sin(), 0.0);
            let e_z = b * Vector3::z();
            assert!((point.dot(&e_phi) - v_hori).abs() < 1e-12);
            assert!((point.dot(&e_z) - v_vert).abs() < 1e-12);
            // effective angle of attack α_i = α + atan(V_vert / V_hori) in the downstroke,
            // and its mirror 180° − (...) in the upstroke
            let aoa = uz.atan2(ux);
            let expected = alpha + (v_vert / v_hori).atan();
            if v_hori > 0.0 {
                assert!((aoa - expected).abs() < 1e-12, "t={t}");
            } else {
                let d = (aoa - (expected - std::f64::consts::PI)).rem_euclid(std::f64::consts::TAU);
                assert!(d.min(std::f64::consts::TAU - d) < 1e-12, "t={t}");
            }
        }
    }
}

/// The published deviation θ of the measured set and its rate at time `t` (rad, rad/s),
/// summed here from the table, independently of the kinematics code.
fn published_theta(t: f64, f: f64) -> (f64, f64) {
    let c = crate::kinematics::MEASURED_THETA;
    let w = std::f64::consts::TAU * f;
    let (mut th, mut rate) = (c[0] / 2.0, 0.0);
    for k in 1..=3 {
        let (a, b) = (c[2 * k - 1], c[2 * k]);
        let kw = k as f64 * w;
        th += a * (kw * t).cos() + b * (kw * t).sin();
        rate += kw * (-a * (kw * t).sin() + b * (kw * t).cos());
    }
    (th, rate)
}

/// The study's eqs 11–14 with θ ≠ 0 (the measured set), for both readings of the
/// deviation's sign. In the stroke-plane frame turned by φ and then by the deviation
/// θ_v (positive *ventral*, as eq 13 writes it: span `(·, cos θ_v, sin θ_v)` before the
/// stroke rotation, z down), the 3-D inflow gives exactly
/// `α_i = α + atan(V_vert/V_hori)` (eq 14), with the flapping parts
/// `V_hori = y φ̇ cos θ_v` and `V_vert = y θ̇_v` (eqs 11, 13); the body terms of eqs 11–13
/// hold to first order in θ. `ventral_positive` makes θ_v the published θ, so eq 13's
/// `+ y θ̇` holds with the published coefficients; `dorsal_positive` gives `− y θ̇`. Both
/// hinge placements (the hinge enters through the body-rotation terms).
#[test]
fn inflow_reduces_to_the_study_component_form_with_deviation() {
    use crate::conventions::{DeviationSign, HingePlacement};
    let cases = [
        (DeviationSign::DorsalPositive, HingePlacement::LongAxis),
        (DeviationSign::VentralPositive, HingePlacement::LongAxis),
        (DeviationSign::DorsalPositive, HingePlacement::DorsalPivot),
        (DeviationSign::VentralPositive, HingePlacement::DorsalPivot),
    ];
    for (sign, placement) in cases {
        let mut c = config(true, true);
        c.kinematics.deviation_sign = sign;
        c.body.hinge_placement = placement;
        c.body.hinge_dorsal_offset_mm = 5.46;
        let model = Model::new(&c).unwrap();
        let sim = Simulator::from_model(model.clone(), WindField::calm());
        let b = model.morphology().body_from_stroke_plane;
        let hinge = model.morphology().hinge_right_m;
        let f = c.kinematics.frequency_hz;
        let mut largest_theta_term: f64 = 0.0;
        for t in [0.002, 0.006, 0.009, 0.013, 0.021, 0.029] {
            let a = sim.kinematics().evaluate(t)[0];
            let (phi, phidot, alpha) = (a.angle[0], a.rate[0], a.angle[2]);
            let (th_pub, thdot_pub) = published_theta(t, f);
            // the deviation the code uses is the published one read with `sign`
            let reading = match sign {
                DeviationSign::VentralPositive => 1.0,
                DeviationSign::DorsalPositive => -1.0,
            };
            let (th_v, thdot_v) = (reading * th_pub, reading * thdot_pub);
            assert!(
                (a.angle[1] + th_v).abs() < 1e-12,
                "code θ is dorsal-positive"
            );
            assert!(
                th_pub.abs() > 0.02,
                "t = {t}: θ ≠ 0 is what this test is for"
            );
            let frame = model.wing_frame(0, &a);
            // the study's frame, built here from φ and θ_v (right wing)
            let (sp, cp) = phi.sin_cos();
            let (st, ct) = th_v.sin_cos();
            let e_h = b * Vector3::new(cp, -sp, 0.0);
            let e_span = b * Vector3::new(sp * ct, cp * ct, st);
            let e_v = b * Vector3::new(-sp * st, -cp * st, ct);
            let span_model = frame.body_from_wing * Vector3::y();
            assert!((span_model - e_span).norm() < 1e-12, "{sign:?}: span axis");
            let flap_only = |y_span: f64| {
                frame
                    .omega_rel
                    .cross(&(frame.body_from_wing * Vector3::new(0.0, y_span, 0.0)))
            };
            for y_span in [0.01, 0.03] {
                // flapping alone: eqs 11 and 13 with the θ terms, exactly
                let flap = flap_only(y_span);
                assert!((flap.dot(&e_h) - y_span * phidot * ct).abs() < 1e-12);
                assert!((flap.dot(&e_v) - y_span * thdot_v).abs() < 1e-12);
                // eq 13 with the *published* θ̇ holds only in the ventral reading
                let eq13_residual = flap.dot(&e_v) - y_span * thdot_pub;
                match sign {
                    DeviationSign::VentralPositive => assert!(eq13_residual.abs() < 1e-12),
                    DeviationSign::DorsalPositive => {
                        assert!((eq13_residual + 2.0 * y_span * thdot_pub).abs() < 1e-12)
                    }
                }
                largest_theta_term = largest_theta_term.max((y_span * thdot_pub).abs());
            }
            // with body motion (stroke-plane components)
            let (u, v, w) = (0.3, -0.2, 0.15);
            let (p, q, r) = (2.0, -1.5, 3.0);
            let omega_body = b * Vector3::new(p, q, r);
            let v_body = b * Vector3::new(u, v, w) - omega_body.cross(&hinge);
            for y_span in [0.01, 0.03] {
                let (body_part, point, (ux, uz)) =
                    span_point_inflow(&frame, hinge, v_body, omega_body, y_span);
                // eq 14, exactly, in the turned frame
                let (vh, vv) = (point.dot(&e_h), point.dot(&e_v));
                let aoa = uz.atan2(ux);
                let expected = alpha + vv.atan2(vh);
                let d = (aoa - expected).rem_euclid(std::f64::consts::TAU);
                assert!(
                    d.min(std::f64::consts::TAU - d) < 1e-12,
                    "{sign:?} t={t}: eq 14"
                );
                // eqs 11 and 13 as the study writes them (its φ is our −φ): first order in θ
                let v_hori = y_span * phidot + u * cp - v * sp - y_span * r;
                let v_vert = y_span * thdot_v + w + y_span * (p * cp - q * sp);
                let bound = th_v.abs() * body_part.norm() + y_span * phidot.abs() * (1.0 - ct);
                assert!(
                    (vh - v_hori).abs() <= 1.01 * bound + 1e-12,
                    "{sign:?} t={t}: eq 11"
                );
                assert!(
                    (vv - v_vert).abs() <= 1.01 * bound + 1e-12,
                    "{sign:?} t={t}: eq 13"
                );
            }
        }
        // the θ̇ term is not negligible: the test would see a wrong sign
        assert!(
            largest_theta_term > 0.05,
            "y θ̇ up to {largest_theta_term} m/s"
        );
    }
}

/// `rotational_rate = effective_angle` is the time derivative of eq 14's effective angle
/// (`atan2(u_z, u_x)` of each strip's inflow) along a motion with the body moving at a
/// steady inertial velocity and angular velocity (the body's accelerations, left out by
/// the option, are zero there); `wing_spin` is the wing's spin about its span, which
/// differs from it. Both deviation readings, the measured set (θ ≠ 0).
#[test]
fn effective_angle_rate_is_the_derivative_of_the_effective_angle() {
    use crate::conventions::{span_point_acceleration, DeviationSign, RotationalRate};
    use nalgebra::Rotation3;
    for sign in [
        DeviationSign::DorsalPositive,
        DeviationSign::VentralPositive,
    ] {
        for rate_option in [RotationalRate::WingSpin, RotationalRate::EffectiveAngle] {
            let mut c = config(true, true);
            c.kinematics.deviation_sign = sign;
            c.aero.rotational_rate = rate_option;
            let model = Model::new(&c).unwrap();
            let sim = Simulator::from_model(model.clone(), WindField::calm());
            let omega = Vector3::new(1.5, -2.0, 0.8);
            let v0 = Vector3::new(0.4, 0.1, -0.25);
            // body-axis components of a constant inertial velocity: v(t) = exp(−[ω] t) v0
            let v_at = |t: f64| Rotation3::from_scaled_axis(-omega * t) * v0;
            let input_at = |k: usize, t: f64| {
                let a = sim.kinematics().evaluate(t)[k];
                let frame = model.wing_frame(k, &a);
                let side = if k == 0 { 1.0 } else { -1.0 };
                let hinge = if k == 0 {
                    model.morphology().hinge_right_m
                } else {
                    model.morphology().hinge_left_m
                };
                let e = frame.body_from_wing * Vector3::y() * side;
                let (aa, bb) = span_point_acceleration(
                    &omega,
                    &frame.omega_rel,
                    &frame.omega_rel_dot,
                    &hinge,
                    &e,
                );
                WingFlowInput {
                    body_from_wing: frame.body_from_wing,
                    hinge,
                    side,
                    hinge_air_velocity: v_at(t) + omega.cross(&hinge),
                    wing_angular_velocity: omega + frame.omega_rel,
                    span_acceleration: [aa, bb],
                }
            };
            let mut largest_difference: f64 = 0.0;
            for k in 0..2 {
                for t in [0.003, 0.008, 0.014, 0.019, 0.027] {
                    for radius in [0.008, 0.024, 0.04] {
                        let angle = |t: f64| {
                            let (ux, uz) = AeroModel::inflow_at_radius(&input_at(k, t), radius);
                            uz.atan2(ux)
                        };
                        let h = 1e-6;
                        let fd = (angle(t + h) - angle(t - h)) / (2.0 * h);
                        let w = input_at(k, t);
                        let rate = model.aero().rotation_rate_at_radius(&w, radius);
                        let spin = (w.body_from_wing.transpose() * w.wing_angular_velocity).y;
                        match rate_option {
                            RotationalRate::EffectiveAngle => assert!(
                                (rate - fd).abs() < 1e-5 * (1.0 + fd.abs()),
                                "{sign:?} wing {k} t={t} r={radius}: {rate} vs {fd}"
                            ),
                            RotationalRate::WingSpin => assert_eq!(rate, spin),
                        }
                        largest_difference = largest_difference.max((fd - spin).abs());
                    }
                }
            }
            // the two readings of eq 8 differ by far more than the tolerance
            assert!(largest_difference > 50.0, "{largest_difference} rad/s");
        }
    }
}

/// Checkpoint and resume reproduce the continuation bit for bit.
#[test]
fn checkpoint_resume_is_bit_identical() {
    let mut c = config(true, true);
    c.wind.steady_mps = [0.2, 0.1, 0.0];
    let mut a = Simulator::new(&c).unwrap();
    let mut target = KinematicsTarget::nominal(28.0);
    target.left.stroke_scale = 1.05;
    a.blend_kinematics(target, 0.01).unwrap();
    a.run_steps(37).unwrap();
    let snap = a.snapshot();
    a.run_steps(50).unwrap();
    let mut b = Simulator::new(&c).unwrap();
    b.restore(&snap);
    b.run_steps(50).unwrap();
    assert_eq!(a.state(), b.state());
    assert_eq!(a.time().to_bits(), b.time().to_bits());
}

/// A diverging simulation reports it and keeps the last good state.
#[test]
fn divergence_is_reported_and_loses_nothing() {
    let mut sim = Simulator::new(&config(true, true)).unwrap();
    let mut y = State::rest();
    y.velocity.x = 1e300; // refused up front: the setter applies the step's bounds
    assert!(sim.set_state(&y).is_err());
    y.velocity.x = 0.0;
    y.angular_velocity.x = 9.9e4; // just inside the bound: the next step blows up
    sim.set_state(&y).unwrap();
    let before = *sim.state();
    let err = sim.step().unwrap_err();
    assert!(matches!(err, crate::CoreError::Diverged { .. }));
    assert_eq!(&before, sim.state());
    assert!(sim.set_state_vector(&[f64::NAN; STATE_LEN]).is_err());
}

/// Constrained DOFs stay exactly fixed in the single-DOF mode.
#[test]
fn single_dof_mode_holds_the_other_five() {
    for dof in Dof::ALL {
        let mut c = config(true, true);
        c.kinematics = KinematicsConfig::sinusoidal();
        let mut sim = Simulator::new(&c).unwrap();
        sim.set_constraint(Constraint::SingleDof(dof));
        let axis = sim.model().dof_axis(dof);
        let mut y = State::rest();
        if dof.is_translation() {
            y.velocity = axis * 0.2;
        } else {
            y.angular_velocity = axis * 10.0;
        }
        sim.set_state(&y).unwrap();
        sim.run_steps(80).unwrap();
        let s = sim.state();
        let (v, w) = (s.velocity, s.angular_velocity);
        if dof.is_translation() {
            assert_eq!(w, Vector3::zeros());
            assert!((v - axis * v.dot(&axis)).norm() < 1e-15, "{dof:?}");
            assert_eq!(s.attitude, [1.0, 0.0, 0.0, 0.0]);
        } else {
            assert_eq!(v, Vector3::zeros());
            assert_eq!(s.position, Vector3::zeros());
            assert!((w - axis * w.dot(&axis)).norm() < 1e-12, "{dof:?}");
        }
    }
}

/// Cycle-averaged vertical aerodynamic force over weight at the measured kinematics with
/// the body held at the hover attitude: close to 1 (MODEL.md §3).
#[test]
fn measured_kinematics_lift_about_the_weight() {
    let sim = Simulator::new(&config(true, true)).unwrap();
    let n = 400;
    let period = wingbeat(&sim);
    let y = State::rest();
    let mut lift = 0.0;
    for i in 0..n {
        let t = period * (i as f64 + 0.5) / n as f64;
        let angles = sim.kinematics().evaluate(t);
        let mut dy = State::zeros();
        let loads = sim
            .model()
            .derivative(&y, &angles, &ExternalInputs::default(), &mut dy);
        lift -= loads.force.z / n as f64;
    }
    let ratio = lift / sim.model().weight();
    eprintln!("lift / weight at the measured kinematics: {ratio:.4}");
    assert!((0.8..1.25).contains(&ratio), "lift/weight {ratio}");
}

/// The regrouped hot-path derivative equals the term-by-term form of MODEL.md §5, in free
/// flight and in every single-DOF mode, with wind and external loads.
#[test]
fn hot_path_derivative_matches_term_by_term_form() {
    let mut model = Model::new(&config(true, true)).unwrap();
    let sim = Simulator::from_model(model.clone(), WindField::calm());
    let ext = loaded_inputs();
    let mut target = KinematicsTarget::nominal(27.0);
    target.right.stroke_scale = 0.9;
    target.left.deviation_offset_rad = 0.1;
    let mut kin = sim.kinematics().clone();
    kin.blend_to(target, 0.005, 0.02).unwrap();
    for constraint in every_constraint() {
        model.set_constraint(constraint);
        for t in [0.001, 0.009, 0.0171, 0.03] {
            let angles = kin.evaluate(t);
            let y = tumbling_state();
            let (mut a, mut b) = (State::zeros(), State::zeros());
            model.derivative(&y, &angles, &ext, &mut a);
            model.derivative_reference(&y, &angles, &ext, &mut b);
            assert_matches_reference(&a, &b, &format!("{constraint:?} t={t}"));
        }
    }
}
