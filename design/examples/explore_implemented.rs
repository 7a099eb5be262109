//! Scratch exploration of the implemented loop (not part of the commit).
use design::implemented::{ImplementedLoop, LoopGains, PitchLaw, Scope};
use model_spec::Spec;

fn main() {
    let path = std::env::args().nth(1);
    let spec = match &path {
        Some(p) => Spec::load(std::path::Path::new(p)).expect("spec"),
        None => Spec::bundled().expect("bundled"),
    };
    let report = design::design(&spec);
    let gains = LoopGains {
        kalman: [
            report.kalman.as_ref().unwrap().gain[0],
            report.kalman.as_ref().unwrap().gain[1],
        ],
        pole_placement: report
            .controllers
            .pole_placement
            .as_ref()
            .map(|p| p.k.clone()),
    };
    println!("kalman {:?}", gains.kalman);
    if std::env::var("DEBUG_LMI").is_ok() {
        debug_lmi(&spec, &gains);
        return;
    }
    for law in PitchLaw::declared(&spec) {
        for scope in [Scope::Full, Scope::Balance] {
            match ImplementedLoop::build(&spec, &gains, law, scope) {
                Ok(l) => {
                    let eig = design::linalg::eigenvalues(&l.closed_loop).unwrap();
                    let mut e: Vec<_> = eig
                        .iter()
                        .map(|z| (z.norm(), z.ln() / spec.target.sample_time))
                        .collect();
                    e.sort_by(|a, b| b.0.total_cmp(&a.0));
                    println!(
                        "{} {:?} n={} rho={:.6}",
                        law.name(),
                        scope,
                        l.program.n(),
                        l.spectral_radius().unwrap()
                    );
                    for (r, s) in e.iter().take(6) {
                        println!("   |z|={r:.6}  s={:.3}{:+.3}i", s.re, s.im);
                    }
                    println!("   states {:?}", l.state_names());
                    println!(
                        "   channels {:?}",
                        l.linear
                            .channels
                            .iter()
                            .map(|c| &c.name)
                            .collect::<Vec<_>>()
                    );
                    if scope == Scope::Full {
                        let c = design::implemented::certify::decay_certificate(
                            &spec,
                            &l,
                            &design::certificates::decay::DecayOptions::default(),
                        );
                        println!(
                            "   DECAY holds={} value={:?}\n     {}",
                            c.certificate.holds, c.certificate.value, c.certificate.detail
                        );
                    }
                    if scope == Scope::Balance
                        && !matches!(law, PitchLaw::Pid | PitchLaw::Backstepping)
                    {
                        let (deg, t) = linear_region(&l, &spec, 1.0 - 1e-4);
                        println!("   linear idle region {deg:.2} deg in {t:.3} s");
                    }
                }
                Err(e) => println!("{} {:?}: error {e}", law.name(), scope),
            }
        }
    }
}

pub fn linear_region(l: &ImplementedLoop, spec: &Spec, rho2: f64) -> (f64, f64) {
    use design::lmi::{AffineMatrix, AffineScalar, LmiProblem, SolveOptions};
    use nalgebra::DMatrix;
    let n = l.program.n();
    let a = &l.closed_loop;
    let mut d = DMatrix::<f64>::zeros(n, 1);
    d[(l.program.state_index("theta").unwrap(), 0)] = 1.0;
    d[(l.program.state_index("@theta_hat").unwrap(), 0)] = 1.0;
    let mut problem = LmiProblem::new();
    let q = problem.add_symmetric("Q", n);
    let t = problem.add_scalar("t");
    let closed = q.expr().left_mul(a).unwrap();
    let block = AffineMatrix::block(vec![
        vec![q.expr().scale(rho2), closed.transpose()],
        vec![closed, q.expr()],
    ])
    .unwrap();
    problem
        .require_psd(
            "c",
            block
                .sub(&AffineMatrix::constant(
                    DMatrix::identity(2 * n, 2 * n) * 1e-7,
                ))
                .unwrap(),
        )
        .unwrap();
    problem
        .require_psd("d", q.expr().sub(&t.times(&(&d * d.transpose()))).unwrap())
        .unwrap();
    // limits: channels and idle as linear rows over xi
    let mut rows: Vec<(String, DMatrix<f64>, f64)> = Vec::new();
    let lin = &l.linear;
    let mut outs: Vec<DMatrix<f64>> = Vec::new();
    let elim = |row: &DMatrix<f64>, outs: &[DMatrix<f64>]| {
        let mut r = row.columns(0, n).into_owned();
        for (i, o) in outs.iter().enumerate() {
            let w = row[(0, n + i)];
            if w != 0.0 {
                r += o * w;
            }
        }
        r
    };
    for c in &lin.channels {
        let o = elim(&c.input, &outs);
        rows.push((c.name.clone(), o.clone(), c.hi.min(-c.lo)));
        outs.push(o);
    }
    for i in &lin.idle {
        let r = elim(&i.row, &outs);
        rows.push((
            format!("{} {}", i.signal, i.reason),
            r,
            (i.hi - i.value_at_upright).min(i.value_at_upright - i.lo),
        ));
    }
    for (k, s) in spec.states.iter().enumerate() {
        if let Some(j) = l.program.state_index(&s.name) {
            let mut r = DMatrix::zeros(1, n);
            r[(0, j)] = 1.0;
            rows.push((s.name.clone(), r, s.range[0].abs().min(s.range[1].abs())));
            let _ = k;
        }
    }
    for (name, r, b) in &rows {
        let mut sc = AffineScalar::constant(b * b);
        let qa = q
            .expr()
            .left_mul(r)
            .unwrap()
            .right_mul(&r.transpose())
            .unwrap();
        sc = sc.sub(&qa.entry(0, 0).unwrap());
        problem.require_nonneg(name, sc).unwrap();
    }
    problem.maximize(AffineScalar::from(t)).unwrap();
    let start = std::time::Instant::now();
    let sol = problem.solve(&SolveOptions::default()).unwrap();
    let el = start.elapsed().as_secs_f64();
    let tv = sol.value_of_scalar(&t);
    let qv = sol.value_of_symmetric(&q);
    // which constraints bind
    for (name, r, b) in &rows {
        let v = (r * &qv * r.transpose())[(0, 0)].sqrt();
        if v > 0.95 * b {
            println!("      binds: {name} {v:.4} / {b:.4}");
        }
    }
    println!("    status {} iters {}", sol.status, sol.iterations);
    (tv.max(0.0).sqrt().to_degrees(), el)
}

pub fn debug_lmi(spec: &Spec, gains: &LoopGains) {
    use design::certificates::decay::{DecayOptions, common_decay};
    let l = ImplementedLoop::build(spec, gains, PitchLaw::PolePlacement, Scope::Balance).unwrap();
    let a = l.closed_loop.clone();
    println!("A = {a:.4}");
    let (b, d) = design::linalg::balanced(&a);
    println!("scale {d:?}");
    let mut opts = DecayOptions::default();
    for (label, m) in [("raw", a.clone()), ("balanced", b.clone())] {
        let r = common_decay("x", &[m.clone()], &opts);
        println!("{label}: {} {}", r.certificate.holds, r.certificate.detail);
    }
    {
        let n = a.nrows();
        let names = l.state_names();
        let idx = |s: &str| names.iter().position(|x| x == s).unwrap();
        let mut t = nalgebra::DMatrix::<f64>::identity(n, n);
        for (copy, orig) in [
            ("@theta_hat", "theta"),
            ("@x_prev", "x"),
            ("@u_prev.C", "@torque_prev"),
        ] {
            t[(idx(copy), idx(orig))] = -1.0;
        }
        let ti = t.clone().try_inverse().unwrap();
        let a2 = &t * &a * &ti;
        let (b2, d2) = design::linalg::balanced(&a2);
        println!("diff scale {:?}", d2.as_slice());
        let q = nalgebra::DMatrix::<f64>::identity(n, n);
        for rho in [0.999, 0.9960] {
            let sol = design::linalg::lyap_discrete(&(b2.transpose() / rho), &q).unwrap();
            let e = nalgebra::SymmetricEigen::new(sol.x.clone()).eigenvalues;
            println!("diff coords rho {rho} stein P eig {:?}", e.as_slice());
            let r = common_decay(
                "x",
                &[b2.clone() / rho * 0.99999],
                &DecayOptions {
                    bisection_steps: 0,
                    ..DecayOptions::default()
                },
            );
            println!(
                "  lmi {} {}",
                r.certificate.holds, r.certificate.solver_status
            );
        }
        let r = common_decay("x", &[b2.clone()], &DecayOptions::default());
        println!("  bisection {}", r.certificate.detail);
    }
    {
        let n = b.nrows();
        let q = nalgebra::DMatrix::<f64>::identity(n, n);
        let sol = design::linalg::lyap_discrete(&(b.transpose() / 0.999), &q).unwrap();
        let e = nalgebra::SymmetricEigen::new(sol.x.clone()).eigenvalues;
        println!("stein P eig {:?}", e.as_slice());
        let sv = nalgebra::SVD::new(b.clone(), false, false).singular_values;
        println!("A sv {:?}", sv.as_slice());
    }
    for rho in [0.9999, 0.999, 0.998, 0.997, 0.996] {
        for strict in [1e-7, 1e-3, 1.0] {
            let r = common_decay(
                "x",
                &[b.clone() / rho * 0.99999],
                &DecayOptions {
                    bisection_steps: 0,
                    strictness: strict,
                    ..DecayOptions::default()
                },
            );
            println!(
                "scaled by 1/{rho} strict {strict}: {} {} {}",
                r.certificate.holds, r.certificate.solver_status, r.certificate.detail
            );
        }
    }
}
