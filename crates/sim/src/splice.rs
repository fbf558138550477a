//! Editing a controller configuration's TOML text table by table, its comments kept.

/// `doc` with its table `[name]` (and its sub-tables `[name.…]`) replaced by `table`, the rest
/// (comments included) kept; `table` appended when `doc` has no such table.
pub fn splice_table(doc: &str, name: &str, table: &str) -> String {
    let header = format!("[{name}]");
    let sub = format!("[{name}.");
    let lines: Vec<&str> = doc.lines().collect();
    let is_header = |l: &str| {
        let t = l.trim_start();
        t.starts_with('[') && !t.starts_with("[[") && t.contains(']') && !t.contains('=')
    };
    let Some(start) = lines.iter().position(|l| l.trim() == header) else {
        let mut out = doc.trim_end().to_string();
        out.push_str("\n\n");
        out.push_str(table.trim_end());
        out.push('\n');
        return out;
    };
    let mut end = lines[start + 1..]
        .iter()
        .position(|l| is_header(l) && !l.trim().starts_with(&sub))
        .map(|i| start + 1 + i)
        .unwrap_or(lines.len());
    // Keep the comment block (and blank lines) directly above the next header.
    while end > start + 1 && {
        let t = lines[end - 1].trim();
        t.starts_with('#') || t.is_empty()
    } {
        end -= 1;
    }
    while end < lines.len() && lines[end].trim().is_empty() {
        end += 1;
    }
    let mut out = String::new();
    for l in &lines[..start] {
        out.push_str(l);
        out.push('\n');
    }
    out.push_str(table.trim_end());
    out.push_str("\n\n");
    for l in &lines[end..] {
        out.push_str(l);
        out.push('\n');
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A table with sub-tables is replaced whole; the comment block above the next table and
    /// every other table stay; an absent table is appended.
    #[test]
    fn splice_replaces_a_table_and_its_sub_tables() {
        let doc =
            "a = 1\n\n[mpc]\nx = 1\n\n[mpc.predictor]\nw = [1]\n\n# next\n[perception]\ny = 2\n";
        let out = splice_table(doc, "mpc.predictor", "[mpc.predictor]\nw = [2]\n");
        assert_eq!(
            out,
            "a = 1\n\n[mpc]\nx = 1\n\n[mpc.predictor]\nw = [2]\n\n# next\n[perception]\ny = 2\n"
        );
        let out = splice_table(doc, "mpc", "[mpc]\nx = 3\n");
        assert_eq!(
            out,
            "a = 1\n\n[mpc]\nx = 3\n\n# next\n[perception]\ny = 2\n"
        );
        let out = splice_table("a = 1\n", "classical", "[classical]\nb = 2\n");
        assert_eq!(out, "a = 1\n\n[classical]\nb = 2\n");
    }
}
