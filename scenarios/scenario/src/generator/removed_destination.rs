//! `removed_destination`: the destination is taken away (lifted out of view) after the operator
//! saw it and before the command arrives; half the time another object of its class but another
//! colour stays on the table (`dest=twin`), which the instruction (naming the destination by its
//! colour) does not fit. The scenario expects the planner to abstain, `not_found`.

use super::builder::Builder;

/// The removal.
pub(super) fn events(b: &mut Builder) {
    b.events.push(
        "\n[[event]]\ntype = \"remove\"\nobject = \"dest\"\nfrom = \"seen\"\nat = 0.05\n"
            .to_string(),
    );
}
