//! Temporary exploration.
use design::nonlinear::{PitchPlant, backstepping_point};
use model_spec::Spec;

#[test]
fn explore() {
    let spec = Spec::bundled().ok().unwrap_or_else(|| panic!());
    let plant = PitchPlant::from_spec(&spec).unwrap_or_else(|e| panic!("{e}"));
    let gains = spec.controllers.backstepping.clone().unwrap_or_else(|| panic!());
    for c in [0.03f64, 0.045, 0.049, 0.05, 0.055, 0.06] {
        let (mut max_ct, mut max_vd, mut arg) = (0.0f64, f64::NEG_INFINITY, (0.0, 0.0, 0.0));
        let n = 60;
        for i in 0..=n { for j in 0..=n { for l in 0..=n {
            let u = -1.0 + 2.0 * i as f64 / n as f64;
            let v = -1.0 + 2.0 * j as f64 / n as f64;
            let w = -1.0 + 2.0 * l as f64 / n as f64;
            let r = u*u+v*v+w*w; if r > 1.0 || r < 1e-9 { continue; }
            let e1 = (2.0*c).sqrt()*u; let e2 = (2.0*c).sqrt()*v; let z1 = (2.0*c/gains.c1).sqrt()*w;
            let theta = -e1; let rate = gains.k1*e1 + gains.c1*z1 - e2;
            let p = backstepping_point(&plant, &gains, theta, rate, z1, true).unwrap_or_else(|e| panic!("{e}"));
            max_ct = max_ct.max(p.torque_demand.abs());
            let ratio = p.v2_dot / (e1*e1+e2*e2);
            if ratio > max_vd { max_vd = ratio; arg = (theta, rate, z1); }
        }}}
        println!("c={c} max|CT|={max_ct:.3} max Vdot/(e1²+e2²)={max_vd:.4} at {arg:?}");
    }
}
