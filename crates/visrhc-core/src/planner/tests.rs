use super::*;
use std::f64::consts::FRAC_PI_2;

fn seed_camera() -> Camera {
    Camera::new(0.008, (-0.0023, 0.0023), (-0.0026, 0.0026))
}

fn seed_points() -> Vec<Vector3<f64>> {
    vec![
        Vector3::new(0.1, 0.1, -0.1),
        Vector3::new(-0.1, 0.1, 0.0),
        Vector3::new(-0.1, -0.1, 0.0),
        Vector3::new(0.1, -0.1, 0.0),
    ]
}

fn seed_g_cd0() -> Pose {
    Pose::from_parts(Vector3::new(0.2, 0.2, -1.35), Vector3::zeros())
}

fn seed_g_cdf() -> Pose {
    Pose::from_parts(
        Vector3::new(-0.23, -0.3, -1.35),
        Vector3::new(0.0, 0.0, FRAC_PI_2),
    )
}

#[test]
fn explore_seed() {
    let path = plan_path(
        seed_camera(),
        seed_points(),
        seed_g_cdf(),
        seed_g_cd0(),
        NavigationSettings::default(),
        6.0,
        0.002,
    )
    .unwrap();
    let n = path.t.len();
    for k in (0..n).step_by(150) {
        let g = path.g_cd[k];
        let e = (seed_g_cdf().inverse() * g).log();
        println!(
            "t {:.3} z {:.5} p {:.4?} phi {:.3e} margin {:.4} |V| {:.3e} err {:.3e}",
            path.t[k],
            g.pos.z,
            g.pos.as_slice(),
            path.phi[k],
            path.margin[k],
            path.v_cd[k].norm(),
            e.norm()
        );
    }
    println!("{:#?}", path.status);
    let zs: Vec<f64> = path.g_cd.iter().map(|g| g.pos.z).collect();
    println!(
        "z min {} max {}",
        zs.iter().cloned().fold(f64::INFINITY, f64::min),
        zs.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
    );
    let gf = path.g_cd[n - 1];
    println!(
        "final pos err {:e} rot err {:e}",
        (gf.pos - seed_g_cdf().pos).norm(),
        crate::lie::so3_log(&(seed_g_cdf().rot.transpose() * gf.rot)).norm()
    );
}
