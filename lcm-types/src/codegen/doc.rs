//! Schema doc comments as Rust `///` lines that rustdoc will not try to run as doctests.

/// Renders `docs` as `///` lines, each prefixed by `indent`.
///
/// Common indentation is removed; remaining indentation is capped at three spaces (four would
/// start a Rust doctest), and code fences without a language become `text` fences.
pub fn doc_lines(docs: &[String], indent: &str) -> String {
    let lines: Vec<String> = docs
        .iter()
        .flat_map(|d| d.split('\n').map(str::to_string).collect::<Vec<_>>())
        .map(|l| l.replace('\t', "    ").trim_end().to_string())
        .collect();
    let common = lines
        .iter()
        .filter(|l| !l.is_empty())
        .map(|l| leading_spaces(l))
        .min()
        .unwrap_or(0);
    let mut out = String::new();
    let mut in_fence = false;
    for l in &lines {
        let l = &l[leading_spaces(l).min(common)..];
        let trimmed = l.trim_start_matches(' ');
        let text = if trimmed.starts_with("```") {
            let fence = if !in_fence && trimmed.trim_end_matches('`').is_empty() {
                "```text".to_string()
            } else {
                trimmed.to_string()
            };
            in_fence = !in_fence;
            fence
        } else if in_fence {
            l.to_string()
        } else {
            let spaces = leading_spaces(l).min(3);
            format!("{}{}", " ".repeat(spaces), trimmed)
        };
        if text.is_empty() {
            out.push_str(&format!("{indent}///\n"));
        } else {
            out.push_str(&format!("{indent}/// {text}\n"));
        }
    }
    out
}

fn leading_spaces(l: &str) -> usize {
    l.bytes().take_while(|&b| b == b' ').count()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dedents_and_defuses_doctests() {
        let docs: Vec<String> = [" A thing.", "", "     indented code", " ```", " x", " ```"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        assert_eq!(
            doc_lines(&docs, "    "),
            "    /// A thing.\n    ///\n    ///    indented code\n    /// ```text\n    /// x\n    /// ```\n"
        );
        assert_eq!(doc_lines(&[], ""), "");
    }
}
