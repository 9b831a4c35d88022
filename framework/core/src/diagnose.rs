//! Helpful error messages: "did you mean …?" suggestions.

/// The candidate closest to `name`, if it is close enough to be a likely typo.
pub fn suggest<'a>(name: &str, candidates: impl IntoIterator<Item = &'a str>) -> Option<&'a str> {
    candidates
        .into_iter()
        .map(|c| (strsim::damerau_levenshtein(&name.to_lowercase(), &c.to_lowercase()), c))
        .filter(|(d, c)| *d <= 2.max(c.len() / 3))
        .min_by_key(|(d, _)| *d)
        .map(|(_, c)| c)
}

/// Adds a suggestion to serde's "unknown field `x`, expected one of `a`, `b`" (and variant) messages.
pub fn improve_serde_message(msg: &str) -> String {
    for what in ["unknown field `", "unknown variant `"] {
        let Some(start) = msg.find(what) else { continue };
        let rest = &msg[start + what.len()..];
        let Some(end) = rest.find('`') else { continue };
        let name = &rest[..end];
        let candidates: Vec<&str> = rest[end + 1..].split('`').skip(1).step_by(2).collect();
        if let Some(best) = suggest(name, candidates.iter().copied()) {
            return format!("{msg}; did you mean `{best}`?");
        }
    }
    msg.to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn suggests_close_names_only() {
        assert_eq!(suggest("CarRacin", ["CartPole", "CarRacing"]), Some("CarRacing"));
        assert_eq!(suggest("Zebra", ["CartPole", "CarRacing"]), None);
    }

    #[test]
    fn improves_unknown_field_messages() {
        let m = improve_serde_message("unknown field `max_stpes`, expected one of `max_steps`, `gravity`");
        assert!(m.ends_with("did you mean `max_steps`?"), "{m}");
        let m = improve_serde_message("unknown field `zzz`, expected `max_steps`");
        assert!(!m.contains("did you mean"), "{m}");
    }
}
