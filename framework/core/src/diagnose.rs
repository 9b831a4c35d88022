//! Helpful error messages: "did you mean …?" suggestions.

/// The candidate closest to `name`, if it is close enough to be a likely typo.
pub fn suggest<'a>(name: &str, candidates: impl IntoIterator<Item = &'a str>) -> Option<&'a str> {
    candidates
        .into_iter()
        .map(|c| {
            (
                strsim::damerau_levenshtein(&name.to_lowercase(), &c.to_lowercase()),
                c,
            )
        })
        .filter(|(d, c)| *d <= 2.max(c.len() / 3))
        .min_by_key(|(d, _)| *d)
        .map(|(_, c)| c)
}

/// Adds a suggestion to "unknown field `x`, expected one of `a`, `b`" messages (serde's wording
/// and RON's "Unexpected field named `x` …, expected …"), and the same for variants.
pub fn improve_serde_message(msg: &str) -> String {
    if msg.contains("did you mean") {
        return msg.to_string();
    }
    for what in [
        "unknown field `",
        "unknown variant `",
        "Unexpected field named `",
        "Unexpected variant named `",
    ] {
        let Some(start) = msg.find(what) else {
            continue;
        };
        let rest = &msg[start + what.len()..];
        let Some(end) = rest.find('`') else { continue };
        let name = &rest[..end];
        let Some(expected) = rest.find("expected") else {
            continue;
        };
        let candidates: Vec<&str> = rest[expected..].split('`').skip(1).step_by(2).collect();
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
        assert_eq!(
            suggest("CarRacin", ["CartPole", "CarRacing"]),
            Some("CarRacing")
        );
        assert_eq!(suggest("Zebra", ["CartPole", "CarRacing"]), None);
    }

    #[test]
    fn improves_unknown_field_messages() {
        let m = improve_serde_message(
            "unknown field `max_stpes`, expected one of `max_steps`, `gravity`",
        );
        assert!(m.ends_with("did you mean `max_steps`?"), "{m}");
        let m = improve_serde_message("Unexpected variant named `Epsodes` in enum `Budget`, expected one of `Episodes`, `Steps`");
        assert!(m.ends_with("did you mean `Episodes`?"), "{m}");
        let m = improve_serde_message("unknown field `zzz`, expected `max_steps`");
        assert!(!m.contains("did you mean"), "{m}");
    }
}
