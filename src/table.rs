//! Plain-text tables of the offline commands.
use std::fmt::Write as _;

/// `header`, a rule, `lines` with a second rule before line `rule_at`: the first `left` columns
/// left-aligned, the others right-aligned, two spaces apart, no trailing spaces.
pub fn render(header: &[String], lines: &[Vec<String>], left: usize, rule_at: usize) -> String {
    let mut width: Vec<usize> = header.iter().map(|h| h.chars().count()).collect();
    for l in lines {
        for (i, c) in l.iter().enumerate() {
            width[i] = width[i].max(c.chars().count());
        }
    }
    let mut out = String::new();
    let row = |out: &mut String, cells: &[String]| {
        for (i, c) in cells.iter().enumerate() {
            let pad = " ".repeat(width[i] - c.chars().count());
            if i < left {
                let _ = write!(out, "{c}{pad}");
            } else {
                let _ = write!(out, "{pad}{c}");
            }
            out.push_str(if i + 1 < cells.len() { "  " } else { "" });
        }
        let trimmed = out.trim_end().len();
        out.truncate(trimmed);
        out.push('\n');
    };
    row(&mut out, header);
    let rule = "-".repeat(width.iter().sum::<usize>() + 2 * (width.len() - 1)) + "\n";
    out.push_str(&rule);
    for (i, l) in lines.iter().enumerate() {
        if i == rule_at {
            out.push_str(&rule);
        }
        row(&mut out, l);
    }
    out
}
