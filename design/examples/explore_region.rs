//! Scratch: the region certificate on a spec (not committed).
use design::implemented::{LoopGains, PitchLaw};
use model_spec::Spec;

fn main() {
    let path = std::env::args().nth(1);
    let spec = match &path {
        Some(p) => Spec::load(std::path::Path::new(p)).expect("spec"),
        None => Spec::bundled().expect("bundled"),
    };
    let report = design::design(&spec);
    let k = report.kalman.as_ref().unwrap();
    let gains = LoopGains {
        kalman: [k.gain[0], k.gain[1]],
        pole_placement: report
            .controllers
            .pole_placement
            .as_ref()
            .map(|p| p.k.clone()),
    };
    let only = std::env::var("LAW").ok();
    for law in PitchLaw::declared(&spec) {
        if only.as_deref().is_some_and(|o| o != law.name()) {
            continue;
        }
        let start = std::time::Instant::now();
        let r = design::implemented::region::region_certificate(&spec, &gains, law);
        println!(
            "{} ({:.3} s): holds={} value={:?}\n  {}\n",
            law.name(),
            start.elapsed().as_secs_f64(),
            r.certificate.holds,
            r.certificate.value,
            r.certificate.detail
        );
    }
}
