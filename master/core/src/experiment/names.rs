//! Name helpers: the nearest valid name for "did you mean" hints, and glob patterns.

/// The candidate most similar to `target` (case-insensitive), or `None` when there are
/// no candidates.
///
/// The score is the larger of Jaro-Winkler (good at typos near the end, rewards a
/// common prefix) and normalised Damerau-Levenshtein (good at transpositions and
/// short names); ties go to the first candidate.
pub fn nearest<'a, I>(target: &str, candidates: I) -> Option<&'a str>
where
    I: IntoIterator<Item = &'a str>,
{
    let target = target.to_lowercase();
    let mut best: Option<(f64, &'a str)> = None;
    for candidate in candidates {
        let lower = candidate.to_lowercase();
        let score = strsim::jaro_winkler(&target, &lower)
            .max(strsim::normalized_damerau_levenshtein(&target, &lower));
        if best.is_none_or(|(s, _)| score > s) {
            best = Some((score, candidate));
        }
    }
    best.map(|(_, c)| c)
}

/// `; did you mean "x"?` for the nearest candidate, or an empty string.
pub fn did_you_mean<'a, I>(target: &str, candidates: I) -> String
where
    I: IntoIterator<Item = &'a str>,
{
    match nearest(target, candidates) {
        Some(n) => format!("; did you mean \"{n}\"?"),
        None => String::new(),
    }
}

/// Whether `text` matches the glob `pattern`: `*` matches any run of characters
/// (dots included), `?` exactly one character, everything else itself.
pub fn glob_match(pattern: &str, text: &str) -> bool {
    let p: Vec<char> = pattern.chars().collect();
    let t: Vec<char> = text.chars().collect();
    let (mut pi, mut ti) = (0, 0);
    // Position after the last `*` seen, and the text position it was tried at.
    let mut backtrack: Option<(usize, usize)> = None;
    while ti < t.len() {
        if pi < p.len() && (p[pi] == '?' || (p[pi] != '*' && p[pi] == t[ti])) {
            pi += 1;
            ti += 1;
        } else if pi < p.len() && p[pi] == '*' {
            backtrack = Some((pi + 1, ti));
            pi += 1;
        } else if let Some((bp, bt)) = backtrack {
            // Let the last `*` swallow one more character and retry.
            pi = bp;
            ti = bt + 1;
            backtrack = Some((bp, bt + 1));
        } else {
            return false;
        }
    }
    p[pi..].iter().all(|&c| c == '*')
}

/// Whether a pattern has wildcards (otherwise it names one variable).
pub fn is_glob(pattern: &str) -> bool {
    pattern.contains(['*', '?'])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_finds_typos() {
        let names = ["hip.fmax", "hip.u", "knee.fmax", "foot.x"];
        assert_eq!(nearest("hip.fmx", names), Some("hip.fmax"));
        assert_eq!(nearest("HIP.U", names), Some("hip.u"));
        assert_eq!(nearest("foot.y", names), Some("foot.x"));
        assert_eq!(nearest("x", std::iter::empty()), None);
        assert_eq!(
            did_you_mean("algoritm", ["name", "algorithm", "start"]),
            "; did you mean \"algorithm\"?"
        );
    }

    #[test]
    fn glob_star_crosses_dots_and_question_mark_is_one_char() {
        assert!(glob_match("jumper.*.force", "jumper.hip.force"));
        assert!(glob_match("jumper.*.force", "jumper.hip.flexor.force"));
        assert!(!glob_match("jumper.*.force", "jumper.hip.forces"));
        assert!(glob_match("*", ""));
        assert!(glob_match("*", "a.b.c"));
        assert!(glob_match("a?c", "abc"));
        assert!(!glob_match("a?c", "ac"));
        assert!(!glob_match("a?c", "abbc"));
        assert!(glob_match("ground.contact.fz", "ground.contact.fz"));
        assert!(!glob_match("ground.contact.fz", "ground.contact.fzz"));
        assert!(glob_match("*.f?", "ground.contact.fz"));
        assert!(glob_match("**a", "ba"));
        assert!(glob_match("a*b*c", "axxbyyc"));
        assert!(!glob_match("a*b*c", "axxbyy"));
        assert!(is_glob("a*") && is_glob("a?") && !is_glob("a.b"));
    }
}
