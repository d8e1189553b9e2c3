//! Comparing a regenerated tree of result files with the committed one:
//! text must match exactly except numbers, which must agree to a relative
//! tolerance.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// Relative tolerance on numbers (`reproduce --check`).
pub(crate) const TOLERANCE: f64 = 1e-9;

/// A piece of a text file: a number or the text between numbers.
#[derive(Debug, PartialEq)]
enum Token<'a> {
    Number(f64, &'a str),
    Text(&'a str),
}

/// Splits text into numbers (as Rust and JSON write them, including `NaN`
/// and `inf`) and the text between them.
fn tokens(text: &str) -> Vec<Token<'_>> {
    let bytes = text.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    let mut text_start = 0;
    while i < bytes.len() {
        let starts_number = bytes[i].is_ascii_digit()
            || ((bytes[i] == b'-' || bytes[i] == b'.')
                && bytes.get(i + 1).is_some_and(u8::is_ascii_digit));
        // A number never starts inside an identifier such as `x1`.
        let inside_word = i > 0 && (bytes[i - 1].is_ascii_alphabetic() || bytes[i - 1] == b'_');
        if starts_number && !inside_word {
            let start = i;
            i += 1;
            while i < bytes.len() {
                let c = bytes[i];
                let exponent_sign = (c == b'-' || c == b'+') && matches!(bytes[i - 1], b'e' | b'E');
                if c.is_ascii_digit() || c == b'.' || c == b'e' || c == b'E' || exponent_sign {
                    i += 1;
                } else {
                    break;
                }
            }
            let literal = &text[start..i];
            if let Ok(v) = literal.parse::<f64>() {
                if text_start < start {
                    out.push(Token::Text(&text[text_start..start]));
                }
                out.push(Token::Number(v, literal));
                text_start = i;
            }
        } else {
            i += 1;
        }
    }
    if text_start < text.len() {
        out.push(Token::Text(&text[text_start..]));
    }
    out
}

fn numbers_agree(a: f64, b: f64) -> bool {
    a == b || (a - b).abs() <= TOLERANCE * a.abs().max(b.abs())
}

/// The first difference between two texts beyond the tolerance, described
/// with its line number.
pub(crate) fn first_difference(expected: &str, actual: &str) -> Option<String> {
    let (te, ta) = (tokens(expected), tokens(actual));
    let line_of = |text: &str, token: &Token<'_>| {
        let ptr = match token {
            Token::Number(_, s) | Token::Text(s) => s.as_ptr() as usize,
        };
        text[..ptr - text.as_ptr() as usize].matches('\n').count() + 1
    };
    for (e, a) in te.iter().zip(&ta) {
        match (e, a) {
            (Token::Number(x, xs), Token::Number(y, ys)) => {
                if !numbers_agree(*x, *y) {
                    return Some(format!(
                        "line {}: committed {xs}, regenerated {ys} (relative difference {:.3e})",
                        line_of(actual, a),
                        (x - y).abs() / x.abs().max(y.abs())
                    ));
                }
            }
            (Token::Text(x), Token::Text(y)) if x == y => {}
            _ => {
                let show = |t: &Token<'_>| match t {
                    Token::Number(_, s) | Token::Text(s) => s.chars().take(60).collect::<String>(),
                };
                return Some(format!(
                    "line {}: committed {:?}, regenerated {:?}",
                    line_of(actual, a),
                    show(e),
                    show(a)
                ));
            }
        }
    }
    (te.len() != ta.len()).then(|| {
        format!(
            "lengths differ: committed {} tokens, regenerated {}",
            te.len(),
            ta.len()
        )
    })
}

fn files_under(root: &Path) -> Result<BTreeSet<PathBuf>, String> {
    let mut out = BTreeSet::new();
    let mut stack = vec![root.to_path_buf()];
    while let Some(dir) = stack.pop() {
        let entries = std::fs::read_dir(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        for entry in entries {
            let path = entry.map_err(|e| format!("{}: {e}", dir.display()))?.path();
            if path.is_dir() {
                stack.push(path);
            } else if let Ok(rel) = path.strip_prefix(root) {
                out.insert(rel.to_path_buf());
            }
        }
    }
    Ok(out)
}

/// Compares every file of `regenerated` with `committed`. Returns the list
/// of problems (empty when they agree).
pub(crate) fn compare_trees(committed: &Path, regenerated: &Path) -> Result<Vec<String>, String> {
    let old = if committed.exists() {
        files_under(committed)?
    } else {
        BTreeSet::new()
    };
    let new = files_under(regenerated)?;
    let mut problems = Vec::new();
    for missing in new.difference(&old) {
        problems.push(format!(
            "{}: not committed",
            committed.join(missing).display()
        ));
    }
    for extra in old.difference(&new) {
        problems.push(format!(
            "{}: committed but no longer generated",
            committed.join(extra).display()
        ));
    }
    for rel in new.intersection(&old) {
        let read =
            |p: PathBuf| std::fs::read_to_string(&p).map_err(|e| format!("{}: {e}", p.display()));
        let (expected, actual) = (read(committed.join(rel))?, read(regenerated.join(rel))?);
        if expected != actual
            && let Some(diff) = first_difference(&expected, &actual)
        {
            problems.push(format!("{}: {diff}", committed.join(rel).display()));
        }
    }
    Ok(problems)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tokenises_numbers_and_text() {
        let t = tokens("t,agent,x1\n0.1,2,-3.5e-7,NaN");
        assert_eq!(t[0], Token::Text("t,agent,x1\n"));
        assert_eq!(t[1], Token::Number(0.1, "0.1"));
        assert_eq!(t[5], Token::Number(-3.5e-7, "-3.5e-7"));
    }

    #[test]
    fn tolerant_on_numbers_strict_on_text() {
        assert_eq!(first_difference("a 1.0 b", "a 1.0000000000001 b"), None);
        let d = first_difference("a 1.0 b", "a 1.001 b").unwrap();
        assert!(d.contains("1.001"), "{d}");
        assert!(first_difference("a 1.0 b", "a 1.0 c").is_some());
        assert!(first_difference("x\ny 2", "x\ny 2 3").is_some());
        assert_eq!(first_difference("0.0", "0.0"), None);
    }
}
