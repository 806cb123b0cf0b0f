//! modelDescription.xml of small models, pinned: one snapshot per case (the model and its
//! parameters, then the XML).

use afc_fmi::{model_description, Info};
use afc_runtime::Model;

fn describe(model: &dyn Model, settings: &[(&str, Option<usize>, f64)]) -> String {
    let info = Info {
        guid: "{00000000-0000-0000-0000-000000000000}",
        identifier: model.name(),
        description: "a test export",
        generation_tool: "afc (test)",
        settings,
    };
    model_description(model, &info)
}

/// Scalars only: a gearbox's inputs, states, outputs and parameters.
#[test]
fn a_gearbox() {
    let model = generated::gearbox::Model::default();
    insta::assert_snapshot!(describe(&model, &[]));
}

/// Arrays: a three-element chain's states, array parameters element by element, its size as a
/// constant, and the Jacobian's dependencies per row.
#[test]
fn a_chain_of_three_elements() {
    let mut model = generated::chain::Model::default();
    model.set("n", None, 3.0).expect("n is a size");
    insta::assert_snapshot!(describe(&model, &[("n", None, 3.0)]));
}
