//! Number and agent-list formatting shared by the reports.

/// Lists longer than this are cut short in reports (`1, 2, …, and 9998 more`).
const LIST_LIMIT: usize = 20;

/// `x` with about six significant digits: fixed notation for moderate
/// magnitudes, scientific otherwise.
pub(crate) fn number(x: f64) -> String {
    if x == 0.0 {
        return "0".into();
    }
    if !x.is_finite() {
        return format!("{x}");
    }
    let exponent = x.abs().log10().floor();
    if !(-4.0..7.0).contains(&exponent) {
        return format!("{x:.5e}");
    }
    let decimals = (5.0 - exponent).max(0.0) as usize;
    trim_zeros(format!("{x:.decimals$}"))
}

/// `x` with at most `decimals` decimals, trailing zeros dropped (`-0` is `0`).
pub(crate) fn fixed(x: f64, decimals: usize) -> String {
    let text = trim_zeros(format!("{x:.decimals$}"));
    if text == "-0" { "0".into() } else { text }
}

fn trim_zeros(text: String) -> String {
    if text.contains('.') && !text.contains('e') {
        text.trim_end_matches('0').trim_end_matches('.').to_owned()
    } else {
        text
    }
}

/// 0-based agent indices as 1-based numbers, `1, 2, 3`, cut short when long.
pub(crate) fn agents(indices: &[usize]) -> String {
    let mut shown: Vec<String> = indices
        .iter()
        .take(LIST_LIMIT)
        .map(|i| (i + 1).to_string())
        .collect();
    if indices.len() > LIST_LIMIT {
        shown.push(format!("… and {} more", indices.len() - LIST_LIMIT));
    }
    shown.join(", ")
}

/// Groups of 0-based agents as `{1, 2} {4, 5, 6}`, cut short when many.
pub(crate) fn groups(groups: &[Vec<usize>]) -> String {
    let mut shown: Vec<String> = groups
        .iter()
        .take(LIST_LIMIT)
        .map(|g| format!("{{{}}}", agents(g)))
        .collect();
    if groups.len() > LIST_LIMIT {
        shown.push(format!("… and {} more groups", groups.len() - LIST_LIMIT));
    }
    shown.join(" ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers() {
        assert_eq!(number(0.0), "0");
        assert_eq!(number(0.190_983_005_625_052_6), "0.190983");
        assert_eq!(number(3.0), "3");
        assert_eq!(number(1234.5678), "1234.57");
        assert_eq!(number(1.5e-7), "1.50000e-7");
        assert_eq!(number(2.5e9), "2.50000e9");
        assert_eq!(fixed(-1e-9, 4), "0");
        assert_eq!(fixed(1.0 / 3.0, 4), "0.3333");
        assert_eq!(fixed(-0.5, 4), "-0.5");
    }

    #[test]
    fn lists() {
        assert_eq!(agents(&[0, 1]), "1, 2");
        assert_eq!(groups(&[vec![0, 1], vec![3, 4, 5]]), "{1, 2} {4, 5, 6}");
        let many: Vec<usize> = (0..25).collect();
        assert!(agents(&many).ends_with("20, … and 5 more"));
    }
}
