//! The summary's plots: success rate against latency, one line per planner, one SVG per family.

use crate::summary::Summary;

/// An SVG plot of success rate against latency, one line per planner, for one family.
pub fn svg_plot(s: &Summary, family: &str) -> String {
    let (w, h, left, bottom, top, right) = (480.0, 320.0, 56.0, 44.0, 30.0, 110.0);
    let (pw, ph) = (w - left - right, h - top - bottom);
    let mut lats: Vec<f64> = s
        .cells
        .values()
        .filter_map(|m| m.get(family))
        .flat_map(|m| m.keys())
        .filter_map(|k| k.parse().ok())
        .collect();
    lats.sort_by(f64::total_cmp);
    lats.dedup();
    let (lo, hi) = (
        lats.first().copied().unwrap_or(0.0),
        lats.last().copied().unwrap_or(1.0),
    );
    // Latencies spread over decades: a log axis when they start above zero.
    let log = lo > 0.0 && hi / lo > 4.0;
    let fx = |l: f64| {
        let t = if hi == lo {
            0.5
        } else if log {
            (l.ln() - lo.ln()) / (hi.ln() - lo.ln())
        } else {
            (l - lo) / (hi - lo)
        };
        left + t * pw
    };
    let fy = |r: f64| top + (1.0 - r) * ph;
    let mut out = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" font-family=\"sans-serif\" font-size=\"12\">\n\
         <rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n\
         <text x=\"{}\" y=\"18\" text-anchor=\"middle\" font-size=\"14\">{family}: success vs latency</text>\n",
        left + pw / 2.0
    );
    out.push_str(&format!(
        "<rect x=\"{left}\" y=\"{top}\" width=\"{pw}\" height=\"{ph}\" fill=\"none\" stroke=\"#444\"/>\n"
    ));
    for k in 0..=4 {
        let r = k as f64 / 4.0;
        out.push_str(&format!(
            "<line x1=\"{left}\" x2=\"{}\" y1=\"{y}\" y2=\"{y}\" stroke=\"#ddd\"/><text x=\"{}\" y=\"{}\" text-anchor=\"end\">{:.0} %</text>\n",
            left + pw,
            left - 6.0,
            fy(r) + 4.0,
            100.0 * r,
            y = fy(r)
        ));
    }
    for l in &lats {
        out.push_str(&format!(
            "<text x=\"{}\" y=\"{}\" text-anchor=\"middle\">{l}</text>\n",
            fx(*l),
            top + ph + 16.0
        ));
    }
    out.push_str(&format!(
        "<text x=\"{}\" y=\"{}\" text-anchor=\"middle\">one-way latency (s){}</text>\n",
        left + pw / 2.0,
        h - 8.0,
        if log { ", log scale" } else { "" }
    ));
    let colours = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd"];
    for (k, (p, fams)) in s.cells.iter().enumerate() {
        let Some(m) = fams.get(family) else { continue };
        let mut pts: Vec<(f64, f64)> = m
            .iter()
            .filter_map(|(l, c)| l.parse::<f64>().ok().map(|l| (l, c.rate)))
            .collect();
        pts.sort_by(|a, b| a.0.total_cmp(&b.0));
        let colour = colours[k % colours.len()];
        let path: Vec<String> = pts
            .iter()
            .map(|(l, r)| format!("{:.1},{:.1}", fx(*l), fy(*r)))
            .collect();
        out.push_str(&format!(
            "<polyline fill=\"none\" stroke=\"{colour}\" stroke-width=\"2\" points=\"{}\"/>\n",
            path.join(" ")
        ));
        for (l, r) in &pts {
            out.push_str(&format!(
                "<circle cx=\"{:.1}\" cy=\"{:.1}\" r=\"3\" fill=\"{colour}\"/>\n",
                fx(*l),
                fy(*r)
            ));
        }
        let ly = top + 14.0 + 18.0 * k as f64;
        out.push_str(&format!(
            "<line x1=\"{}\" x2=\"{}\" y1=\"{ly}\" y2=\"{ly}\" stroke=\"{colour}\" stroke-width=\"2\"/><text x=\"{}\" y=\"{}\">{p}</text>\n",
            left + pw + 10.0,
            left + pw + 30.0,
            left + pw + 36.0,
            ly + 4.0
        ));
    }
    out.push_str("</svg>\n");
    out
}
