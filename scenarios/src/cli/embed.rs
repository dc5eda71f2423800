//! `stovsg embed`: the text encoder's embeddings of phrases and their cosine similarities.

use anyhow::Result;

use super::Globals;

/// Options of `embed`.
#[derive(clap::Args)]
pub(crate) struct Args {
    /// Phrases.
    #[arg(required = true)]
    texts: Vec<String>,
    /// Print JSON: the encoder's name and every embedding.
    #[arg(long)]
    json: bool,
}

/// Prints the embeddings.
pub(super) fn run(a: Args, g: &Globals) -> Result<()> {
    let e = g.encoders()?;
    let vs: Vec<Vec<f32>> = a
        .texts
        .iter()
        .map(|t| e.text.encode(t))
        .collect::<Result<_, _>>()?;
    if a.json {
        let items: Vec<_> = a
            .texts
            .iter()
            .zip(&vs)
            .map(|(t, v)| serde_json::json!({"text": t, "embedding": v}))
            .collect();
        outln!(
            "{}",
            serde_json::json!({"encoder": e.text.name(), "dim": vs[0].len(), "embeddings": items})
        );
        return Ok(());
    }
    outln!("encoder: {} ({} dimensions)", e.text.name(), vs[0].len());
    for (t, v) in a.texts.iter().zip(&vs) {
        let head: Vec<String> = v.iter().take(6).map(|x| format!("{x:+.4}")).collect();
        outln!("{t:?}: [{}, ...]", head.join(", "));
    }
    if a.texts.len() > 1 {
        outln!("cosine similarity:");
        for (i, x) in vs.iter().enumerate() {
            let row: Vec<String> = vs
                .iter()
                .map(|y| format!("{:6.3}", stovsg_perception::features::cosine(x, y)))
                .collect();
            outln!("  {:>3} {}  {:?}", i, row.join(" "), a.texts[i]);
        }
    }
    Ok(())
}
