//! Mutations of valid input documents for property tests: what a hand edit, a bad merge or a cut
//! transfer does to a file.

use proptest::prelude::*;

/// `text` with up to five edits: characters deleted, replaced or inserted, or the tail cut.
pub fn mutated(text: String) -> impl Strategy<Value = String> {
    let edits =
        proptest::collection::vec((any::<prop::sample::Index>(), 0u8..4, any::<char>()), 1..6);
    edits.prop_map(move |edits| {
        let mut c: Vec<char> = text.chars().collect();
        for (at, kind, ch) in edits {
            if c.is_empty() {
                break;
            }
            let i = at.index(c.len());
            match kind {
                0 => {
                    c.remove(i);
                }
                1 => c[i] = ch,
                2 => c.insert(i, ch),
                _ => c.truncate(i),
            }
        }
        c.into_iter().collect()
    })
}

/// `text` with one line's value replaced by `value` (a line `key = …` picked by `at`), the edit a
/// person makes to a TOML file.
pub fn with_value(text: &str, at: prop::sample::Index, value: &str) -> String {
    let lines: Vec<&str> = text.lines().collect();
    let keyed: Vec<usize> = (0..lines.len())
        .filter(|k| lines[*k].contains(" = ") && !lines[*k].trim_start().starts_with('#'))
        .collect();
    if keyed.is_empty() {
        return text.to_string();
    }
    let k = keyed[at.index(keyed.len())];
    let key = lines[k].split(" = ").next().unwrap_or_default();
    let mut out: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
    out[k] = format!("{key} = {value}");
    out.join("\n")
}
