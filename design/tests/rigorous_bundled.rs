//! The rigorous proofs of the bundled spec's certificates: the acceptance figures of issue 14.

use design::design;
use model_spec::Spec;

fn bundled_report() -> design::DesignReport {
    let spec = match Spec::bundled() {
        Ok(spec) => spec,
        Err(diagnostics) => panic!("the bundled spec must validate:\n{diagnostics}"),
    };
    design(&spec)
}

#[test]
fn every_lmi_certificate_of_the_bundled_spec_is_proven() {
    let report = bundled_report();
    for certificate in &report.certificates {
        println!(
            "{}: holds {} value {:?} rigorous {:?}",
            certificate.name, certificate.holds, certificate.value, certificate.rigorous
        );
    }
    for certificate in &report.certificates {
        assert!(
            certificate.rigorous.holds,
            "{} is not proven: {}",
            certificate.name, certificate.rigorous.detail
        );
    }
}
