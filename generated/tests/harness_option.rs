//! The test-bench entry points are emitted only when asked for: a user's
//! `firmware!("spec.toml")` gets none (so no `#[cfg(feature = ...)]` for a feature its crate
//! does not declare, which rustc would warn about), `harness = "FEATURE"` gets one
//! `step_words` per module and the `HARNESS` list, each behind that feature.

use codegen::generate::{Harness, STANDALONE_HARNESS, generate};

#[test]
fn harness_items_only_when_asked_and_behind_the_named_feature() {
    let spec = model_spec::Spec::bundled().expect("the bundled spec validates");
    let generated = generate(&spec).expect("the bundled spec generates");
    let modules = generated.modules.len();

    let user = generated.items(Harness::Omitted).to_string();
    assert!(!user.contains("step_words"), "no harness entry point");
    assert!(!user.contains("HARNESS"), "no harness list");
    assert!(!user.contains("feature"), "no item behind a feature");

    let bench = generated.items(Harness::Feature("bench")).to_string();
    assert_eq!(bench.matches("feature = \"bench\"").count(), modules + 1);
    assert_eq!(bench.matches("fn step_words").count(), modules);
    assert!(bench.contains("HARNESS"));
    assert!(!bench.contains("feature = \"harness\""));

    // Everything else is the same code.
    assert!(user.len() < bench.len());
    let standalone = generated.items(STANDALONE_HARNESS).to_string();
    assert_eq!(
        standalone.matches("feature = \"harness\"").count(),
        modules + 1
    );
}
