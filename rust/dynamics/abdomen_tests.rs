//! The abdomen segment: geometry, frame kinematics, the hot path against the term-by-term
//! reference, and the invariants of MODEL.md §5 under abdomen motion.

use super::*;
use crate::config::ModelConfig;
use crate::dynamics::tests::{
    assert_matches_reference, every_constraint, loaded_inputs, tight, tumbling_state,
};
use crate::dynamics::Constraint;
use crate::kinematics::{AbdomenTarget, KinematicsTarget, WingModifiers};
use crate::sim::Simulator;

fn vacuum(gravity: bool) -> ModelConfig {
    let mut c = ModelConfig::default();
    c.physics.gravity = gravity;
    c.physics.aerodynamics = false;
    c
}

/// Wings held still at their mean angles (every oscillation scaled to zero).
fn frozen_wings(f: f64) -> KinematicsTarget {
    let still = WingModifiers {
        stroke_scale: 0.0,
        deviation_scale: 0.0,
        feathering_scale: 0.0,
        ..Default::default()
    };
    KinematicsTarget {
        frequency_hz: f,
        right: still,
        left: still,
    }
}

/// Head + thorax plus the abdomen at rest are the three-segment body of the morphology;
/// the default joint is the middle of the thorax–abdomen overlap (the numbers of the
/// module docs of `morphology::abdomen`).
#[test]
fn rigid_part_plus_abdomen_at_rest_is_the_body() {
    let model = Model::new(&ModelConfig::default()).unwrap();
    let g = model.abdomen_geometry();
    let m = model.morphology();
    assert!((g.rigid_mass_kg + g.mass_kg - m.body_mass_kg).abs() < 1e-18);
    let c = g.rigid_first_moment_kgm + (g.joint_m + g.cm_from_joint_m) * g.mass_kg;
    assert!(c.norm() < 1e-20, "first moment about O {c}");
    let r = g.joint_m + g.cm_from_joint_m;
    let i = g.rigid_inertia_kgm2
        + g.inertia_own_kgm2
        + (Matrix3::identity() * r.norm_squared() - r * r.transpose()) * g.mass_kg;
    let scale = m.body_inertia_kgm2.amax();
    assert!((i - m.body_inertia_kgm2).amax() < 1e-13 * scale);
    // the joint: on the long axis, 15.42 mm behind the tip, behind the centre of mass
    let l = m.body_length_m;
    let from_tip = m.body_cm_from_tip_m - g.joint_m.dot(&m.long_axis);
    let expected = 0.5 * ((0.27 * 40.16 + 7.03) + (0.66 * 40.16 - 13.55)) * 1e-3;
    assert!(
        (from_tip - expected).abs() < 1e-15,
        "{from_tip} vs {expected}"
    );
    assert!((from_tip / l - 0.3838).abs() < 5e-5, "{}", from_tip / l);
    let behind_cm = m.body_cm_from_tip_m - from_tip;
    assert!((behind_cm * 1e3 - 4.97).abs() < 0.01, "{}", behind_cm * 1e3);
    assert!(g.joint_m.cross(&m.long_axis).norm() < 1e-18);
    // a configured joint moves it
    let mut cfg = ModelConfig::default();
    cfg.abdomen.joint_from_tip_over_length = Some(0.45);
    cfg.abdomen.joint_dorsal_offset_mm = 1.0;
    let moved = Model::new(&cfg).unwrap();
    let gm = moved.abdomen_geometry();
    assert!((m.body_cm_from_tip_m - gm.joint_m.dot(&m.long_axis) - 0.45 * l).abs() < 1e-15);
    let dorsal = Vector3::new(
        -(35f64.to_radians().sin()),
        0.0,
        -(35f64.to_radians().cos()),
    );
    assert!((gm.joint_m.dot(&dorsal) - 1e-3).abs() < 1e-15);
}

/// The frame's relative motion is the time derivative of its attitude and centre of mass
/// (central differences along a blend of both angles); the signs of the module docs.
#[test]
fn abdomen_frame_rates_are_the_derivatives_of_its_pose() {
    let model = Model::new(&ModelConfig::default()).unwrap();
    let mut kin = crate::kinematics::KinematicsSchedule::new(
        ModelConfig::default().kinematics.wing_laws(),
        KinematicsTarget::nominal(29.46),
    );
    let target = AbdomenTarget {
        pitch_rad: 0.4,
        yaw_rad: -0.3,
    };
    kin.blend_abdomen_to(target, 0.01, 0.03).unwrap();
    let frame = |t: f64| model.abdomen_frame(&kin.evaluate_abdomen(t));
    let h = 1e-6;
    for t in [0.013, 0.02, 0.031, 0.038] {
        let (a, b, c) = (frame(t - h), frame(t), frame(t + h));
        let cm_rate = (c.cm - a.cm) / (2.0 * h);
        let cm_accel = (c.cm - b.cm * 2.0 + a.cm) / (h * h);
        assert!((cm_rate - b.cm_rate).norm() < 1e-7 * b.cm_rate.norm().max(1e-3));
        assert!((cm_accel - b.cm_accel).norm() < 1e-3 * b.cm_accel.norm().max(1e-2));
        // Ṙ Rᵀ = [Ω]×
        let rdot = (c.body_from_wing - a.body_from_wing) / (2.0 * h);
        let w = rdot * b.body_from_wing.transpose();
        let omega = Vector3::new(w[(2, 1)], w[(0, 2)], w[(1, 0)]);
        assert!((omega - b.omega_rel).norm() < 1e-6 * b.omega_rel.norm());
        let wdot = (c.omega_rel - a.omega_rel) / (2.0 * h);
        assert!((wdot - b.omega_rel_dot).norm() < 1e-5 * b.omega_rel_dot.norm().max(1.0));
    }
    // after the blend: pitch +0.4 swings the tip ventrally (down in body axes at χ = 35°
    // means +z), yaw −0.3 swings it to the right (+y)
    let rest = model.abdomen_frame(&AbdomenAngles::rest());
    let end = frame(0.05);
    assert_eq!(end.omega_rel, Vector3::zeros());
    let ventral = model.abdomen_geometry().joint_axes.column(2).into_owned();
    assert!((end.cm - rest.cm).dot(&ventral) > 1e-3);
    assert!(end.cm.y - rest.cm.y > 1e-3);
    // at rest the frame is the table position
    let g = model.abdomen_geometry();
    assert!((rest.cm - model.morphology().segments[2].center_body_m).norm() < 1e-17);
    assert!((rest.inertia - g.inertia_own_kgm2).amax() < 1e-15 * g.inertia_own_kgm2.amax());
}

/// The regrouped hot path with a moving abdomen equals the term-by-term reference (head +
/// thorax rigid, each wing and the abdomen a body of its own), in free flight and every
/// single-DOF mode, with asymmetric wings, wind and external loads; and a vanishing
/// abdomen angle approaches the at-rest fast path continuously.
#[test]
fn hot_path_with_abdomen_matches_the_reference() {
    let mut model = Model::new(&ModelConfig::default()).unwrap();
    let ext = loaded_inputs();
    let y = tumbling_state();
    let mut kin = crate::kinematics::KinematicsSchedule::new(
        ModelConfig::default().kinematics.wing_laws(),
        KinematicsTarget::nominal(29.46),
    );
    let mut asym = KinematicsTarget::nominal(28.0);
    asym.right.stroke_scale = 0.9;
    asym.left.feathering_offset_rad = 0.1;
    kin.blend_to(asym, 0.0, 0.02).unwrap();
    kin.blend_abdomen_to(
        AbdomenTarget {
            pitch_rad: 0.35,
            yaw_rad: 0.25,
        },
        0.002,
        0.02,
    )
    .unwrap();
    for constraint in every_constraint() {
        model.set_constraint(constraint);
        for t in [0.004, 0.011, 0.019, 0.03] {
            let (angles, abd) = (kin.evaluate(t), kin.evaluate_abdomen(t));
            assert!(!abd.at_rest_lanes());
            let (mut a, mut b) = (State::zeros(), State::zeros());
            model.derivative_with_abdomen(&y, &angles, &abd, &ext, &mut a);
            model.derivative_reference_with_abdomen(&y, &angles, &abd, &ext, &mut b);
            assert_matches_reference(&a, &b, &format!("{constraint:?} t={t}"));
        }
    }
    // continuity at rest: a tiny angle takes the general path and lands on the fast path
    model.set_constraint(Constraint::Free);
    let angles = kin.evaluate(0.01);
    let tiny = AbdomenAngles {
        angle: [1e-200, 0.0],
        ..AbdomenAngles::rest()
    };
    let (mut a, mut b) = (State::zeros(), State::zeros());
    model.derivative_with_abdomen(&y, &angles, &tiny, &ext, &mut a);
    model.derivative(&y, &angles, &ext, &mut b);
    assert_ne!(a, b, "the general path was not taken");
    let (a, b) = (a.to_array(), b.to_array());
    for i in 0..a.len() {
        assert!((a[i] - b[i]).abs() < 1e-12 * (1.0 + b[i].abs()), "i={i}");
    }
}

/// A simulator of `cfg` whose abdomen swings through two blends (pitch and yaw) while the
/// wings are `frozen` or flap; integrated with the adaptive reference integrator to
/// `4 T`, sampling `(t, momentum)` at each stop.
fn abdomen_swing(cfg: &ModelConfig, frozen: bool, y0: &State) -> Vec<(f64, MomentumEnergy)> {
    let mut sim = Simulator::new(cfg).unwrap();
    let f = cfg.kinematics.frequency_hz;
    let t = 1.0 / f;
    if frozen {
        sim.blend_kinematics(frozen_wings(f), 0.0).unwrap();
    }
    sim.set_state(y0).unwrap();
    let mut out = vec![(0.0, sim.diagnostics().momentum)];
    let plan = [
        (0.4, -0.3, 1.2 * t, 1.5 * t),
        (-0.25, 0.35, 0.9 * t, 2.8 * t),
        (0.0, 0.0, 0.8 * t, 4.0 * t),
    ];
    for (pitch, yaw, duration, stop) in plan {
        let target = AbdomenTarget {
            pitch_rad: pitch,
            yaw_rad: yaw,
        };
        sim.blend_abdomen(target, duration).unwrap();
        let mid = sim.time() + 0.5 * duration;
        sim.integrate_adaptive_to(mid, &tight()).unwrap();
        out.push((mid, sim.diagnostics().momentum));
        sim.integrate_adaptive_to(stop, &tight()).unwrap();
        out.push((stop, sim.diagnostics().momentum));
    }
    out
}

/// Momentum scale of the abdomen's swing: m_a |r_a| θ̇ and m_a |r_a|² θ̇ at 1 rad per
/// wingbeat.
fn abdomen_scale(model: &Model) -> (f64, f64) {
    let g = model.abdomen_geometry();
    let r = g.cm_from_joint_m.norm();
    let rate = 29.46;
    (g.mass_kg * r * rate, g.mass_kg * r * r * rate)
}

/// Invariant 1 under abdomen motion alone: no air, no gravity, the wings still, the moth at
/// rest: linear and angular momentum stay zero and the system centre of mass stays where
/// it was, while the body itself moves (so the test can fail).
#[test]
fn abdomen_motion_alone_conserves_momentum_and_keeps_the_cm() {
    let cfg = vacuum(false);
    let model = Model::new(&cfg).unwrap();
    let (ps, hs) = abdomen_scale(&model);
    let samples = abdomen_swing(&cfg, true, &State::rest());
    let cm0 = samples[0].1.system_cm;
    let l = model.morphology().body_length_m;
    for (t, m) in &samples {
        assert!(
            m.linear_momentum.norm() < 1e-9 * ps,
            "t={t} p={}",
            m.linear_momentum
        );
        assert!(
            m.angular_momentum.norm() < 1e-9 * hs,
            "t={t} h={}",
            m.angular_momentum
        );
        let d = (m.system_cm - cm0).norm();
        assert!(d < 1e-12 * l, "t={t}: CM moved {d} m");
    }
    // the body was pushed about: at mid-blend the thorax moves and turns against the
    // abdomen, and at the end (abdomen back at rest) its attitude has changed
    let mut sim = Simulator::new(&cfg).unwrap();
    let f = cfg.kinematics.frequency_hz;
    sim.blend_kinematics(frozen_wings(f), 0.0).unwrap();
    sim.blend_abdomen(
        AbdomenTarget {
            pitch_rad: 0.4,
            yaw_rad: 0.0,
        },
        1.0 / f,
    )
    .unwrap();
    sim.integrate_adaptive_to(0.5 / f, &tight()).unwrap();
    let y = *sim.state();
    // the abdomen pitches nose-up (tip ventral), so the body pitches nose-down: q < 0
    assert!(y.angular_velocity.y < -1.0, "q = {}", y.angular_velocity.y);
    assert!(y.velocity.norm() > 1e-3, "v = {}", y.velocity);
    assert!(y.angular_velocity.x.abs() < 1e-12 && y.angular_velocity.z.abs() < 1e-12);
}

/// Invariant 1 with flapping wings, a moving abdomen and a tumbling start: momentum is
/// constant (not zero) and the CM drifts at the constant velocity p / M.
#[test]
fn abdomen_and_wings_together_conserve_momentum() {
    let cfg = vacuum(false);
    let model = Model::new(&cfg).unwrap();
    let (ps, hs) = abdomen_scale(&model);
    let samples = abdomen_swing(&cfg, false, &tumbling_state());
    let (_, m0) = samples[0];
    let v_cm = m0.linear_momentum / model.total_mass();
    for (t, m) in &samples {
        let dp = (m.linear_momentum - m0.linear_momentum).norm();
        let dh = (m.angular_momentum - m0.angular_momentum).norm();
        assert!(dp < 1e-9 * ps && dh < 1e-9 * hs, "t={t}: dp {dp} dh {dh}");
        let d = (m.system_cm - (m0.system_cm + v_cm * *t)).norm();
        assert!(d < 1e-12, "t={t}: CM off by {d} m");
    }
}

/// Invariant 2 under abdomen motion: with gravity only, the system centre of mass falls at
/// exactly g whatever the abdomen does.
#[test]
fn abdomen_motion_under_gravity_lets_the_cm_fall_at_g() {
    let cfg = vacuum(true);
    let model = Model::new(&cfg).unwrap();
    let samples = abdomen_swing(&cfg, false, &tumbling_state());
    let (_, m0) = samples[0];
    let v0 = m0.linear_momentum / model.total_mass();
    let g = Vector3::new(0.0, 0.0, 9.80665);
    for (t, m) in &samples {
        let expected = m0.system_cm + v0 * *t + g * (0.5 * t * t);
        assert!((m.system_cm - expected).norm() < 1e-11, "t={t}");
    }
}

/// RK4 at the default step conserves the (zero) angular momentum under abdomen motion
/// alone to its truncation error, shrinking at fourth order with the step.
#[test]
fn rk4_keeps_the_abdomen_invariants_to_its_order() {
    let drift = |n: u32| {
        let mut cfg = vacuum(false);
        cfg.integration.steps_per_wingbeat = n;
        let mut sim = Simulator::new(&cfg).unwrap();
        let (_, hs) = abdomen_scale(sim.model());
        sim.blend_kinematics(frozen_wings(29.46), 0.0).unwrap();
        sim.blend_abdomen(
            AbdomenTarget {
                pitch_rad: 0.4,
                yaw_rad: -0.3,
            },
            1.0 / 29.46,
        )
        .unwrap();
        sim.run_steps(2 * n as u64).unwrap();
        sim.diagnostics().momentum.angular_momentum.norm() / hs
    };
    let (a, b) = (drift(40), drift(80));
    assert!(a < 1e-5 && b < a / 8.0, "RK4 drift {a} {b}");
}
