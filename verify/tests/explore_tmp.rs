//! Temporary exploration.
use verify::Plant;

#[test]
fn explore() {
    let spec = model_spec::Spec::bundled().expect("spec");
    let mut plant = Plant::from_spec(&spec).expect("plant");
    println!("instructions {}", plant.program_size());
    let u = vec![0.1, 0.0];
    let mut d = vec![0.0; 6];
    let mut best = f64::INFINITY;
    for _ in 0..200 {
    let mut x = vec![0.05, 0.0, 0.0, 0.0, 0.0, 0.0];
    let t0 = std::time::Instant::now();
    for _ in 0..4000 { plant.derivative(&x, &u, &mut d).expect("ok"); x[0] += 1e-9 * d[1]; }
    best = best.min(t0.elapsed().as_secs_f64());
    }
    println!("deriv ns {:.1}", best / 4000.0 * 1e9);
    let mut best = f64::INFINITY;
    for _ in 0..200 {
    let mut x = vec![0.05, 0.0, 0.0, 0.0, 0.0, 0.0];
    let t0 = std::time::Instant::now();
    for _ in 0..1000 { plant.rk4_step(&mut x, &u, 0.001).expect("ok"); }
    best = best.min(t0.elapsed().as_secs_f64());
    }
    println!("rk4 ns {:.1}", best / 1000.0 * 1e9);
}
