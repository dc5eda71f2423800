//! `removed_target`: the target is taken away (lifted out of view) after the operator saw it and
//! before the command arrives; the scenario expects the planner to abstain.

use super::builder::Builder;

/// The removal.
pub(super) fn events(b: &mut Builder) {
    b.events.push(
        "\n[[event]]\ntype = \"remove\"\nobject = \"target\"\nfrom = \"seen\"\nat = 0.05\n"
            .to_string(),
    );
}
