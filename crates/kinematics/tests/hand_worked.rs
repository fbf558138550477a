//! Inverse kinematics and Jacobians of the default platform against numbers worked by hand
//! from its generated joint layout.
//!
//! The default file gives `base_radius` rb = 1.3 m, `base_half_angle_deg` αb = 10,
//! `top_radius` rt = 0.95 m, `top_half_angle_deg` αt = 12, `z0` = 1.1 m. The generator in
//! `platform.rs` puts leg i (0-based, s_i = +1 for even i, -1 for odd i) at
//!
//! * lower joint angle θb_i = 120°·ceil(i/2) + s_i·αb  →  10°, 110°, 130°, 230°, 250°, 350°
//! * upper joint angle θt_i = 60° + 120°·floor(i/2) − s_i·αt  →  48°, 72°, 168°, 192°, 288°, 312°
//!
//! (angles from +x towards +y, joints on circles in their z = 0 planes). So θt_i − θb_i =
//! s_i·(60° − αb − αt) = ±38°: every leg spans the same angle Δ = 38°, the top joint ahead
//! (counter-clockwise) of the lower one for even legs and behind it for odd legs. The horizontal
//! distance between a leg's joints at neutral is
//! `r_h = sqrt(rb² + rt² − 2·rb·rt·cos Δ)` = 0.803812 m, and the neutral length
//! `v0 = sqrt(r_h² + z0²)` = 1.362393 m (the file's `v0 = 1.36239254203`).

use washout_kinematics::{Platform, Pose, Vector3, LEGS};

/// The file's `actuators.v0`: used by eq. 6 as given (it agrees with the geometry to 5e-12 m).
const V0_FILE: f64 = 1.362_392_542_03;
const RB: f64 = 1.3;
const RT: f64 = 0.95;
const Z0: f64 = 1.1;
/// Δ = 60° − αb − αt.
const DELTA_DEG: f64 = 60.0 - 10.0 - 12.0;
const BASE_DEG: [f64; LEGS] = [10.0, 110.0, 130.0, 230.0, 250.0, 350.0];
const TOP_DEG: [f64; LEGS] = [48.0, 72.0, 168.0, 192.0, 288.0, 312.0];

fn on_circle(r: f64, deg: f64) -> Vector3<f64> {
    let t = deg.to_radians();
    Vector3::new(r * t.cos(), r * t.sin(), 0.0)
}

/// Leg length when the upper joint is turned `angle_deg` away from its lower joint (about z)
/// and the upper plane is `h` above the lower one: `sqrt(rb² + rt² − 2 rb rt cos(angle) + h²)`.
fn length(angle_deg: f64, h: f64) -> f64 {
    (RB * RB + RT * RT - 2.0 * RB * RT * angle_deg.to_radians().cos() + h * h).sqrt()
}

fn v0_hand() -> f64 {
    length(DELTA_DEG, Z0)
}

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol
}

#[test]
fn generated_joints_match_the_hand_table() {
    let p = Platform::default_ifv();
    assert_eq!(p.z0, Z0);
    for i in 0..LEGS {
        let b = on_circle(RB, BASE_DEG[i]);
        let t = on_circle(RT, TOP_DEG[i]);
        assert!(
            (p.base[i] - b).norm() < 1e-12,
            "lower joint {i}: {} vs {b}",
            p.base[i]
        );
        assert!(
            (p.top[i] - t).norm() < 1e-12,
            "upper joint {i}: {} vs {t}",
            p.top[i]
        );
        assert!(
            close(v0_hand(), V0_FILE, 1e-10),
            "hand v0 {} vs file {V0_FILE}",
            v0_hand()
        );
        assert_eq!(p.v0[i], V0_FILE, "v0[{i}]");
    }
    // Hand arithmetic: cos 38° = 0.788011, r_h² = 1.69 + 0.9025 − 2.47·0.788011 = 0.646113.
    assert!(close(v0_hand(), 1.362_392_542, 1e-9));
}

#[test]
fn neutral_pose_gives_zero_displacement() {
    let p = Platform::default_ifv();
    let d = p.displacements(&Pose::NEUTRAL);
    for i in 0..LEGS {
        assert!(d[i].abs() <= 1e-9, "leg {i}: {}", d[i]);
    }
    assert!(p.check_workspace(&Pose::NEUTRAL).is_ok());
    // Unit legs at neutral climb at z0 / v0.
    for u in p.leg_units(&Pose::NEUTRAL) {
        assert!(close(u.z, Z0 / v0_hand(), 1e-12));
    }
}

#[test]
fn pure_heave_lengthens_all_legs_equally() {
    let p = Platform::default_ifv();
    for dz in [-0.25, -0.1, 0.05, 0.1, 0.25] {
        // v = sqrt(r_h² + (z0 + dz)²) − v0
        let want = length(DELTA_DEG, Z0 + dz) - V0_FILE;
        let d = p.displacements(&Pose {
            z: dz,
            ..Pose::NEUTRAL
        });
        for i in 0..LEGS {
            assert!(
                close(d[i], want, 1e-12),
                "dz {dz}, leg {i}: {} vs {want}",
                d[i]
            );
        }
    }
    // dz = 0.1: sqrt(0.646113 + 1.44) − 1.362393 = 1.444339 − 1.362393 = 0.081946 m.
    let d = p.displacements(&Pose {
        z: 0.1,
        ..Pose::NEUTRAL
    });
    assert!(close(d[0], 0.081_946, 1e-6), "{}", d[0]);
}

#[test]
fn pure_yaw_alternates_between_two_values_and_mirrors_with_its_opposite() {
    let p = Platform::default_ifv();
    for psi_deg in [-25.0, -10.0, 3.0, 12.5, 25.0] {
        let psi = f64::to_radians(psi_deg);
        let d = p.displacements(&Pose {
            yaw: psi,
            ..Pose::NEUTRAL
        });
        // Turning the top by ψ about z opens the even legs' angle to Δ + ψ and closes the odd
        // legs' to Δ − ψ.
        let even = length(DELTA_DEG + psi_deg, Z0) - V0_FILE;
        let odd = length(DELTA_DEG - psi_deg, Z0) - V0_FILE;
        for i in 0..LEGS {
            let want = if i % 2 == 0 { even } else { odd };
            assert!(
                close(d[i], want, 1e-12),
                "yaw {psi_deg}°, leg {i}: {} vs {want}",
                d[i]
            );
        }
        // Positive yaw lengthens the even legs.
        assert_eq!(d[0] > d[1], psi > 0.0);
        // −ψ swaps the two values: d_i(−ψ) = d_{i±1}(ψ) (leg pairs 0–1, 2–3, 4–5).
        let m = p.displacements(&Pose {
            yaw: -psi,
            ..Pose::NEUTRAL
        });
        for i in 0..LEGS {
            let partner = i ^ 1;
            assert!(
                close(m[i], d[partner], 1e-12),
                "leg {i} at −ψ vs leg {partner} at ψ"
            );
        }
    }
}

#[test]
fn pure_surge_is_mirror_symmetric_and_matches_the_joint_table() {
    let p = Platform::default_ifv();
    for dx in [-0.3, -0.12, 0.07, 0.3] {
        let d = p.displacements(&Pose {
            x: dx,
            ..Pose::NEUTRAL
        });
        for i in 0..LEGS {
            // l² = (rt cos θt + dx − rb cos θb)² + (rt sin θt − rb sin θb)² + z0²
            let (tb, tt) = (BASE_DEG[i].to_radians(), TOP_DEG[i].to_radians());
            let lx = RT * tt.cos() + dx - RB * tb.cos();
            let ly = RT * tt.sin() - RB * tb.sin();
            let want = (lx * lx + ly * ly + Z0 * Z0).sqrt() - V0_FILE;
            assert!(
                close(d[i], want, 1e-12),
                "dx {dx}, leg {i}: {} vs {want}",
                d[i]
            );
        }
        // Mirror images about the x–z plane: legs 0–5, 1–4, 2–3.
        for (i, j) in [(0, 5), (1, 4), (2, 3)] {
            assert!(
                close(d[i], d[j], 1e-12),
                "dx {dx}: legs {i}, {j}: {} vs {}",
                d[i],
                d[j]
            );
        }
        // Surge forward: legs whose top lies ahead of the base in x lengthen (legs 0, 5 at
        // 10° → 48°: the top is behind, lx = 0.636 − 1.280 + dx < 0, so they shorten).
        assert_eq!(d[0] < 0.0, dx > 0.0);
    }
}

#[test]
fn jacobian_at_neutral_by_hand() {
    let p = Platform::default_ifv();
    let j = p.jacobian_pose(&Pose::NEUTRAL);
    let jt = p.jacobian_twist(&Pose::NEUTRAL);
    let v0 = v0_hand();
    // The Jacobian uses the true leg length, so v0 here is the geometric one.
    // ∂v/∂z = z0 / v0 for every leg; ∂v/∂ψ = ± rb rt sin Δ / v0 (d/dψ of length(Δ ± ψ)).
    let dyaw = RB * RT * DELTA_DEG.to_radians().sin() / v0;
    for i in 0..LEGS {
        let s = if i % 2 == 0 { 1.0 } else { -1.0 };
        assert!(close(j[(i, 2)], Z0 / v0, 1e-12), "heave column, leg {i}");
        assert!(
            close(j[(i, 5)], s * dyaw, 1e-12),
            "yaw column, leg {i}: {}",
            j[(i, 5)]
        );
        // At neutral E = I, so both Jacobians agree.
        for k in 0..6 {
            assert!(close(j[(i, k)], jt[(i, k)], 1e-15));
        }
    }
}
