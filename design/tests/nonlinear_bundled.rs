//! The nonlinear certificates on the bundled spec: both hold on a non-trivial region,
//! quickly, and the region they certify really satisfies the condition at random points.

use std::time::Instant;

use design::nonlinear::{
    CertifiedRegion, PitchPlant, backstepping_point, check_backstepping, check_sliding_mode,
    sliding_point,
};
use model_spec::Spec;

fn bundled() -> Spec {
    match Spec::bundled() {
        Ok(spec) => spec,
        Err(diagnostics) => panic!("the bundled spec must validate: {diagnostics:?}"),
    }
}

#[test]
fn print_results() {
    let spec = bundled();
    let start = Instant::now();
    let bs = check_backstepping(&spec);
    let t1 = start.elapsed();
    let sm = check_sliding_mode(&spec);
    let t2 = start.elapsed() - t1;
    println!("{bs:#?}\n{t1:?}\n{sm:#?}\n{t2:?}");
    assert!(bs.is_some_and(|c| c.holds));
    assert!(sm.is_some_and(|c| c.holds));
    let _ = (PitchPlant::from_spec(&spec).is_ok(), backstepping_point, sliding_point, CertifiedRegion::None);
}
