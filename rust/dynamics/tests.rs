use super::*;
use crate::integrate::AdaptiveOptions;
use crate::kinematics::{KinematicsConfig, KinematicsSchedule, KinematicsTarget};
use crate::math::quat_from_euler_321;
use crate::state::STATE_LEN;

// --- fixtures shared with the abdomen's tests and the crate's invariants -------------------

/// A state with every component excited (a tumbling body away from the origin).
pub(crate) fn tumbling_state() -> State {
    State {
        position: Vector3::new(0.01, -0.02, 0.005),
        attitude: quat_from_euler_321(0.3, -0.2, 0.15),
        velocity: Vector3::new(0.3, -0.1, 0.2),
        angular_velocity: Vector3::new(4.0, -3.0, 2.5),
    }
}

/// External force, moment and wind with every component set (N, N·m, m/s).
pub(crate) fn loaded_inputs() -> ExternalInputs {
    ExternalInputs {
        force_body: Vector3::new(1e-3, -2e-3, 5e-4),
        moment_body: Vector3::new(-1e-6, 2e-6, 1e-6),
        wind_inertial: Vector3::new(0.3, -0.4, 0.2),
    }
}

/// Free flight, then every single-DOF constraint.
pub(crate) fn every_constraint() -> impl Iterator<Item = Constraint> {
    std::iter::once(Constraint::Free).chain(Dof::ALL.map(Constraint::SingleDof))
}

/// Adaptive-integration tolerances tight enough that the conservation tests see the
/// physics, not the integrator.
pub(crate) fn tight() -> AdaptiveOptions {
    AdaptiveOptions {
        rtol: 1e-12,
        atol: 1e-14,
        ..Default::default()
    }
}

/// The hot path's derivative `a` equals the term-by-term reference `b` in every component
/// to `1e-11 (1 + |b|)`: the regrouped sums differ from the reference by rounding only.
/// `case` names the case in the failure.
pub(crate) fn assert_matches_reference(a: &State, b: &State, case: &str) {
    let (a, b) = (a.to_array(), b.to_array());
    for i in 0..STATE_LEN {
        assert!(
            (a[i] - b[i]).abs() < 1e-11 * (1.0 + b[i].abs()),
            "{case} i={i}: {} vs {}",
            a[i],
            b[i]
        );
    }
}

/// The mirrored right frame used for symmetric kinematics is the left frame computed
/// directly, to rounding.
#[test]
fn mirrored_frame_is_the_left_frame() {
    let model = Model::new(&ModelConfig::default()).unwrap();
    assert!(model.mirror_symmetric);
    for cfg in [KinematicsConfig::default(), KinematicsConfig::sinusoidal()] {
        let kin = KinematicsSchedule::new(cfg.wing_laws(), KinematicsTarget::nominal(29.46));
        for i in 0..50 {
            let a = kin.evaluate(0.0339 * i as f64 / 50.0);
            assert_eq!(a[0], a[1]);
            let m = model.wing_frame(0, &a[0]).mirrored();
            let d = model.wing_frame(1, &a[1]);
            let close = |x: &[f64], y: &[f64]| {
                x.iter()
                    .zip(y)
                    .all(|(p, q)| (p - q).abs() <= 1e-15 * (1.0 + q.abs()))
            };
            assert!(close(
                m.body_from_wing.as_slice(),
                d.body_from_wing.as_slice()
            ));
            assert!(close(m.inertia.as_slice(), d.inertia.as_slice()));
            for (p, q) in [
                (m.omega_rel, d.omega_rel),
                (m.omega_rel_dot, d.omega_rel_dot),
                (m.cm, d.cm),
                (m.cm_rate, d.cm_rate),
                (m.cm_accel, d.cm_accel),
            ] {
                assert!(close(p.as_slice(), q.as_slice()), "{p} vs {q}");
            }
        }
    }
}

/// With symmetric kinematics (both wings under the same modifiers, through a blend) the
/// hot path takes its mirrored branch — asserted, not assumed — and still equals the
/// term-by-term reference, which computes both wing frames directly. Free flight and every
/// single-DOF mode, with a tumbling (asymmetric) body state, wind and external loads.
#[test]
fn mirrored_fast_path_matches_reference_with_symmetric_kinematics() {
    use crate::kinematics::WingModifiers;
    let mut model = Model::new(&ModelConfig::default()).unwrap();
    assert!(model.mirror_symmetric);
    let ext = loaded_inputs();
    let y = tumbling_state();
    let both = WingModifiers {
        stroke_scale: 0.9,
        deviation_offset_rad: 0.1,
        feathering_offset_rad: -0.05,
        ..WingModifiers::default()
    };
    let target = KinematicsTarget {
        frequency_hz: 27.0,
        right: both,
        left: both,
    };
    let mut kin = KinematicsSchedule::new(
        KinematicsConfig::default().wing_laws(),
        KinematicsTarget::nominal(29.46),
    );
    kin.blend_to(target, 0.005, 0.02).unwrap();
    for constraint in every_constraint() {
        model.set_constraint(constraint);
        // before, during and after the blend
        for t in [0.001, 0.009, 0.0171, 0.03] {
            let angles = kin.evaluate(t);
            assert_eq!(angles[0], angles[1], "t={t}: kinematics not symmetric");
            let (_, mirrored) = model.wing_frames(&angles);
            assert!(mirrored, "t={t}: the mirrored fast path was not taken");
            let (mut a, mut b) = (State::zeros(), State::zeros());
            model.derivative(&y, &angles, &ext, &mut a);
            model.derivative_reference(&y, &angles, &ext, &mut b);
            assert_matches_reference(&a, &b, &format!("{constraint:?} t={t}"));
        }
    }
}
