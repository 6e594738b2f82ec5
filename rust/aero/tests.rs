use super::*;
use std::f64::consts::{FRAC_PI_2, PI};

#[test]
fn coefficient_fits_at_a_few_angles() {
    // Values of Usherwood & Ellington's fits (computed independently).
    let cases = [
        (0.0, 0.0000, 0.0411),
        (20.0, 0.7030, 0.2251),
        (45.0, 1.2995, 1.0912),
        (50.0, 1.3374, 1.3347),
        (90.0, 0.2249, 3.2298),
    ];
    for (a, cl, cd) in cases {
        assert!((lift_coefficient(a) - cl).abs() < 1e-3, "C_L({a})");
        assert!((drag_coefficient(a) - cd).abs() < 1e-3, "C_D({a})");
    }
    // Maximum lift near 50°, drag increasing monotonically.
    let (amax, _) = (0..=900)
        .map(|i| (i as f64 / 10.0, lift_coefficient(i as f64 / 10.0)))
        .fold((0.0, f64::MIN), |acc, x| if x.1 > acc.1 { x } else { acc });
    assert!((amax - 51.0).abs() < 3.0, "max lift at {amax}");
}

#[test]
fn chebyshev_fits_match_regularised_formulas() {
    for window in [0.0, 10.0, 20.0] {
        let fits = CoefficientFits::new(window);
        let mut worst: f64 = 0.0;
        for i in 0..=4000 {
            let a = FRAC_PI_2 * i as f64 / 4000.0;
            let (ax, az) = (a.cos(), a.sin());
            let (cl, cd) = fits.evaluate(ax * 3.7, az * 3.7);
            let (el, ed) = regularised_coefficients(a.to_degrees(), window);
            worst = worst.max((cl - el).abs()).max((cd - ed).abs());
        }
        assert!(worst < 1e-8, "window {window}: worst fit error {worst}");
    }
}

/// Inside the windows the coefficients have the plate's parity (lift odd, drag even
/// about 0° and 90°); outside they are the fits exactly.
#[test]
fn regularisation_restores_plate_symmetry() {
    let (cl90, _) = regularised_coefficients(90.0, 10.0);
    assert!(cl90.abs() < 1e-12, "C_L(90) = {cl90}");
    assert!((lift_coefficient(90.0) - 0.2249).abs() < 1e-3);
    let (cl0, _) = regularised_coefficients(0.0, 10.0);
    assert!(cl0.abs() < 1e-12);
    // zero slope of drag at 0° and 90° (one-sided differences, second order)
    let h = 1e-3;
    for a0 in [0.0, 90.0] {
        let s = if a0 == 0.0 { 1.0 } else { -1.0 };
        let d = |k: f64| regularised_coefficients(a0 + s * k * h, 10.0).1;
        let slope = (-3.0 * d(0.0) + 4.0 * d(1.0) - d(2.0)) / (2.0 * h);
        assert!(slope.abs() < 1e-5, "drag slope at {a0}: {slope}");
    }
    for a in [10.0, 30.0, 50.0, 80.0] {
        let (cl, cd) = regularised_coefficients(a, 10.0);
        assert_eq!((cl, cd), (lift_coefficient(a), drag_coefficient(a)));
    }
    // the modification is small where it acts
    for i in 0..=100 {
        let a = 80.0 + 0.1 * i as f64;
        let (cl, cd) = regularised_coefficients(a, 10.0);
        assert!((cl - lift_coefficient(a)).abs() <= 0.23);
        assert!((cd - drag_coefficient(a)).abs() / drag_coefficient(a) < 0.06);
    }
}

#[test]
fn rotational_coefficient_table_interpolates() {
    let t = RotationalCoefficient::Table {
        omega_hat: vec![0.0, 1.0],
        x0_hat: vec![0.0, 0.5],
        values: vec![vec![1.0, 2.0], vec![3.0, 4.0]],
    };
    assert!((t.value(0.5, 0.25) - 2.5).abs() < 1e-15);
    assert!((t.value(9.0, -1.0) - 3.0).abs() < 1e-15);
    assert!((RotationalCoefficient::Theory.value(0.3, 0.25) - PI * 0.5).abs() < 1e-15);
}

/// One wing's loads by a strip loop written from the formulas of the module doc alone
/// (MODEL.md §4): the air velocity of each strip's span point from `v + ω × p` in body
/// axes, the angle of attack from `atan`, the coefficients from the regularised formulas
/// (not the polynomial fits), the forces as vectors in body axes and the moment as
/// `Σ p_cp × F` about the body centre of mass. Shares nothing with [`AeroModel::loads`]
/// but the strip table of the planform.
fn loads_by_direct_strip_loop(
    config: &AeroConfig,
    wing: &WingGeometry,
    w: &WingFlowInput,
) -> (Vector3<f64>, Vector3<f64>) {
    let rho = config.air_density_kgm3;
    let r = w.body_from_wing;
    let (xw, yw, zw) = (r * Vector3::x(), r * Vector3::y(), r * Vector3::z());
    let omega = w.wing_angular_velocity;
    let (mut force, mut moment) = (Vector3::zeros(), Vector3::zeros());
    for s in &wing.strips {
        // the strip's point on the span axis, relative to the hinge, body axes
        let span_point = yw * (w.side * s.radius_m);
        let u_air = w.hinge_air_velocity + omega.cross(&span_point);
        let (ux, uz) = (u_air.dot(&xw), u_air.dot(&zw));
        let speed = (ux * ux + uz * uz).sqrt();
        if speed == 0.0 {
            continue;
        }
        let a_deg = (uz.abs() / ux.abs()).atan().to_degrees();
        let (cl, cd) = regularised_coefficients(a_deg, config.symmetry_window_deg);
        let dyn_pressure_area = 0.5 * rho * speed * speed * s.area_m2;
        let lift_dir = (xw * uz - zw * ux) * ((ux * uz).signum() / speed);
        let drag_dir = -(xw * ux + zw * uz) / speed;
        let f_trans = (lift_dir * cl + drag_dir * cd) * dyn_pressure_area;
        let omega_y = omega.dot(&yw);
        let c_rot = config.rotational_coefficient.value(0.0, wing.x0_hat);
        let f_rot = if config.rotational_force {
            -zw * (rho * speed * c_rot * omega_y * s.chord_m * s.area_m2)
        } else {
            Vector3::zeros()
        };
        let chord_point = |cp_x_hat: f64| xw * ((wing.x0_hat - cp_x_hat) * s.chord_m);
        let p_trans = w.hinge + span_point + chord_point(config.translational_cp_x_hat);
        let p_rot = w.hinge + span_point + chord_point(config.rotational_cp_x_hat);
        force += f_trans + f_rot;
        moment += p_trans.cross(&f_trans) + p_rot.cross(&f_rot);
    }
    (force, moment)
}

/// The hot path's strip sums (one wing and the two-lane pair, both sides) equal the
/// direct strip loop above, for a general wing attitude, hinge, body motion and wind, with
/// and without the rotational force and the symmetry windows (the default rotational rate,
/// the wing's spin ω_y). The tolerance covers the
/// polynomial fits of the coefficients (error < 1e-8 absolute, see
/// `chebyshev_fits_match_regularised_formulas`).
#[test]
fn strip_sums_match_an_independent_strip_loop() {
    use crate::morphology::WingConfig;
    let wing = WingGeometry::new(&WingConfig {
        n_strips: 12,
        ..WingConfig::default()
    })
    .unwrap();
    let rotation = |roll: f64, pitch: f64, yaw: f64| {
        nalgebra::Rotation3::from_euler_angles(roll, pitch, yaw).into_inner()
    };
    let inputs = [
        WingFlowInput {
            body_from_wing: rotation(0.3, -0.5, 1.1),
            hinge: Vector3::new(0.004, 0.001, -0.006),
            side: 1.0,
            hinge_air_velocity: Vector3::new(0.7, -0.3, 0.4),
            wing_angular_velocity: Vector3::new(60.0, -140.0, 210.0),
            span_acceleration: [Vector3::zeros(); 2],
        },
        WingFlowInput {
            body_from_wing: rotation(-0.8, 0.2, -2.4),
            hinge: Vector3::new(0.004, -0.001, -0.006),
            side: -1.0,
            hinge_air_velocity: Vector3::new(-0.2, 0.5, 1.3),
            wing_angular_velocity: Vector3::new(-90.0, 170.0, -40.0),
            span_acceleration: [Vector3::zeros(); 2],
        },
    ];
    for (rotational_force, window) in [(true, 10.0), (false, 10.0), (true, 0.0)] {
        let config = AeroConfig {
            rotational_force,
            symmetry_window_deg: window,
            ..AeroConfig::default()
        };
        let model = AeroModel::new(&config, &wing).unwrap();
        let pair = model.wing_loads_pair([&inputs[0], &inputs[1]]);
        for (k, w) in inputs.iter().enumerate() {
            let (force, moment) = loads_by_direct_strip_loop(&config, &wing, w);
            assert!(force.norm() > 1e-3, "a load worth comparing: {force}");
            for loads in [model.wing_loads(w), pair[k]] {
                let tol_f = 1e-7 * force.norm();
                let tol_m = 1e-7 * moment.norm();
                assert!(
                    (loads.force - force).norm() < tol_f,
                    "wing {k} rot {rotational_force} window {window}: force {} vs {force}",
                    loads.force
                );
                assert!(
                    (loads.moment - moment).norm() < tol_m,
                    "wing {k} rot {rotational_force} window {window}: moment {} vs {moment}",
                    loads.moment
                );
            }
        }
    }
}

/// With the effective-angle rate the rotational force has no limit at zero inflow: as a
/// strip's inflow `u = s d` shrinks to zero along a fixed direction `d` (acceleration `a`
/// fixed), `V α̇ = V (d × a)_y / (s |d|²)` tends to `sgn(s) (d_x a_z − d_z a_x)/|d|`, a
/// finite force whose sign flips with the side the inflow comes from, while the
/// translational forces vanish like `s²`. At `u = 0` exactly the strip carries no load
/// (the mean of the two limits). With the wing's spin ω_y (here 0) the rotational force
/// vanishes with `V` and the load is continuous. This is the jump of the one-wingbeat map
/// at a symmetric reversal (docs/continuity.md).
#[test]
fn effective_angle_rotational_force_jumps_at_zero_inflow() {
    use crate::morphology::WingConfig;
    let wing = WingGeometry::new(&WingConfig::default()).unwrap();
    let (d, a) = (
        Vector3::new(0.6, 0.0, -0.8),
        Vector3::new(-900.0, 0.0, 300.0),
    );
    let input = |s: f64| WingFlowInput {
        body_from_wing: Matrix3::identity(),
        hinge: Vector3::zeros(),
        side: 1.0,
        hinge_air_velocity: d * s,
        wing_angular_velocity: Vector3::zeros(),
        span_acceleration: [a, Vector3::zeros()],
    };
    let effective = AeroConfig {
        rotational_rate: RotationalRate::EffectiveAngle,
        ..AeroConfig::default()
    };
    let c_rot = effective.rotational_coefficient.value(0.0, wing.x0_hat);
    let rho = effective.air_density_kgm3;
    // Σ −ρ C c dS (d_x a_z − d_z a_x)/|d|, along z_w (= z_b here), for s → 0+
    let limit: f64 = wing
        .strips
        .iter()
        .map(|st| -rho * c_rot * st.chord_m * st.area_m2 * (d.x * a.z - d.z * a.x) / d.norm())
        .sum();
    assert!(limit.abs() > 1e-3, "a limit worth comparing: {limit} N");
    let model = AeroModel::new(&effective, &wing).unwrap();
    for s in [1e-5, 1e-8, 1e-11] {
        let (up, down) = (model.wing_loads(&input(s)), model.wing_loads(&input(-s)));
        // what is left beside the limit is the translational force, ~ ½ρ(s|d|)²S ≤ 1e-13 N
        for (f, want) in [(up.force, limit), (down.force, -limit)] {
            assert!(
                (f.z - want).abs() < 1e-9 * limit.abs(),
                "s = {s}: F_z {} vs {want}",
                f.z
            );
            assert!(f.x.abs() < 1e-9 * limit.abs(), "s = {s}: F_x {}", f.x);
        }
    }
    let at_rest = model.wing_loads(&input(0.0));
    assert_eq!(at_rest.force, Vector3::zeros());
    // the wing's spin: continuous, the load vanishes with the inflow (like s²)
    let spin = AeroModel::new(&AeroConfig::default(), &wing).unwrap();
    for s in [1e-5, -1e-5] {
        let f = spin.wing_loads(&input(s)).force.norm();
        assert!(f < 1e-10, "wing spin, s = {s}: |F| = {f} N");
    }
}
